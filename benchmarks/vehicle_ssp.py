"""The vehicle-system SSP (vehicle_system_native.ssp) in two masters against the monolithic
7-DOF wagon (plate3dof.vehicle_system): errors of each output relative to its peak at
dt = 4, 2, 1, 0.5, 0.25 ms, the observed order and the largest stable dt (bisection).

    PYTHONPATH=src python benchmarks/vehicle_ssp.py [SSP] [--stop S] [--plot PNG]

The reference runs on the same rail samples from the co-simulation's own initial state (read
at t0 from the project's master: the plate at rest in equilibrium on its initial axle-box
heights, the wheelsets riding the initial rail ramp under its spring loads), so the errors are
the coupling's alone. libcosim's rows start at t0 + dt. Errors: displacements w_j relative to
their peak, forces S_j (the springs' dynamic force) and N_j - N0_j relative to their peaks.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from plate3dof.cosim.ssp import SSPRunner, run_ssp_libcosim
from plate3dof.cosim.ssp_packages import VEHICLE_RUNS, wagon_set
from plate3dof.linear_system import SystemState, march
from plate3dof.profiles.tables import SOURCES
from plate3dof.vehicle_system import VehicleResult, simulate_vehicle, wagon_system

STATE = ["plate.w", "plate.phi_x", "plate.phi_y", "front.z", "front.theta", "rear.z", "rear.theta",
         "plate.dw", "plate.dphi_x", "plate.dphi_y", "front.dz", "front.dtheta", "rear.dz",
         "rear.dtheta"]
WHEELS = {"front.N_L": "N1", "front.N_R": "N4", "rear.N_L": "N2", "rear.N_R": "N3"}
GROUPS = {"w": {f"plate.w{j}": f"w{j}" for j in range(1, 5)},
          "S": {f"plate.S{j}": f"S{j}" for j in range(1, 5)},
          "N": WHEELS}
OUTPUTS = [c for g in GROUPS.values() for c in g]
DTS = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4)
MASTERS = ("jacobi", "gauss-seidel", "iterative", "libcosim")
"""The project's master with each scheme (runner.run(scheme=...)) and libcosim."""
RATES = {f"plate.h{j}": f"plate.dh{j}" for j in range(1, 5)}   # the iterative scheme's secant rates
SCAN = (1e-4, 2e-4, 5e-4, 1e-3, 1.4e-3, 2e-3, 3e-3, 5e-3, 1e-2)


def profile(run):
    spec = SOURCES[run.source]
    names = {v.name for v in spec.parameters}
    return spec.build({k: v for k, v in wagon_set(run).values.items() if k in names})


DT_REF = 1e-3 / 64   # the continuous-rail reference's step (a divisor of every dt here)


def reference(run, dt: float, stop: float, s0: np.ndarray, continuous: bool = True):
    """The 7-DOF wagon from state s0, sampled on the co-simulation's grid. continuous (issue
    27): on the continuous rail profile, the secant rule through the profile at DT_REF (its
    own error ~1e-6 of the peaks, benchmarks/rail_input_rule.py), sharing no input rule of
    the FMUs; else on the rail samples of the grid with the first-order hold r_k + dr_k tau
    (the wheelsets' rule before the rails' ddr was connected)."""
    prof = profile(run)
    if not continuous:
        t = dt * np.arange(int(round(stop / dt)) + 1)
        r = prof.h(t)
        return simulate_vehicle(wagon_system(), r, prof.dh(t), dt,
                                state=SystemState(s0, r[0].copy()))
    m = int(round(dt / DT_REF))
    if abs(m * DT_REF - dt) > 1e-12 * dt:
        raise ValueError(f"dt = {dt!r} is no multiple of the reference step {DT_REF!r}")
    t, s, r, dr = _fine(run, prof, stop, s0)
    vs = wagon_system()
    s, r, dr = s[::m], r[::m], dr[::m]
    return VehicleResult(t[::m], s, r, dr, vs.output(s, r, dr), vs.output_names)


_FINE: dict[tuple, tuple] = {}


def _fine(run, prof, stop: float, s0: np.ndarray) -> tuple:
    """The continuous-rail run at DT_REF (t, s, r, dr), computed once per run, stop and start
    state (every dt samples it; the profile's harmonic sums at 64 points a millisecond are
    what it costs): the rail at t and at t + DT_REF are one evaluation on the grid."""
    key = (repr(run), stop, np.asarray(s0, float).tobytes())
    if key not in _FINE:
        if len(_FINE) >= 8:
            _FINE.pop(next(iter(_FINE)))
        n = int(round(stop / DT_REF))
        tt = DT_REF * np.arange(n + 2)
        h = prof.h(tt)
        t, r, dr = tt[:-1], h[:-1], prof.dh(tt[:-1])
        st = wagon_system().stepper(SystemState(s0, r[0].copy()))
        _FINE[key] = (t, march(st, r, (h[1:] - r) / DT_REF, DT_REF), r, dr)
    return _FINE[key]


def errors(res, ref, first_row: int = 0) -> dict[str, float]:
    """{group: max over its outputs of max|co-sim - reference| / peak of the reference}."""
    out = {}
    n = len(res)
    for g, cols in GROUPS.items():
        e = 0.0
        for c, name in cols.items():
            r = ref[name][first_row:first_row + n]
            if g == "N":
                r0 = ref[name][0]
                scale = np.abs(r - r0).max()
            else:
                scale = np.abs(r).max()
            d = np.abs(np.asarray(res[c], float) - r).max() / scale
            e = max(e, float(d) if np.isfinite(d) else math.inf)
        out[g] = e
    return out


class Study:
    def __init__(self, ssp: Path):
        self.ssp = Path(ssp)
        self.runner = SSPRunner(self.ssp)

    def close(self) -> None:
        self.runner.close()

    def project(self, run, dt: float, stop: float, scheme: str = "jacobi"):
        options = {"rates": RATES} if scheme == "iterative" else {}
        res = self.runner.run(run.name, stop_time=stop, step_size=dt, outputs=OUTPUTS + STATE,
                              scheme=scheme, **options)
        self.passes = float(self.runner.last.iterations.mean()) if scheme == "iterative" else 1.0
        return res

    def case(self, run, dt: float, stop: float, masters=MASTERS) -> dict:
        """{master: {group: error}} ('passes' too for the iterative scheme)."""
        own = self.project(run, dt, stop)
        s0 = np.array([own[c][0] for c in STATE])
        ref = reference(run, dt, stop, s0)
        out = {}
        for master in masters:
            if master == "libcosim":
                try:
                    lc = run_ssp_libcosim(self.ssp, run.name, outputs=OUTPUTS, stop_time=stop,
                                          step_size=dt)
                    out[master] = errors(lc, ref, first_row=1)
                except Exception:   # a blown-up run may fail inside an FMU
                    out[master] = {g: math.inf for g in GROUPS}
            else:
                try:
                    res = own if master == "jacobi" else self.project(run, dt, stop, master)
                    out[master] = {**errors(res, ref), "passes": self.passes}
                except Exception:
                    out[master] = {g: math.inf for g in GROUPS}
        return out

    def stable(self, run, dt: float, stop: float, master: str) -> bool:
        stop = dt * round(stop / dt)   # whole steps (the master refuses a partial last step)
        try:
            return self._stable(run, dt, stop, master)
        except Exception:   # a blown-up run fails inside an FMU or the master
            return False

    def _stable(self, run, dt: float, stop: float, master: str) -> bool:
        """Stable: after a transient excitation (the dipped joint) the co-simulation's deviation
        from the monolithic model decays: max over w_j of |w_j - w_j ref| over the last fifth of
        the run below its max over the first half. A growing mode makes it grow; near a bound
        it grows slowly, so the bounds are found to within how fast the mode grows there."""
        own = self.project(run, dt, stop)
        ref = reference(run, dt, stop, np.array([own[c][0] for c in STATE]))
        if master == "libcosim":
            res, first = run_ssp_libcosim(self.ssp, run.name, outputs=list(GROUPS["w"]),
                                          stop_time=stop, step_size=dt), 1
        else:
            res, first = (own if master == "jacobi" else self.project(run, dt, stop, master)), 0
        e = np.zeros(len(res))
        for c, name in GROUPS["w"].items():
            r = ref[name][first:first + len(res)]
            e = np.maximum(e, np.abs(np.asarray(res[c], float) - r))
        if not np.all(np.isfinite(e)):
            return False
        n = len(e)
        return bool(e[-n // 5:].max() < e[:n // 2].max())

    def stability(self, run, stop: float, master: str, grid=SCAN, steps: int = 3):
        """Stable or not at each dt of `grid`; every change between neighbours bisected on a
        log scale (whole microseconds) `steps` times: [(dt, stable)], [(stable, unstable) edges]."""
        marks = [(dt, self.stable(run, dt, stop, master)) for dt in grid]
        edges = []
        for (a, sa), (b, sb) in zip(marks, marks[1:]):
            if sa == sb:
                continue
            for _ in range(steps):
                mid = round(math.sqrt(a * b) * 1e6) * 1e-6
                if mid in (a, b):
                    break
                if self.stable(run, mid, stop, master) == sa:
                    a = mid
                else:
                    b = mid
            edges.append((a, b) if sa else (b, a))   # (stable side, unstable side)
        return marks, edges


def order(e1: float, e2: float) -> float:
    return math.log2(e1 / e2) if e1 > 0 and e2 > 0 and math.isfinite(e1 / e2) else math.nan


def parse_table(text: str) -> dict[tuple[str, str, float], dict[str, float]]:
    """The error rows of a table this script wrote: {(variant, master, dt): {w, S, N}}."""
    out = {}
    for line in text.splitlines():
        f = line.split()
        if len(f) >= 6 and f[1] in MASTERS:
            try:
                out[(f[0], f[1], float(f[2]) * 1e-3)] = dict(zip("wSN", map(float, f[3:6])))
            except ValueError:
                continue
    return out


def markdown_rows(table: dict, dt: float = 1e-3, half: float = 5e-4) -> str:
    """One row per variant and master at dt: errors and the observed order from dt to half."""
    rows = []
    for v in dict.fromkeys(k[0] for k in table):
        for m in MASTERS:
            a, b = table.get((v, m, dt)), table.get((v, m, half))
            if a is None:
                continue
            o = f"{order(a['w'], b['w']):.1f} / {order(a['S'], b['S']):.1f}" if b else ""
            rows.append(f"| {v} | {m} | {a['w']:.1e} | {a['S'] * 100:.2g} % | "
                        f"{a['N'] * 100:.2g} % | {o} |")
    return "\n".join(rows)


def plot(table: dict, png: Path, variants=("fra4_120kmh", "german_low_160kmh")) -> None:
    """Displacement and spring-force error against dt, one panel per variant and quantity."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(2, len(variants), figsize=(5 * len(variants), 7), sharex=True)
    style = {"jacobi": "o-", "gauss-seidel": "s--", "iterative": "^-", "libcosim": "x:"}
    for col, v in enumerate(variants):
        for row, (g, label) in enumerate((("w", "displacements w_j"), ("S", "spring forces S_j"))):
            ax = axes[row][col]
            for m in MASTERS:
                pts = sorted((dt, e[g]) for (vv, mm, dt), e in table.items() if vv == v and mm == m)
                if pts:
                    ax.loglog([d * 1e3 for d, _ in pts], [e for _, e in pts], style[m],
                              label=m if m == "libcosim" else f"project master, {m}")
            ax.axhline(2e-4 if g == "w" else 2e-3, color="grey", lw=0.8)
            ax.set_xticks([0.25, 0.5, 1, 2, 4])
            ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.set_title(f"{v}: {label}")
            ax.set_ylabel("max error / peak")
            ax.grid(True, which="both", alpha=0.3)
            if row == 1:
                ax.set_xlabel("communication step dt [ms]")
    axes[0][0].legend(fontsize=8)
    fig.suptitle("vehicle_system_native.ssp against the monolithic 7-DOF wagon "
                 "(grey: the issue's goals at 1 ms)", fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ssp", nargs="?", default="build/ssp/vehicle_system_native.ssp")
    ap.add_argument("--stop", type=float, default=1.0, help="simulated time per run [s]")
    ap.add_argument("--variants", default=",".join(r.name for r in VEHICLE_RUNS))
    ap.add_argument("--bisect", default="dipped_joint_100kmh", help="variant for the stability bisection")
    ap.add_argument("--stability-stop", type=float, default=3.0,
                    help="simulated time of each stability run [s]")
    ap.add_argument("--stability-masters", default="jacobi,libcosim")
    ap.add_argument("--no-table", action="store_true", help="only the stability scan")
    ap.add_argument("--out", default=None, help="write the table here too")
    ap.add_argument("--plot", default=None, help="plot the table (or --from-table) into this PNG")
    ap.add_argument("--from-table", default=None, help="plot a table written before; no runs")
    args = ap.parse_args(argv)
    if args.from_table:
        table = parse_table(Path(args.from_table).read_text())
        if args.plot:
            plot(table, Path(args.plot))
        print(markdown_rows(table))
        return 0
    study = Study(Path(args.ssp))
    lines = []

    def emit(s: str) -> None:
        print(s, flush=True)
        lines.append(s)

    try:
        runs = {r.name: r for r in VEHICLE_RUNS}
        emit(f"{'variant':22s} {'master':12s} {'dt ms':>6s} {'w':>9s} {'S':>9s} {'N':>9s} passes")
        table = {}
        for name in ([] if args.no_table else args.variants.split(",")):
            run = runs[name]
            stop = min(args.stop, run.stop_time)
            for dt in DTS:
                for master, e in study.case(run, dt, stop).items():
                    table[(name, master, dt)] = e
                    emit(f"{name:22s} {master:12s} {dt * 1e3:6.2f} {e['w']:9.2e} {e['S']:9.2e} "
                         f"{e['N']:9.2e}" + (f" {e['passes']:6.2f}" if master == "iterative" else ""))
            for master in MASTERS:
                a, b = table[(name, master, 1e-3)], table[(name, master, 5e-4)]
                emit(f"{name:22s} {master:12s} order 1->0.5 ms: w {order(a['w'], b['w']):.2f} "
                     f"S {order(a['S'], b['S']):.2f} N {order(a['N'], b['N']):.2f}")
        if args.bisect:
            run = runs[args.bisect]
            for master in args.stability_masters.split(","):
                marks, edges = study.stability(run, args.stability_stop, master)
                emit(f"{args.bisect:22s} {master:9s} stable at dt [ms]: "
                     + " ".join(f"{dt * 1e3:g}{'' if ok else '(UNSTABLE)'}" for dt, ok in marks))
                for ok, bad in edges:
                    emit(f"{args.bisect:22s} {master:9s} edge: stable at {ok * 1e3:.3f} ms, "
                         f"unstable at {bad * 1e3:.3f} ms")
    finally:
        study.close()
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n")
    if args.plot:
        plot(parse_table("\n".join(lines)), Path(args.plot))
    return 0


if __name__ == "__main__":
    sys.exit(main())
