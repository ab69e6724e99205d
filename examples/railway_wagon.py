"""The loaded two-axle wagon of the paper's fig. 7 (plate3dof.vehicles) through
build/ssp/railway_wagon.ssp: a wedge drop of one wheel at 5 km/h, and FRA class 4 and German
low-disturbance track at 80 and 120 km/h. Prints the wagon, its static wheel loads (they sum
to m g) and, per run, the peak wheel unloading dQ/Q0 against the twist-test limit 0.6; writes
a table and plots (rail heights, wheel loads, body motion) to out/railway_wagon/.

    python examples/railway_wagon.py [--ssp build/ssp/railway_wagon.ssp] [--out out/railway_wagon]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from plate3dof import modes
from plate3dof.cosim.ssp import SSPRunner, list_variants
from plate3dof.cosim.ssp_packages import ensure_ssp, wagon_run
from plate3dof.report import (PITCH_LABEL, ROLL_LABEL, T_LABEL, figure_columns, header,
                              plot_panels, write_table)
from plate3dof.validity import run_flags, warn, warnings_cell
from plate3dof.vehicles import (LOAD_RATIO_LIMIT, TWIST_UNLOADING_LIMIT, load_ratios,
                                static_wheel_loads, unloading_report, wagon)

ROOT = Path(__file__).resolve().parents[1]
J = range(1, 5)
OUTPUTS = ([f"plate.{n}" for n in ("w", "phi_x", "phi_y")] + [f"plate.Q{j}" for j in J]
           + [f"plate.unload{j}" for j in J] + [f"source.h{j}" for j in J])


def plot_run(name: str, res: np.ndarray, title: str, path: Path) -> Path:
    """Rail heights, wheel loads, unloading against the limit, bounce, roll and pitch."""
    t = res["time"]
    panels = [
        [("rail height [mm]", [(f"h{j}", 1e3 * res[f"source.h{j}"]) for j in J])],
        [("wheel load [kN]", [(f"Q{j}", 1e-3 * res[f"plate.Q{j}"]) for j in J])],
        [("unloading dQ/Q0 [-]", [(f"dQ{j}/Q0_{j}", res[f"plate.unload{j}"]) for j in J]
          + [(f"limit {TWIST_UNLOADING_LIMIT}", np.full_like(t, TWIST_UNLOADING_LIMIT), "ref")])],
        [("bounce w [mm]", [(T_LABEL, 1e3 * res["plate.w"], "body")])],
        [("roll, pitch [mrad]", [(ROLL_LABEL, 1e3 * res["plate.phi_x"]),
                                 (PITCH_LABEL, 1e3 * res["plate.phi_y"])])],
    ]
    return plot_panels(t, panels, path, title)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ssp", type=Path, default=ROOT / "build" / "ssp" / "railway_wagon.ssp")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "railway_wagon")
    args = ap.parse_args()
    ssp = ensure_ssp(args.ssp)
    p = wagon()
    q0 = static_wheel_loads(p)
    print(f"wagon: sprung mass {p.m / 1e3:.1f} t, ex = {p.ex:.3f} m, ey = {p.ey:.3f} m, "
          f"Jx = {p.Jx:.0f}, Jy = {p.Jy:.0f}, Dxy = {p.Dxy:.0f} kg m2")
    print(modes(p).table())
    print("static wheel loads Q0 [kN]: " + " ".join(f"{q / 1e3:.2f}" for q in q0)
          + f"; sum {q0.sum() / 1e3:.2f} kN = m g {p.m * p.g / 1e3:.2f} kN")
    print("static load ratios: " + ", ".join(f"{k} {v:.3f}" for k, v in load_ratios(p).items())
          + f" (loading guidelines: wheelset <= {LOAD_RATIO_LIMIT})")
    rows = []
    start = time.perf_counter()
    with SSPRunner(ssp) as runner:
        for name in list_variants(ssp):
            run = wagon_run(name)
            res = runner.run(name, outputs=OUTPUTS)
            Q = np.column_stack([res[f"plate.Q{j}"] for j in J])
            unload = np.column_stack([res[f"plate.unload{j}"] for j in J])
            rep = unloading_report(unload, Q)
            print(f"{name:>20}: {rep.line()}")
            t = res["time"]
            h = np.column_stack([res[f"source.h{j}"] for j in J])
            # and what the run did: a wheel load below 0 (the runner's contact flags, which it
            # also raises as ValidityWarnings) is contact_tension
            flags = run_flags(p, float(t[1] - t[0]), float(t[-1] - t[0]), run.source, h, True)
            warn(flags, f"railway_wagon {name}")
            flags = flags + runner.flags
            figs = {"peak_w": np.abs(res["plate.w"]).max(), "peak_phi_x": np.abs(res["plate.phi_x"]).max(),
                    "peak_phi_y": np.abs(res["plate.phi_y"]).max(), "min_Q": Q.min(), "max_Q": Q.max()}
            rows.append({"run": name, "description": run.description,
                         header("speed", "km/h"): run.speed_kmh,
                         **{f"peak_unload{j}": float(rep.peak[j - 1]) for j in J},
                         "worst_wheel": rep.worst_wheel, "limit": rep.limit,
                         "utilisation": rep.utilisation, "passes": rep.passes,
                         # loads in kN as in the plots (a wagon's wheel loads are ~100 kN)
                         **figure_columns(figs, {"min_Q": ("kN", 1e-3), "max_Q": ("kN", 1e-3)}),
                         "warnings": warnings_cell(flags)})
            plot_run(name, res, f"two-axle wagon: {run.description}", args.out / f"{name}.png")
    table = write_table(rows, args.out / "results.csv")
    print(f"{len(rows)} runs through {ssp.name} in {time.perf_counter() - start:.1f} s; "
          f"table {table} (+ .md), plots in {args.out}")


if __name__ == "__main__":
    main()
