"""The paper's 72-run matrix through the SSP packages: build/ssp/paper_matrix.ssp run variant by
variant with plate3dof's SSP runner (FMUs, parameter sets and experiment all from the archive),
a results table and plots in the manner of the paper's figures 3 to 6. Each run is checked
against the library's exact stepper; the default scenario (fig. 3) is also run by libcosim and by
fmpy.simulate_ssp, and their deviations are printed.

    python examples/paper_matrix_ssp.py [--ssp build/ssp/paper_matrix.ssp] [--out out/paper_matrix_ssp]

Missing FMUs or SSPs are built first (as build_fmu.py does).
"""
from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

from plate3dof import simulate_exact
from plate3dof.cosim.ssp import SSPRunner, list_variants, run_ssp_libcosim
from plate3dof.cosim.ssp_packages import DEFAULT_LAB_RUN, ensure_ssp, scenario
from plate3dof.report import (key_figures, matrix_caption, matrix_row, plot_paper_matrix,
                              scenario_flags, write_table)
from plate3dof.scenarios import paper_matrix
from plate3dof.validity import ValidityWarning, warnings_cell

ROOT = Path(__file__).resolve().parents[1]
PLATE_COLUMNS = ("w", "phi_x", "phi_y", "ddw", *(f"{s}{j}" for s in ("w", "Q", "unload")
                                                 for j in range(1, 5)))


def columns(res: np.ndarray, instance: str = "plate") -> dict[str, np.ndarray]:
    return {n[len(instance) + 1:]: res[n] for n in res.dtype.names if n.startswith(instance + ".")}


def cross_check(ssp: Path, ref: dict[str, np.ndarray]) -> str:
    """The fig. 3 run (SystemStructure.ssd) by libcosim and by fmpy.simulate_ssp (which ignores
    the SSD's bindings, so they are handed over as its parameter_set)."""
    from fmpy.ssp.simulation import simulate_ssp

    from plate3dof.cosim.ssp import fmpy_parameter_set, resolve

    lc = run_ssp_libcosim(ssp, outputs=["plate.w", "plate.Q1"])
    d_lc = max(np.abs(lc["plate.w"] - ref["w"][1:]).max() / np.abs(ref["w"]).max(),
               np.abs(lc["plate.Q1"] - ref["Q1"][1:]).max() / np.abs(ref["Q1"]).max())
    r = resolve(ssp)
    fm = simulate_ssp(str(ssp), stop_time=r.stop_time, step_size=r.step_size,
                      parameter_set=fmpy_parameter_set(r))
    # fmpy: row k is labelled t_k but holds the values after the step to t_k+1, and the plate's
    # first step sees inputs 0 (connectors start at 0): for a step at t0 the two shifts cancel
    n = len(ref["w"])
    d_fm = np.abs(fm["plate.w"][:n] - ref["w"]).max() / np.abs(ref["w"]).max()
    return (f"fig. 3 run by libcosim: max deviation {d_lc:.1e} (relative, from t0 + dt); by "
            f"fmpy.simulate_ssp: {d_fm:.1e} (its row k against t_k, see docs/master_and_ssp.md)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ssp", type=Path, default=ROOT / "build" / "ssp" / "paper_matrix.ssp")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "paper_matrix_ssp")
    args = ap.parse_args()
    ssp = ensure_ssp(args.ssp)
    outputs = [f"plate.{c}" for c in PLATE_COLUMNS]
    rows, runs = [], {}
    start = time.perf_counter()
    variants = list_variants(ssp)
    runner = SSPRunner(ssp)          # one set of FMU instances for all 72 runs (reset between)
    # the runner flags the 16 paper runs whose linear Q_j passes below 0 (contact_tension, the
    # paper's own cases: docs/model.md lists them): the table's warnings column shows them, as
    # the library's does, and the count is printed, not 16 console warnings
    warnings.simplefilter("ignore", ValidityWarning)
    for name in variants:
        res = runner.run(name, outputs=outputs)
        cols = columns(res)
        sc = scenario(name)
        t = res["time"]
        ref = simulate_exact(sc.params, sc.excitation.h(t), sc.excitation.dh(t), t[1] - t[0])
        dev = max(np.abs(cols[c] - ref[c]).max() / max(np.abs(ref[c]).max(), 1e-300)
                  for c in ("w", "w1", "Q1"))
        runs[name] = cols
        flags = " | ".join(filter(None, (scenario_flags(sc, t, "paper_matrix_ssp"),
                                         warnings_cell(runner.flags))))
        rows.append(matrix_row(sc, key_figures(cols), dev, flags))
    runner.close()
    elapsed = time.perf_counter() - start
    order = [sc.name for sc in paper_matrix()]          # the rows in the library table's order
    rows.sort(key=lambda r: order.index(r["run"]))
    table = write_table(rows, args.out / "results.csv",
                        matrix_caption("the SSP run against the library's exact stepper (w, w1, Q1)"))
    plot_paper_matrix(t, runs, args.out, "via SSP", sheets=True)   # every run has the SSP's grid
    worst = max(r["max_rel_dev"] for r in rows)
    print(f"{sum(bool(r['warnings']) for r in rows)} of {len(rows)} runs flagged (see the "
          f"warnings column)")
    print(f"{len(rows)} runs through {ssp.name} in {elapsed:.1f} s; worst deviation from the "
          f"library's exact stepper {worst:.1e} (relative to the run's peak)")
    print(cross_check(ssp, runs[DEFAULT_LAB_RUN]))
    print(f"table {table} (+ .md), plots in {args.out}")


if __name__ == "__main__":
    main()
