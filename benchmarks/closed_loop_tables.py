"""The vehicle packages against references that do not share the FMUs' rail-input rule
(issue 27, item 6): per package x master x variant x dt, the outputs as each master records
them against

- "continuous": the continuous-rail solution, the monolithic 7-DOF wagon
  (plate3dof.vehicle_system.wagon_system) stepped exactly at 1/64 of the finest dt
  (0.25 ms / 64) with a first-order hold through the profile's own samples there (checked
  against solve_ivp, DOP853, rtol 1e-11, on the continuous profile);
- "FOH": the exact first-order hold through the co-simulation's rail samples, the same model
  with r(t) = r_k + (r_{k+1} - r_k) tau / dt over each step of the co-simulation's dt: no
  hold-then-jump (the wheelset FMUs' rule before issue 27 item 1: r_k + dr_k tau, then a jump).

Both start in the vehicle's steady state on the rails' initial ramp (LinearSystem.on_ramp at
r(0), dr(0)), where the packages start. The rail samples are the profile's (the library's
track, built from the run's set as the source FMU builds it); that the source FMUs recorded
the same samples is checked (max |track.h_j - r_j| in the results file).

Errors, max over the run, each relative to the reference's peak of that output:
- disp: the displacements w, phi_x, phi_y, w1..w4 of the plate (worst of the seven);
- Q: the plate's Q_j as recorded, against the reference's Q_j, relative to the peak of its
  dynamic part S_j = Q_j - Q0_j (worst of four);
- S_ws: the wheelsets' S_L, S_R as recorded (motion package: the springs' force on the body;
  the force package's wheelsets have no spring output);
- N: the wheel loads as recorded, max |N_i - N_i,ref| / N0_i = |dN/N0 - ref| (worst of four).

Masters: the project's (SSPRunner.run: jacobi, jacobi with exchange="generic", gauss-seidel,
iterative), libcosim and ecos (each in a child process, applying the variant's sets itself).
vehicle_system_native.ssp (force coupling) only in the project's master: it is not offered
for generic masters.

    PYTHONPATH=src python benchmarks/closed_loop_tables.py [--fmu-dir DIR] [--out FILE]

The fine reference runs are kept in build/closed_loop_refs/ (keyed by the run, the model's
matrices and the profile) between runs of the script.

The native FMUs are built from this checkout (or taken from --fmu-dir, built there if missing);
the packages are packed from the library's definitions with them: the script runs the
packages as they are built.
Results: benchmarks/closed_loop_tables_results.txt (per-dt lines, then markdown tables).
"""
from __future__ import annotations

import argparse
import hashlib
import math
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from plate3dof.cosim.ssp import SSPRunner, pack_ssp, run_ssp_ecos, run_ssp_libcosim
from plate3dof.cosim.ssp_packages import AXLES, VEHICLE_RUNS, packages, wagon_set
from plate3dof.linear_system import march_many
from plate3dof.profiles.random_track import PhasorStepper, RandomTrack
from plate3dof.profiles.tables import SOURCES
from plate3dof.validity import ValidityWarning
from plate3dof.vehicle_system import wagon_system

ROOT = Path(__file__).resolve().parents[1]
DTS = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4)
FINE = min(DTS) / 64
STOPS = {"wedge_5kmh": 2.0}   # the wedge's climb and way down; every other variant 1 s
STOP = 1.0
MOTION, FORCE = "vehicle_system_motion_native", "vehicle_system_native"
PROJECT = {"jacobi": {"scheme": "jacobi"},
           "jacobi generic": {"scheme": "jacobi", "exchange": "generic"},
           "gauss-seidel": {"scheme": "gauss-seidel"},
           "iterative": {"scheme": "iterative"}}
MASTERS = {MOTION: (*PROJECT, "libcosim", "ecos"), FORCE: tuple(PROJECT)}
FORCE_RATES = {f"plate.h{j}": f"plate.dh{j}" for j in range(1, 5)}   # as benchmarks/vehicle_ssp.py
DISP = ("w", "phi_x", "phi_y", "w1", "w2", "w3", "w4")
WHEELS = {f"{ws}.N_{side}": j for ws, _, (left, right) in AXLES
          for side, j in (("L", left), ("R", right))}        # recorded column -> wheel j
GOAL_DISP, GOAL_Q, GOAL_N = 2e-4, 2e-3, 1e-2
NATIVE_MODELS = ("plate", "source_rail", "source_obstacles", "wheelset", "wheelset_spring")


def profile(run):
    spec = SOURCES[run.source]
    names = {v.name for v in spec.parameters}
    return spec.build({k: v for k, v in wagon_set(run).values.items() if k in names})


def outputs_of(package: str) -> list[str]:
    cols = [f"plate.{n}" for n in DISP] + [f"plate.Q{j}" for j in range(1, 5)] + list(WHEELS)
    cols += [f"track.h{j}" for j in range(1, 5)]
    if package == MOTION:
        cols += [f"{ws}.S_{side}" for ws, _, _ in AXLES for side in ("L", "R")]
    return cols


def rail_samples(prof, n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """r, dr (n, 4) of a profile at t = k dt, k = 0..n-1. A random track's 2048 harmonics cost
    a cos and a sin each per sample and rail in prof.h; here each block of 64 samples turns the
    phasors of its first sample (PhasorStepper's exact anchor) by e^{i w v m dt}, m = 0..63
    (computed directly, not by repeated products): the same sums to rounding."""
    if not isinstance(prof, RandomTrack):
        t = dt * np.arange(n)
        return prof.h(t), prof.dh(t)
    ph = PhasorStepper(prof)
    m = 64
    turn = np.exp(1j * np.outer(np.arange(m) * dt * ph.v, ph.w))   # (m, K)
    DT = np.ascontiguousarray(np.vstack([ph.D, ph.Dw]).T)   # (K, 8): BLAS wants it contiguous
    r, dr = np.empty((n, 4)), np.empty((n, 4))
    for a in range(0, n, m):
        y = (ph._anchor(a * dt)[None, :] * turn[:min(m, n - a)]) @ DT
        r[a:a + m] = y[:, :4].real
        dr[a:a + m] = ph.v * -y[:, 4:].imag
    return r, dr


class References:
    """The two references of one variant: outputs (dict name -> array on the dt grid)."""

    def __init__(self, run, stop: float, fine: float = FINE, cache: bool = True):
        self.fine_dt = fine
        self.vs = wagon_system()
        self.prof = profile(run)
        self.stop = stop
        self.names = self.vs.output_names
        r0, dr0 = self.prof.h(np.zeros(1))[0], self.prof.dh(np.zeros(1))[0]
        self.s0 = self.vs.system.on_ramp(r0, dr0)
        self.N0 = self.vs.static_contact_loads
        n = int(round(stop / fine))
        # the fine run depends on the library's model and profile only (not on the FMUs):
        # kept under build/ between runs of the script, keyed by the run's definition
        digest = hashlib.sha1(repr(run).encode() + self.vs.system.A.tobytes()
                              + self.prof.h(np.linspace(0.0, stop, 7)).tobytes()).hexdigest()[:10]
        key = f"{run.name}_{stop:g}_{fine:g}_{digest}"
        path = ROOT / "build" / "closed_loop_refs" / f"{key}.npz"
        if cache and path.exists():
            with np.load(path) as z:
                self.rf, self.drf, self.fine = z["rf"], z["drf"], z["fine"]
            return
        # one sample past the end at every dt (the last secant of the FOH reference)
        self.rf, self.drf = rail_samples(self.prof, n + int(round(max(DTS) / fine)) + 1, fine)
        sec = np.diff(self.rf[:n + 2], axis=0) / fine
        self.fine = march_many(self.vs.system, self.rf[None, :n + 1], sec[None], fine,
                               self.s0[None], self.rf[:1])[0]
        if cache:
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savez(path, rf=self.rf, drf=self.drf, fine=self.fine)

    def grid(self, dt: float) -> np.ndarray:
        return dt * np.arange(int(round(self.stop / dt)) + 1)

    def rails(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """r, dr at t = k dt, k = 0..N + 1 (the fine samples there)."""
        m = int(round(dt / self.fine_dt))
        return self.rf[::m], self.drf[::m]

    def _out(self, s: np.ndarray, r: np.ndarray, dr: np.ndarray) -> dict[str, np.ndarray]:
        y = self.vs.output(s, r, dr)
        return {nm: y[:, i] for i, nm in enumerate(self.names)}

    def continuous(self, dt: float) -> dict[str, np.ndarray]:
        m = int(round(dt / self.fine_dt))
        n = len(self.grid(dt))
        r, dr = self.rails(dt)
        return self._out(self.fine[::m][:n], r[:n], dr[:n])

    def foh(self, dt: float) -> dict[str, np.ndarray]:
        """The samples' rates in the outputs (N's b_c term) are the profile's at t_k, as the
        sources output them; the hold's own rate, the secant, differs on either side of t_k."""
        n = len(self.grid(dt))
        r, dr = self.rails(dt)
        r, dr = r[:n + 1], dr[:n]
        sec = np.diff(r, axis=0) / dt
        s = march_many(self.vs.system, r[None, :-1], sec[None], dt, self.s0[None], r[:1])[0]
        return self._out(s, r[:-1], dr)


def solve_ivp_check(run, stop: float = 0.1) -> float:
    """max over w, phi_x, phi_y, w1..w4, S_j of |fine reference - solve_ivp| / peak, at 1 ms."""
    from scipy.integrate import solve_ivp

    ref = References(run, stop)
    sy = ref.vs.system
    A, Bu, Bdu = sy.A, sy.Bu, sy.Bdu
    prof = ref.prof

    def rhs(t, s):
        tt = np.array([t])
        return A @ s + Bu @ prof.h(tt)[0] + Bdu @ prof.dh(tt)[0]

    t = ref.grid(1e-3)
    sol = solve_ivp(rhs, (0.0, t[-1]), ref.s0, method="DOP853", rtol=1e-11, atol=1e-14, t_eval=t)
    r, dr = ref.rails(1e-3)
    ivp = ref._out(sol.y.T, r[:len(t)], dr[:len(t)])
    fine = ref.continuous(1e-3)
    names = list(DISP) + [f"S{j}" for j in range(1, 5)]
    return max(np.abs(ivp[n] - fine[n]).max() / np.abs(fine[n]).max() for n in names)


def aligned(res, dt: float, n: int) -> dict[str, np.ndarray]:
    """Columns of a recording on the rows k = 0..n-1 of the dt grid (NaN where not recorded:
    libcosim has no t0 row)."""
    k = np.rint(np.asarray(res["time"]) / dt).astype(int)
    out = {}
    for c in res.dtype.names:
        if c == "time":
            continue
        col = np.full(n, np.nan)
        ok = (k >= 0) & (k < n)
        col[k[ok]] = np.asarray(res[c], float)[ok]
        out[c] = col
    return out


def errors(rec: dict, ref: dict, N0: np.ndarray, package: str) -> dict[str, float]:
    def rel(a, b, scale):
        d = np.abs(a - b)
        d = d[~np.isnan(a)]
        if len(d) == 0 or not np.all(np.isfinite(d)):
            return math.inf
        return float(d.max() / scale)

    e = {"disp": max(rel(rec[f"plate.{n}"], ref[n], np.abs(ref[n]).max()) for n in DISP)}
    for n in ("phi_x", "phi_y"):
        e[n] = rel(rec[f"plate.{n}"], ref[n], np.abs(ref[n]).max())
    e["Q"] = max(rel(rec[f"plate.Q{j}"], ref[f"Q{j}"], np.abs(ref[f"S{j}"]).max()) for j in range(1, 5))
    if package == MOTION:
        e["S_ws"] = max(rel(rec[f"{ws}.S_{side}"], ref[f"S{j}"], np.abs(ref[f"S{j}"]).max())
                        for ws, _, (left, right) in AXLES for side, j in (("L", left), ("R", right)))
    else:
        e["S_ws"] = math.nan
    e["N"] = max(rel(rec[c], ref[f"N{j}"], N0[j - 1]) for c, j in WHEELS.items())
    return e


def run_master(ssp: Path, runner: SSPRunner, package: str, master: str, variant: str,
               stop: float, dt: float):
    cols = outputs_of(package)
    if master == "libcosim":
        return run_ssp_libcosim(ssp, variant, outputs=cols, stop_time=stop, step_size=dt)
    if master == "ecos":
        return run_ssp_ecos(ssp, variant, outputs=cols, stop_time=stop, step_size=dt)
    opts = dict(PROJECT[master])
    if package == FORCE and master == "iterative":
        opts["rates"] = FORCE_RATES
    return runner.run(variant, stop_time=stop, step_size=dt, outputs=cols, **opts)


def order(a: float, b: float) -> float:
    return math.log2(a / b) if a > 0 and b > 0 and math.isfinite(a) and math.isfinite(b) else math.nan


def fmt(x: float, pct: bool = False) -> str:
    if not math.isfinite(x):
        return "unstable" if x == math.inf else "-"
    return f"{x * 100:.2g} %" if pct else f"{x:.1e}"


def goals(reference: str, e1: dict, e05: dict) -> str:
    """Which of the issue's goals a row meets (FOH: disp and Q at 1 ms; continuous: disp and
    Q at 0.5 ms, N at 1 ms)."""
    if reference == "FOH":
        checks = [("disp", e1["disp"] <= GOAL_DISP), ("Q", e1["Q"] <= GOAL_Q)]
        if math.isfinite(e1["S_ws"]):
            checks.append(("S_ws", e1["S_ws"] <= GOAL_Q))
    else:
        checks = [("disp 0.5", e05["disp"] <= GOAL_DISP), ("Q 0.5", e05["Q"] <= GOAL_Q)]
        if math.isfinite(e05["S_ws"]):
            checks.append(("S_ws 0.5", e05["S_ws"] <= GOAL_Q))
        checks.append(("N", e1["N"] <= GOAL_N))
    bad = [n for n, ok in checks if not ok]
    return "all" if not bad else "not " + ", ".join(bad)


def markdown(table: dict, package: str, reference: str, variants) -> str:
    caption = {
        "FOH": "the exact first-order hold through the same rail samples (monolithic 7-DOF "
               "model, r_k + (r_k+1 - r_k) tau / dt over each step of the co-simulation's dt)",
        "continuous": "the continuous rail (monolithic 7-DOF model at 0.25 ms / 64 on the "
                      "profile; solve_ivp agrees)"}[reference]
    lines = [f"{package}.ssp against {caption}; outputs as recorded, max error over the run "
             "relative to the reference's peak (Q_j and S_ws: of the dynamic spring force; N: "
             "|dN/N0 - ref|). Goals: "
             + ("disp <= 2e-4 and Q <= 0.2 % at 1 ms." if reference == "FOH" else
                "disp <= 2e-4 and Q <= 0.2 % at 0.5 ms, N <= 0.01 at 1 ms."), "",
             "| variant | master | disp 1 ms | phi_x | phi_y | Q 1 ms | S_ws 1 ms | N 1 ms | "
             "disp 0.5 ms | Q 0.5 ms | order disp / Q (1 -> 0.5 ms) | goals |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for v in variants:
        for m in MASTERS[package]:
            a, b = (table.get((package, v, m, d, reference)) for d in (1e-3, 5e-4))
            if a is None or b is None:
                continue
            lines.append(f"| {v} | {m} | {fmt(a['disp'])} | {fmt(a['phi_x'])} | {fmt(a['phi_y'])} | "
                         f"{fmt(a['Q'], True)} | {fmt(a['S_ws'], True)} | {fmt(a['N'])} | "
                         f"{fmt(b['disp'])} | {fmt(b['Q'], True)} | "
                         f"{order(a['disp'], b['disp']):.1f} / {order(a['Q'], b['Q']):.1f} | "
                         f"{goals(reference, a, b)} |")
    return "\n".join(lines)


GOAL_VARIANTS = ("fra4_80kmh", "fra4_120kmh", "german_low_160kmh", "dipped_joint_100kmh")
"""The variants of the issue's goals (the wedge's forces are small on its slow climb)."""


def summary(table: dict, variants) -> str:
    """Per package and master, the worst over the goals' variants of each goal's quantity."""
    vs = [v for v in GOAL_VARIANTS if v in variants]
    lines = ["Worst over " + ", ".join(vs) + " (outputs as recorded). FOH: against the exact "
             "first-order hold through the same rail samples, at 1 ms (goals 2e-4, 0.2 %); "
             "continuous: against the continuous rail, displacements and Q_j at 0.5 ms (goals "
             "2e-4, 0.2 %), wheel loads |dN/N0 - ref| at 1 ms (goal 0.01).", "",
             "| package | master | FOH 1 ms: disp | Q | S_ws | continuous 0.5 ms: disp | Q | "
             "S_ws | continuous 1 ms: N |", "|---|---|---|---|---|---|---|---|---|"]
    for package in (MOTION, FORCE):
        for m in MASTERS[package]:
            def worst(dt, ref, key):
                vals = [table.get((package, v, m, dt, ref), {}).get(key, math.nan) for v in vs]
                vals = [x for x in vals if not math.isnan(x)]
                return max(vals) if vals else math.nan
            if math.isnan(worst(1e-3, "FOH", "disp")):
                continue
            short = "motion" if package == MOTION else "force"
            lines.append(f"| {short} | {m} | {fmt(worst(1e-3, 'FOH', 'disp'))} | "
                         f"{fmt(worst(1e-3, 'FOH', 'Q'), True)} | {fmt(worst(1e-3, 'FOH', 'S_ws'), True)} | "
                         f"{fmt(worst(5e-4, 'continuous', 'disp'))} | "
                         f"{fmt(worst(5e-4, 'continuous', 'Q'), True)} | "
                         f"{fmt(worst(5e-4, 'continuous', 'S_ws'), True)} | "
                         f"{fmt(worst(1e-3, 'continuous', 'N'))} |")
    return "\n".join(lines)


def ensure_fmus(fmu_dir: Path) -> dict[str, Path]:
    from plate3dof.fmu_build.native import build_natives, fmu_file

    want = {fmu_file(m) for m in ("plate", "source_rail", "source_obstacles", "wheelset",
                                  "wheelset_spring")}
    have = {p.name: p for p in fmu_dir.glob("*.fmu")}
    if not want <= set(have):
        build_natives(fmu_dir, NATIVE_MODELS, fmi_versions=(2,), platforms="host")
        have = {p.name: p for p in fmu_dir.glob("*.fmu")}
    return have


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu-dir", default=None,
                    help="native FMUs to use (default: built from this checkout into a temporary folder)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "closed_loop_tables_results.txt"))
    ap.add_argument("--variants", default=",".join(r.name for r in VEHICLE_RUNS))
    ap.add_argument("--packages", default=f"{MOTION},{FORCE}")
    ap.add_argument("--dts", default=",".join(f"{d:g}" for d in DTS))
    ap.add_argument("--ivp-stop", type=float, default=0.1, help="span of the solve_ivp check [s]")
    args = ap.parse_args(argv)
    fmu_tmp = tempfile.TemporaryDirectory() if args.fmu_dir is None else None
    fmus = ensure_fmus(Path(args.fmu_dir or fmu_tmp.name))
    variants = args.variants.split(",")
    dts = tuple(float(d) for d in args.dts.split(","))
    runs = {r.name: r for r in VEHICLE_RUNS}
    lines: list[str] = []
    t_start = time.perf_counter()

    def emit(s: str) -> None:
        print(s, flush=True)
        lines.append(s)

    emit(f"check: fine continuous reference against solve_ivp (DOP853, rtol 1e-11), "
         f"fra4_120kmh, {args.ivp_stop:g} s, max over w, phi_x, phi_y, w_j, S_j / peak: "
         f"{solve_ivp_check(runs['fra4_120kmh'], args.ivp_stop):.1e}")
    refs = {v: References(runs[v], STOPS.get(v, STOP)) for v in variants}
    table: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        pkgs = {p.name: p for p in packages()}
        for name in args.packages.split(","):
            pkg = pkgs[name]
            ssp = pack_ssp(Path(tmp) / pkg.file_name, pkg.default, fmus, dict(pkg.variants))
            emit(f"\n{name}: variant, master, dt [ms], reference: disp phi_x phi_y Q S_ws N")
            with SSPRunner(ssp) as runner:
                for v in variants:
                    ref = refs[v]
                    for dt in dts:
                        n = len(ref.grid(dt))
                        cont, foh = ref.continuous(dt), ref.foh(dt)
                        for m in MASTERS[name]:
                            try:
                                with warnings.catch_warnings(record=True) as caught:
                                    warnings.simplefilter("always", ValidityWarning)
                                    rec = aligned(run_master(ssp, runner, name, m, v, ref.stop, dt), dt, n)
                                for w in caught:   # the runner's contact flags, one line each
                                    emit(f"{v:20s} {m:15s} {dt * 1e3:5.2f} flag: "
                                         f"{str(w.message).split(': a linear')[0]}")
                            except Exception as exc:   # a blown-up run fails in an FMU or master
                                emit(f"{v:20s} {m:15s} {dt * 1e3:5.2f} failed: {exc}")
                                rec = None
                            if rec is not None and m == "jacobi" and dt == 1e-3:
                                t = ref.grid(dt)   # the library's own evaluation, not rail_samples
                                dr = max(np.nanmax(np.abs(rec[f"track.h{j}"] - ref.prof.h(t)[:, j - 1]))
                                         for j in range(1, 5))
                                dr2 = np.abs(ref.rails(dt)[0][:n] - ref.prof.h(t)).max()
                                emit(f"{v:20s} rail samples at 1 ms: max |track.h_j - profile.h| = "
                                     f"{dr:.1e} m, of rail_samples {dr2:.1e} m")
                            for rname, rdict in (("FOH", foh), ("continuous", cont)):
                                e = (errors(rec, rdict, ref.N0, name) if rec is not None
                                     else {k: math.inf for k in ("disp", "phi_x", "phi_y", "Q", "S_ws", "N")})
                                table[(name, v, m, dt, rname)] = e
                                emit(f"{v:20s} {m:15s} {dt * 1e3:5.2f} {rname:10s} "
                                     + " ".join(f"{e[k]:9.2e}" for k in ("disp", "phi_x", "phi_y", "Q", "S_ws", "N")))
    emit(f"\nwall time {time.perf_counter() - t_start:.0f} s")
    emit("\n" + summary(table, variants))
    for name in args.packages.split(","):
        for rname in ("FOH", "continuous"):
            emit("\n" + markdown(table, name, rname, variants))
    Path(args.out).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
