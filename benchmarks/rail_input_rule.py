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

The second table puts the taylor and quadratic rules into the motion-coupled loop of
benchmarks/closed_loop.py (plate and two spring wheelsets exchanging motions, generic Jacobi
master, numpy components stepped exactly as their FMUs are), against that file's reference
(the monolithic model at 0.01 ms on the continuous rail): w_j and the support forces S_j the
plate reports, for its two input interpretations ("continuous": a ramp from where h ended;
"spread": the FMU's continuous_inputs).

    PYTHONPATH=src python benchmarks/rail_input_rule.py       # rail_input_rule_results.txt
"""
from __future__ import annotations

import sys

import numpy as np
from scipy.linalg import expm

import closed_loop as cl   # benchmarks/closed_loop.py, beside this script
from plate3dof.linear_system import march
from plate3dof.profiles.base import Vehicle
from plate3dof.profiles.random_track import rail_track
from plate3dof.vehicle_system import wagon_system
from plate3dof.model import PlateModel
from plate3dof.vehicles import KMH, wagon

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


class QuadraticRailWheelset(cl.SpringWheelset):
    """closed_loop's spring wheelset with the rail's acceleration ddr held over the step
    (r'' = ddr); ddr = None is the taylor rule of the parent."""

    ddr: np.ndarray | None = None

    def disc(self, dt: float):
        if dt not in self._cache:
            Z = np.zeros((14, 14))
            Z[:4, :4] = self.A
            Z[:4, 4:10] = self.Bin      # (w, r, dr)
            Z[:4, 10:12] = self.Bdw     # dw
            Z[6:8, 8:10] = np.eye(2)    # r' = dr
            Z[4:6, 10:12] = np.eye(2)   # w' = dw
            Z[8:10, 12:14] = np.eye(2)  # dr' = ddr
            E = expm(Z * dt)
            self._cache[dt] = (E[:4, :4], E[:4, 4:14])
        return self._cache[dt]

    def step(self, dt: float) -> None:
        Phi, Gam = self.disc(dt)
        end = self.w_in + self.dw_in * dt
        slope = (end - self.w_end) / dt
        a = np.zeros(2) if self.ddr is None else self.ddr
        self.x = Phi @ self.post() + Gam @ np.concatenate([self.w_end, self.r, self.dr, slope, a])
        self.r_end = self.r + self.dr * dt + 0.5 * a * dt * dt
        self.w_end = end


def quadratic_loop(mdl: PlateModel, mode: str, r0: np.ndarray, dr0: np.ndarray) -> "cl.Loop3":
    """closed_loop.Loop3 with QuadraticRailWheelset, started on the rails' r0, dr0."""
    loop = cl.Loop3(mdl, mode)
    p = mdl.p
    loop.ws = [QuadraticRailWheelset(p.ly1, p.ly4, p.k[list(cl.FRONT)], p.b[list(cl.FRONT)]),
               QuadraticRailWheelset(p.ly2, p.ly3, p.k[list(cl.REAR)], p.b[list(cl.REAR)])]
    loop.start(cl.Monolithic(mdl).equilibrium(r0), r0, dr0)
    return loop


LOOP_TRACKS = (("FRA 4 120 km/h", "FRA4", 120.0), ("German low 160 km/h", "GERMAN_LOW", 160.0))


def loop_references(mdl: PlateModel):
    """Per LOOP_TRACKS entry: (name, track, t_ref, X_ref, S_ref), the monolithic model at
    0.01 ms on the continuous rail (closed_loop.reference) and its support forces."""
    p = mdl.p
    for name, spec, v in LOOP_TRACKS:
        track = rail_track(Vehicle(v=v * KMH, lx=tuple(p.lx), ly=tuple(p.ly)), spec, seed=1,
                           n_harmonics=512)
        mono = cl.Monolithic(mdl)
        t_ref, X_ref = cl.reference(mono, track, STOP)
        yield name, track, t_ref, X_ref, mono.forces(X_ref)


def motion_loop(mdl: PlateModel, mode: str, track, dt: float, quadratic: bool):
    """closed_loop.cosim3 with QuadraticRailWheelset: times, plate q, plate S_j."""
    t = dt * np.arange(int(round(STOP / dt)) + 1)
    r, dr = track.h(t), track.dh(t)
    acc = rail_acceleration(track, t)
    loop = quadratic_loop(mdl, mode, r[0], dr[0])
    q, S = np.empty((len(t), 3)), np.empty((len(t), 4))
    q[0], S[0] = loop.plate.st.s[:3], loop.plate.S()
    for k in range(len(t) - 1):
        for ws, sup in zip(loop.ws, (cl.FRONT, cl.REAR)):
            ws.ddr = acc[k][list(sup)] if quadratic else None
        S[k + 1] = loop.step(dt, "generic", r[k + 1], dr[k + 1])
        q[k + 1] = loop.plate.st.s[:3]
    return t, q, S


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
    mdl = PlateModel(wagon())
    print("\nmotion-coupled loop, generic Jacobi (benchmarks/closed_loop.py's components), max "
          "|error| / peak over 1 s against the monolithic model at 0.01 ms on the continuous rail")
    for name, track, t_ref, X_ref, S_ref in loop_references(mdl):
        print(f"\n{name}\n  dt [ms]  plate inputs  rail rule       w_j       S_j")
        for dt in (2e-3, 1e-3, 5e-4):
            for mode in ("continuous", "spread"):
                for quadratic in (False, True):
                    tt, qq, SS = motion_loop(mdl, mode, track, dt, quadratic)
                    ew, eS = cl.errors(mdl, tt, qq, SS, t_ref, X_ref, S_ref)
                    rule = "quadratic" if quadratic else "taylor"
                    print(f"  {dt * 1e3:5.2f}    {mode:12s}  {rule:9s}  {ew:8.2e}  {eS:8.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
