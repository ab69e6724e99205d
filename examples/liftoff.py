"""Lift-off (docs/liftoff.md): supports and wheels that leave their ground, with exact events.

1. The lab plate (mass case M3, one corner loaded) over a 10 mm drop under support 1 at 0.1 s:
   the linear model pulls (Q1 < 0), the unilateral one opens support 1 at once, flies on three
   supports and lands; plot of Q_j linear and clipped, the contact states and the motion.
2. The plate released 20 mm above its supports: free fall, landing, a bounce, settling.
3. The wagon over a dipped rail joint (3 mm over 1 m down and up, left rail) at 80-160 km/h:
   linear against unilateral wheels (table).

    python examples/liftoff.py [--out out/liftoff]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from plate3dof import lab_plate, simulate_exact
from plate3dof.report import plot_panels, write_table
from plate3dof.stepper import StepperState
from plate3dof.liftoff import liftoff_table

ROOT = Path(__file__).resolve().parents[1]
J = range(1, 5)


def drop_run(dt: float = 1e-3, T: float = 0.4):
    p = lab_plate("M3")
    h = np.zeros((int(round(T / dt)) + 1, 4))
    h[int(round(0.1 / dt)):, 0] = -0.010
    dh = np.zeros_like(h)
    return p, simulate_exact(p, h, dh, dt), simulate_exact(p, h, dh, dt, unilateral=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "liftoff")
    ap.add_argument("--img", type=Path, default=None, help="also write the drop plot here")
    args = ap.parse_args()

    p, lin, uni = drop_run()
    print("lab plate M3, 10 mm drop under support 1 at t = 0.1 s:")
    for e in uni.events:
        print("  ", e)
    print(f"   flight time of support 1: {1e3 * uni['t_flight1'][-1]:.3f} ms; "
          f"min Q1 linear {lin['Q1'].min():.1f} N, transmitted F1 >= {uni['F1'].min():.1f} N")
    t = uni.t
    panels = [
        [("support force [N]", [(f"Q{j} linear", lin[f"Q{j}"]) for j in (1, 3)]
          + [(f"F{j} unilateral", uni[f"F{j}"]) for j in (1, 3)]
          + [("Q = 0", np.zeros_like(t), "ref")])],
        [("contact (1 closed)", [(f"support {j}", uni[f"contact{j}"] + 0.02 * (j - 1)) for j in J])],
        [("bounce w [mm]", [("w linear", 1e3 * lin["w"]), ("w unilateral", 1e3 * uni["w"])])],
        [("roll, pitch [mrad]", [("phi_x linear", 1e3 * lin["phi_x"]),
                                 ("phi_x unilateral", 1e3 * uni["phi_x"]),
                                 ("phi_y linear", 1e3 * lin["phi_y"]),
                                 ("phi_y unilateral", 1e3 * uni["phi_y"])])],
    ]
    title = "lab plate M3: 10 mm drop under support 1, linear against unilateral supports"
    paths = [plot_panels(t, panels, args.out / "drop_M3.png", title)]
    if args.img:
        paths.append(plot_panels(t, panels, args.img, title))

    H = 0.02
    h = np.full((801, 4), -H)
    rel = simulate_exact(lab_plate("M0"), h, np.zeros_like(h), 1e-3,
                         state=StepperState(np.zeros(6), h[0]), unilateral=True)
    print(f"lab plate M0 released {1e3 * H:.0f} mm above its supports: {len(rel.events)} events, "
          f"first landing at {rel.events[0].t:.9f} s, w(0.8 s) = {1e3 * rel['w'][-1]:.3f} mm")

    rows = liftoff_table()
    cap = ("wagon over a dipped joint of the left rail, 3 mm over 1 m down and 1 m up; "
           "dN/N0 unilateral is of the force transmitted (1 = lift-off)")
    write_table([{k: round(v, 3) for k, v in r.items()} for r in rows], args.out / "wagon_dipped_joint.csv", cap)
    keys = list(rows[0])
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for r in rows:
        print("| " + " | ".join(f"{r[k]:.0f}" if k in ("speed_kmh", "lift_offs") else f"{r[k]:.3f}"
                                for k in keys) + " |")
    for path in paths:
        print("wrote", path)


if __name__ == "__main__":
    main()
