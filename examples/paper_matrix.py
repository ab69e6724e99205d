"""The paper's 72-run matrix through the model library (exact stepper), with the closed form
of eq. 11 as a check on every run: a results table and plots in the manner of figs. 3 to 6.
Each run is a Heaviside of scenarios.PAPER_AMPLITUDE (5 mm) under the case's supports.

    python examples/paper_matrix.py [--out out/paper_matrix] [--dt 0.001] [--horizon 2.0]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from plate3dof import PlateModel, simulate_closed_form, simulate_exact, time_grid
from plate3dof.outputs import peak_relative_errors
from plate3dof.report import (key_figures, matrix_caption, matrix_row, plot_paper_matrix,
                              scenario_flags, write_table)
from plate3dof.validity import warnings_cell
from plate3dof.scenarios import paper_matrix


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("out/paper_matrix"))
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--horizon", type=float, default=2.0)
    args = ap.parse_args()
    t = time_grid(args.horizon, args.dt)
    rows, runs = [], {}
    start = time.perf_counter()
    for sc in paper_matrix():
        mdl = PlateModel(sc.params)
        ex = sc.excitation
        r = simulate_exact(mdl, ex.h(t), ex.dh(t), args.dt)
        ref = simulate_closed_form(mdl, ex, t)
        lever = float(np.mean(np.concatenate([mdl.p.lx, mdl.p.ly])))
        err = max(peak_relative_errors(r.y, ref.y, lever).values())
        runs[sc.name] = r
        # the paper's own cases, as published: the 16 undamped runs whose linear Q_j passes 0
        # (docs/model.md lists them) carry contact_tension in the warnings column
        flags = " | ".join(filter(None, (scenario_flags(sc, t, "paper_matrix"),
                                         warnings_cell(r.liftoff_flags()))))
        rows.append(matrix_row(sc, key_figures(r), err, flags))
    table = write_table(rows, args.out / "results.csv",
                        matrix_caption("exact stepper against the closed form of eq. 11"))
    plots = plot_paper_matrix(t, runs, args.out, "library")
    worst = max(r["max_rel_dev"] for r in rows)
    print(f"{sum(bool(r['warnings']) for r in rows)} of 72 runs flagged (see the warnings column)")
    print(f"72 runs in {time.perf_counter() - start:.1f} s; worst deviation from the closed form "
          f"{worst:.2e} (relative to the run's peak); table {table}; plots "
          f"{', '.join(str(p) for p in plots)}")


if __name__ == "__main__":
    main()
