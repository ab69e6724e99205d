"""The lab plate driven by source FMUs through plate3dof's co-simulation master (the native FMI 2.0
FMUs; the pythonfmu SourceObstacles / SourceISO8608 and Plate3dofPlate run the same way):

1. a travelling wedge drop: both tracks rise over a 0.5 m wedge and drop 4 mm at its end, met
   by the front supports first and by the rear ones (2 lx1) / v later;
2. an ISO 8608 class B road (two coherent tracks) at 18 km/h, the plate starting in
   equilibrium on the road's initial heights.

Both keep every wheel on the ground (a 5 mm drop or a class C road unload a wheel of M5 below
0: the linear model would pull, and the run would be flagged contact_tension).

Plots w, phi_x, phi_y, the support heights and the four wheel loads (out/road_and_wedge/*.png),
and checks each co-simulation against the library's exact stepper fed with the same profile.

    python examples/road_and_wedge.py [--out out/road_and_wedge] [--dt 0.001] [--mass M5]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from plate3dof import PlateModel, lab_plate, simulate_exact
from plate3dof import fmus as project_fmus
from plate3dof.cosim.master import run_plate_with_source
from plate3dof.outputs import OUTPUT_NAMES
from plate3dof.profiles import ISO8608, OBSTACLES
from plate3dof.report import PITCH_LABEL, ROLL_LABEL, T_LABEL, plot_panels
from plate3dof.stepper import ExactStepper
from plate3dof.validity import liftoff_flags, warn

RUNS = {
    "wedge_drop": (OBSTACLES, {"v": 2.0, "obstacles": "wedge(x=1.0, height=0.004, length=0.5)"}, 2.0, False),
    "iso8608_B": (ISO8608, {"v": 5.0, "road_class": "B", "seed": 1}, 4.0, True),
}


def plot(name: str, r: np.ndarray, title: str, out: Path) -> Path:
    """Support heights, bounce, roll and pitch, wheel loads: one quantity (one unit) a panel."""
    J = range(1, 5)
    panels = [
        [("support height [mm]", [(f"h{j}", 1e3 * r[f"source.h{j}"]) for j in J])],
        [("bounce w [mm]", [(T_LABEL, 1e3 * r["plate.w"], "body")])],
        [("roll, pitch [mrad]", [(ROLL_LABEL, 1e3 * r["plate.phi_x"]),
                                 (PITCH_LABEL, 1e3 * r["plate.phi_y"])])],
        [("wheel load [N]", [(f"Q{j}", r[f"plate.Q{j}"]) for j in J]
          + [("Q = 0 (lift-off)", np.zeros_like(r["time"]), "ref")])],
    ]
    return plot_panels(r["time"], panels, out / f"{name}.png", title)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("out/road_and_wedge"))
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--mass", default="M5", help="mass case M0..M5 of the lab plate")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    # the FMUs build_fmu.py made (the main job's first step), each built here when absent
    source_fmu = {n: project_fmus.path(spec.model_name + "Native2") for n, (spec, *_) in RUNS.items()}
    plate_fmu = project_fmus.path("Plate3dofNative2")
    p = lab_plate(args.mass)
    for name, (spec, params, stop, on_inputs) in RUNS.items():
        plate = {**p.as_dict(), "start_on_inputs": on_inputs}
        r = run_plate_with_source(source_fmu[name], plate_fmu, params, plate, stop, args.dt)
        # the same run by the library alone: exact stepper on the profile sampled at t_k
        prof = spec.build(params)
        t = r["time"]
        mdl = PlateModel(p)
        state = ExactStepper(mdl).on_inputs(prof.h(t[0])) if on_inputs else None
        lib = simulate_exact(mdl, prof.h(t), prof.dh(t), args.dt, state=state)
        y = np.column_stack([r[f"plate.{n}"] for n in OUTPUT_NAMES])
        dev = np.abs(y - lib.y).max(axis=0) / np.maximum(np.abs(lib.y).max(axis=0), 1e-300)
        Q = np.column_stack([r[f"plate.Q{j}"] for j in range(1, 5)])
        warn(liftoff_flags({f"Q{j}": Q[:, j - 1] for j in range(1, 5)}, t), f"road_and_wedge {name}")
        what = ("wedge 0.5 m long, 4 mm drop at its end" if name == "wedge_drop"
                 else f"ISO 8608 class {params['road_class']} road, seed {params['seed']}")
        title = f"lab plate {args.mass}: {what}; v = {params['v']} m/s, dt = {args.dt} s"
        path = plot(name, r, title, args.out)
        print(f"{name}: {len(t)} points, max |w| = {1e3 * np.abs(r['plate.w']).max():.2f} mm, "
              f"wheel loads {Q.min():.1f} .. {Q.max():.1f} N"
              f"{' (lift-off!)' if Q.min() < 0 else ''}; co-simulation vs library: "
              f"max relative deviation {dev.max():.1e}; plot {path}")


if __name__ == "__main__":
    main()
