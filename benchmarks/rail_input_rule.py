"""How much error the rail-input rule alone adds, in the monolithic 7-DOF wagon (no FMI, no
coupling): the first measurement for issue 27's item 1 (rail inputs that add no error).

Each communication step [t_k, t_k + dt] sees the rail r(t) as one of three rules, all exact
steps of the same linear system (plate3dof.linear_system.march):

- taylor:    r_k + dr_k tau, then a jump to r_{k+1} at the next sample (the wheelset FMUs'
             rule today: sources output the profile's value and slope at t_k);
- secant:    r_k + (r_{k+1} - r_k)/dt tau (a first-order hold through the samples: the rate
             the coming step will see, which a source that knows its profile and the step
             could output);
- quadratic: r_k + dr_k tau + ddr_k tau^2 / 2 (a source that also outputs the profile's
             second derivative; integrated on 16 sub-steps here, which is exact to 1e-9 of
             this rule: an FMU would add one more exact term).

Every run starts on the steady state of the true initial ramp (r(0), dr(0)); the outputs at
the samples use the exact r_k, dr_k. Reference: the secant rule at dt / 64 (continuous rail
to about 1e-6). Errors are max |error| / peak over 1 s.

    PYTHONPATH=src python benchmarks/rail_input_rule.py       # rail_input_rule_results.txt
"""
from __future__ import annotations

import sys

import numpy as np

from plate3dof.linear_system import march
from plate3dof.profiles.base import Vehicle
from plate3dof.profiles.random_track import rail_track
from plate3dof.vehicle_system import wagon_system
from plate3dof.vehicles import KMH

STOP = 1.0
SUB = 16          # sub-steps a communication step for the quadratic rule
GROUPS = {"w_j": ("w1", "w2", "w3", "w4"), "S_j": ("S1", "S2", "S3", "S4"),
          "N_j": ("N1", "N2", "N3", "N4")}


def rail_acceleration(track, t: np.ndarray, e: float = 1e-5) -> np.ndarray:
    """d2r/dt2 by a central difference of the profile's exact slope (relative error ~1e-6)."""
    return (track.dh(t + e) - track.dh(t - e)) / (2 * e)


def run(vs, track, dt: float, rule: str) -> np.ndarray:
    """Outputs (N, n_out) at the samples t_k = k dt under one rail rule."""
    t = dt * np.arange(int(round(STOP / dt)) + 1)
    r, dr = track.h(t), track.dh(t)
    st = vs.stepper(vs.stepper().on_inputs(r[0], dr[0]))
    if rule == "quadratic":
        a = rail_acceleration(track, t)
        f = dt / SUB
        tau = f * np.arange(SUB + 1)[None, :, None]
        q = r[:-1, None] + dr[:-1, None] * tau + 0.5 * a[:-1, None] * tau ** 2   # (N-1, SUB+1, 4)
        rf = np.vstack([q[:, :-1].reshape(-1, r.shape[1]), r[-1:]])
        drf = np.vstack([(np.diff(q, axis=1) / f).reshape(-1, r.shape[1]), dr[-1:]])
        s = march(st, rf, drf, f)[::SUB]
    else:
        rate = (track.h(t + dt) - r) / dt if rule == "secant" else dr
        s = march(st, r, rate, dt)
    return vs.output(s, r, dr)


def main(argv: list[str]) -> int:
    vs = wagon_system()
    p = vs.plate
    idx = {g: [vs.output_names.index(n) for n in names] for g, names in GROUPS.items()}
    print("monolithic 7-DOF wagon, max |error| / peak over 1 s against the continuous rail "
          "(secant rule at dt/64)")
    for name, spec, v in (("FRA 4 80 km/h", "FRA4", 80.0), ("FRA 4 120 km/h", "FRA4", 120.0),
                          ("German low 160 km/h", "GERMAN_LOW", 160.0)):
        track = rail_track(Vehicle(v=v * KMH, lx=tuple(p.lx), ly=tuple(p.ly)), spec, seed=1,
                           n_harmonics=512)
        fine = 1e-3 / 64
        ref = run(vs, track, fine, "secant")
        print(f"\n{name}\n  dt [ms]  rule       " + "  ".join(f"{g:>8s}" for g in GROUPS))
        for dt in (2e-3, 1e-3, 5e-4):
            m = int(round(dt / fine))
            for rule in ("taylor", "secant", "quadratic"):
                y = run(vs, track, dt, rule)
                b = ref[::m][:len(y)]
                errs = [np.abs(y[:, i] - b[:, i]).max() / np.abs(b[:, i]).max() for i in idx.values()]
                print(f"  {dt * 1e3:5.2f}    {rule:9s}  " + "  ".join(f"{e:8.2e}" for e in errs))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
