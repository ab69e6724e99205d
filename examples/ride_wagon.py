"""Ride analysis in the frequency domain (plate3dof.ride, plate3dof.comfort):

- the loaded two-axle wagon (plate3dof.vehicles) on FRA class 4 and German low-disturbance
  track from 40 to 160 km/h: EN 12299 Wb-weighted floor acceleration and the vertical N_MV
  term above each axle and at mid-car, the worst wheel's RMS and expected largest dQ/Q0 over
  one minute against the twist-test limit 0.6, and the probability of exceeding it;
- the lab plate (M5) on an ISO 8608 class A road from 6 to 15 m/s, the speeds from which the
  standard's band (0.011 to 2.83 cycles/m) reaches past the plate's highest mode (11.1 Hz;
  below them the RMS would miss the resonance, and plate3dof.validity flags it): Wk-weighted
  RMS and the ISO 2631-1 total value at a point A with its comfort label.

One Monte Carlo check is printed beside the spectral numbers (32 seeds of the random source
through the batch solver). Writes tables (CSV + Markdown) and figures to out/ride_wagon/.

    python examples/ride_wagon.py [--out out/ride_wagon]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from plate3dof import lab_plate
from plate3dof.report import write_table
from plate3dof.ride import monte_carlo, response_spectrum, ride_table, source_values, track_spectrum
from plate3dof.ride import ROW_UNITS
from plate3dof.ride_cli import plot_ride, print_table
from plate3dof.vehicles import KMH, TWIST_UNLOADING_LIMIT, wagon

SPEEDS_KMH = np.arange(40.0, 161.0, 20.0)
LAB_SPEEDS = np.array([6.0, 8.0, 10.0, 12.0, 15.0])   # m/s


def flag_lines(rows, what: str) -> None:
    """The rows' validity flags, one line each (none for these runs: tests/test_validity.py)."""
    for r in rows:
        if r["warnings"]:
            print(f"ride_wagon {what}, {r['v_kmh']:g} km/h, {r['point']}: warning: {r['warnings']}")


def wagon_points(p) -> dict[str, tuple[float, float]]:
    """Floor on the car's centreline (Y = 0 from C) above each axle and mid-car, from T."""
    return {"above axle 1": (p.lx1 - p.ex, -p.ey), "mid-car": (-p.ex, -p.ey),
            "above axle 2": (-p.lx2 - p.ex, -p.ey)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("out/ride_wagon"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    p = wagon()
    pts = wagon_points(p)
    for spectrum in ("FRA4", "GERMAN_LOW"):
        vals = {"spectrum": spectrum}
        rows = ride_table(p, "rail", SPEEDS_KMH * KMH, pts, vals, duration=60.0,
                          limit=TWIST_UNLOADING_LIMIT)
        print(f"\nwagon on {spectrum} (limit dQ/Q0 = {TWIST_UNLOADING_LIMIT}, 60 s exposure)")
        print_table(rows)
        flag_lines(rows, f"wagon {spectrum}")
        write_table(rows, args.out / f"wagon_{spectrum.lower()}.csv", units=ROW_UNITS)
        path = plot_ride(p, "rail", vals, 120 * KMH, pts, rows, args.out / f"wagon_{spectrum.lower()}.png",
                         welch_seed=1, kmh=True)
        print(f"figure: {path}")

    # one time-domain cross-check of the table's numbers: wagon, FRA 4, 120 km/h, mid-car
    v = 120 * KMH
    xA, yA = pts["mid-car"]
    spec = track_spectrum("rail", source_values("rail", p, v, {"spectrum": "FRA4"}))
    outs = ("ddwA", "unload3")
    r = response_spectrum(p, spec, v, outs, xA=xA, yA=yA, n_points=spec.n_points)
    mc = monte_carlo(p, "rail", v, range(32), 30.0, 5e-3, outs, values={"spectrum": "FRA4"},
                     settle=5.0, xA=xA, yA=yA)
    for i, name in enumerate(outs):
        print(f"check {name} RMS at 120 km/h: spectral {r.rms[0, 0, i]:.4g}, Monte Carlo "
              f"{mc.rms[i]:.4g} +- {mc.rms_standard_error[i]:.2g} (32 seeds x 30 s)")

    lab = lab_plate("M5")
    seat = {"A (0.3, 0.2)": (0.3, 0.2), "T": (0.0, 0.0)}
    rows = ride_table(lab, "iso8608", LAB_SPEEDS, seat, {"road_class": "A"}, duration=60.0,
                      limit=TWIST_UNLOADING_LIMIT)
    print("\nlab plate M5 on ISO 8608 class A")
    print_table(rows)
    flag_lines(rows, "lab plate")
    write_table(rows, args.out / "lab_plate_iso_a.csv", units=ROW_UNITS)
    path = plot_ride(lab, "iso8608", {"road_class": "A"}, 10.0, seat, rows,
                     args.out / "lab_plate_iso_a.png", welch_seed=1)
    print(f"figure: {path}")
    print(f"\n({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
