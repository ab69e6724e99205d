"""The motion-coupled vehicle SSP (vehicle_system_motion_native.ssp of
plate3dof.cosim.ssp_packages, docs/closed_loop.md) in libcosim, with the native wheelset that
carries the axle-box springs (Plate3dofWheelsetSpring2.fmu, docs/native_wheelset.md).
The dipped joint at 100 km/h from the flat start (the 7-DOF model at rest is the reference):
displacement errors at 1 and 0.5 ms, and the decay of the plate's S_j after the joint at 1.5 ms
(inside the force-coupled package's unstable window) and at 10 ms.

    PYTHONPATH=src python benchmarks/vehicle_ssp_motion.py NATIVE_FMU_DIR
    PYTHONPATH=src python benchmarks/vehicle_ssp_motion.py NATIVE_FMU_DIR table

    PYTHONPATH=src python benchmarks/vehicle_ssp_motion.py NATIVE_FMU_DIR stability

    PYTHONPATH=src python benchmarks/vehicle_ssp_motion.py NATIVE_FMU_DIR speed

`speed`: the package per step in the project's master, libcosim and ecos, side by side in one
run (the results file's last section).

`table`: every variant of the package, libcosim and the project's master (Jacobi, Gauss-Seidel,
iterative), dt = 4, 2, 1, 0.5, 0.25 ms, 1 s (the dipped joint 1.5 s): the largest error of the displacements w_j and of
the springs' forces from the recorded motions, k_j (h_j - w_j) + b_j (dh_j - dw_j), relative to
the peak, against the 7-DOF model on the same rail samples started in its steady state on the
rails' initial ramp (the co-simulation starts there); and the observed order between
neighbouring step sizes (benchmarks/vehicle_ssp_motion_results.txt).

`stability`: the dipped joint, 3 s, in the project's master with each scheme at dt = 0.1 ...
10 ms (vehicle_ssp.SCAN): stable when the deviation of w_j from the 7-DOF model (from the flat
start) over the last fifth of the run stays below its maximum over the first half.
"""
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from vehicle_ssp import GROUPS, reference  # noqa: E402

from plate3dof.cosim.ssp import pack_ssp, run_ssp_libcosim  # noqa: E402
from plate3dof.cosim.ssp_packages import vehicle_motion_ssp_system, vehicle_run  # noqa: E402

# the one definition lives in the library (vehicle_system_motion_native.ssp); kept under the
# benchmark's old name
motion_system = vehicle_motion_ssp_system


def main() -> None:
    run = vehicle_run("dipped_joint_100kmh")
    with tempfile.TemporaryDirectory() as tmp:
        fmus = {q.name: q for q in Path(sys.argv[1]).glob("*.fmu")}
        ssp = pack_ssp(Path(tmp) / "motion.ssp", motion_system(run), fmus)
        cols = list(GROUPS["w"]) + list(GROUPS["S"])
        for dt in (1e-3, 5e-4):
            lc = run_ssp_libcosim(ssp, outputs=cols, stop_time=1.5, step_size=dt)
            ref = reference(run, dt, 1.5, np.zeros(14))
            e = max(np.abs(lc[c] - ref[nm][1:1 + len(lc)]).max() / np.abs(ref[nm]).max()
                    for c, nm in GROUPS["w"].items())
            print(f"dt {dt * 1e3:g} ms: displacement error {e:.2e} of the peak")
        for dt in (1.5e-3, 1e-2):
            lc = run_ssp_libcosim(ssp, outputs=cols, stop_time=dt * round(3.0 / dt), step_size=dt)
            S = np.abs(np.column_stack([lc[c] for c in GROUPS["S"]])).max(axis=1)
            n = len(S)
            print(f"dt {dt * 1e3:g} ms: max |S_j| first half {S[:n // 2].max():.0f} N, "
                  f"last fifth {S[-n // 5:].max():.0f} N")


def table() -> None:
    import math

    from plate3dof.cosim.ssp import SSPRunner, resolve
    from plate3dof.cosim.ssp_packages import AXLES, VEHICLE_RUNS, packages
    from plate3dof.vehicle_system import wagon_system
    from vehicle_ssp import profile

    mot = [f"plate.{n}{j}" for n in ("w", "dw") for j in range(1, 5)] + [
        f"{ws}.{n}_{side}" for ws, _, _ in AXLES for n in ("h", "dh") for side in ("L", "R")]
    (pkg,) = [p for p in packages() if p.name == "vehicle_system_motion_native"]
    vs = wagon_system()
    dts = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4)
    with tempfile.TemporaryDirectory() as tmp:
        fmus = {q.name: q for q in Path(sys.argv[1]).glob("*.fmu")}
        ssp = pack_ssp(Path(tmp) / pkg.file_name, pkg.default, fmus, dict(pkg.variants))
        print("variant, master, dt [ms]: w error, S error (of the peak); order w / S from the "
              "next larger dt")
        with SSPRunner(ssp) as runner:
            for run in VEHICLE_RUNS:
                stop = 1.5 if run.name.startswith("dipped") else 1.0
                plate = resolve(ssp, run.name).components["plate"][1]
                prof = profile(run)
                x0 = vs.system.on_ramp(prof.h(np.zeros(1))[0], prof.dh(np.zeros(1))[0])
                last = {}
                for dt in dts:
                    ref = reference(run, dt, stop, x0)
                    own = {scheme: (runner.run(run.name, stop_time=stop, step_size=dt, outputs=mot,
                                               scheme=scheme), 0)
                           for scheme in ("jacobi", "gauss-seidel", "iterative")}
                    passes = runner.last.iterations.mean()
                    lc = run_ssp_libcosim(ssp, run.name, outputs=mot, stop_time=stop, step_size=dt)
                    for master, (res, first) in {"libcosim": (lc, 1), **own}.items():
                        n = len(res)
                        ew = max(np.abs(res[f"plate.w{j}"] - ref[f"w{j}"][first:first + n]).max()
                                 / np.abs(ref[f"w{j}"]).max() for j in range(1, 5))
                        eS = 0.0
                        for ws, _, (left, right) in AXLES:
                            for side, j in (("L", left), ("R", right)):
                                S = (plate[f"k{j}"] * (res[f"{ws}.h_{side}"] - res[f"plate.w{j}"])
                                     + plate[f"b{j}"] * (res[f"{ws}.dh_{side}"] - res[f"plate.dw{j}"]))
                                r = ref[f"S{j}"][first:first + n]
                                eS = max(eS, np.abs(S - r).max() / np.abs(ref[f"S{j}"]).max())
                        order = ""
                        if master in last:
                            pw, pS, pdt = last[master]
                            k = math.log(pdt / dt)
                            order = f"  order {math.log(pw / ew) / k:.1f} / {math.log(pS / eS) / k:.1f}"
                        last[master] = (ew, eS, dt)
                        extra = f"  passes {passes:.2f}" if master == "iterative" else ""
                        print(f"{run.name:20s} {master:12s} {dt * 1e3:5.2f}: w {ew:.2e}  S {eS * 100:.3g} %"
                              + order + extra, flush=True)


def stability() -> None:
    from plate3dof.cosim.ssp import SSPRunner
    from plate3dof.cosim.ssp_packages import packages
    from vehicle_ssp import SCAN

    (pkg,) = [p for p in packages() if p.name == "vehicle_system_motion_native"]
    run = vehicle_run("dipped_joint_100kmh")
    cols = list(GROUPS["w"])
    with tempfile.TemporaryDirectory() as tmp:
        fmus = {q.name: q for q in Path(sys.argv[1]).glob("*.fmu")}
        ssp = pack_ssp(Path(tmp) / pkg.file_name, pkg.default, fmus, dict(pkg.variants))
        with SSPRunner(ssp) as runner:
            for scheme in ("jacobi", "gauss-seidel", "iterative"):
                marks = []
                for dt in SCAN:
                    stop = dt * round(3.0 / dt)
                    try:
                        res = runner.run(run.name, stop_time=stop, step_size=dt, outputs=cols,
                                         scheme=scheme)
                    except Exception:   # a blown-up run fails inside an FMU or the master
                        marks.append(f"{dt * 1e3:g}(FAILED)")
                        continue
                    ref = reference(run, dt, stop, np.zeros(14))
                    e = np.max([np.abs(res[c] - ref[nm]) for c, nm in GROUPS["w"].items()], axis=0)
                    n = len(e)
                    ok = bool(np.all(np.isfinite(e)) and e[-n // 5:].max() < e[:n // 2].max())
                    marks.append(f"{dt * 1e3:g}" + ("" if ok else "(UNSTABLE)"))
                print(f"dipped_joint_100kmh  {scheme:12s} stable at dt [ms]: " + " ".join(marks),
                      flush=True)


def speed() -> None:
    """The package per step in the project's master (compiled Jacobi), libcosim and ecos, side
    by side in one run: FRA 4 at 120 km/h at 1 ms, each recording plate.w1 a step; the cost of a
    step is the wall time of a 2 s run less that of a 0.2 s run, over the 1800 steps between
    (process start and loading cancel), best of 3."""
    import time

    from plate3dof.cosim.ssp import SSPRunner, run_ssp_ecos
    from plate3dof.cosim.ssp_packages import packages

    (pkg,) = [p for p in packages() if p.name == "vehicle_system_motion_native"]
    name, dt, cols = "fra4_120kmh", 1e-3, ["plate.w1"]
    with tempfile.TemporaryDirectory() as tmp:
        fmus = {q.name: q for q in Path(sys.argv[1]).glob("*.fmu")}
        ssp = pack_ssp(Path(tmp) / pkg.file_name, pkg.default, fmus, dict(pkg.variants))
        runner = SSPRunner(ssp)
        engines = {
            "project's master (Jacobi)": lambda stop: runner.run(name, stop_time=stop, step_size=dt,
                                                                 outputs=cols)["plate.w1"][-1],
            "libcosim": lambda stop: run_ssp_libcosim(ssp, name, outputs=cols, stop_time=stop,
                                                      step_size=dt)["plate.w1"][-1],
            "ecos": lambda stop: run_ssp_ecos(ssp, name, outputs=cols, stop_time=stop,
                                              step_size=dt)["plate.w1"][-1],
        }
        last = {}
        for label, fn in engines.items():
            fn(0.2)   # warm: extraction, caches
            walls = {}
            for stop in (0.2, 2.0):
                best = math.inf
                for _ in range(3):
                    t = time.perf_counter()
                    last[label] = fn(stop)
                    best = min(best, time.perf_counter() - t)
                walls[stop] = best
            per = (walls[2.0] - walls[0.2]) / 1800
            print(f"{label:28s} {per * 1e6:8.1f} us per step   w1(2 s) = {last[label]:.12e} m",
                  flush=True)
        runner.close()


if __name__ == "__main__":
    {"table": table, "stability": stability, "speed": speed}.get(" ".join(sys.argv[2:]), main)()
