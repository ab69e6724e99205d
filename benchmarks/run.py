"""plate3dof benchmarks: ratios, measured side by side in one run on one machine.

  1. plate FMU per-step cost in fmpy / a pythonfmu FMU with the same variables that only copies
     inputs to outputs (goal <= 1.3x). The copy FMU's script is generated here from
     PLATE_VARIABLES and built into a temporary folder.
  2. a loop of scipy.signal.lsim over the 72 runs of the paper matrix / the batch solver on the
     same runs keeping the running statistics the key figures need (goal >= 10x), with the
     ratio and the memory per run when it keeps all histories, and the largest deviation
     between lsim and the batch solver (goal <= 1e-9).
  3. the same FMU sweep on a LocalCluster of 1 worker / of 2 workers (goal >= 1.7x).
  4. plate3dof's co-simulation master (cosim.ssp.run_ssp) / fmpy.simulate_ssp on the same .ssp.
  5. in the project's C test host (tests/c_host/fmi2_host.c), per step (set 8 inputs, get every
     output, doStep): the native plate FMU / the native copy-only FMU (goal <= 2x); with
     valgrind installed also the instructions per step of both (callgrind), a ratio free of
     the machine's noise.
  6. in the same host: the pythonfmu plate FMU / the native plate FMU (goal >= 20x).
  7. in the project's master (cosim.master on fmpy), per step of the plate fed from input
     arrays: the pythonfmu plate FMU / the native plate FMU (goal >= 3x).
  8. the cost of a step-size change in the native plate (a new matrix exponential): the host
     cycling through 64 step sizes / one step size, and the difference in microseconds.
  9. the railway wagon SSP with pythonfmu FMUs / with native FMUs (railway_wagon.ssp vs
     railway_wagon_native.ssp, the same variant on the same engine, plate3dof's SSP runner):
     wall time per simulated second.
  10. ride: the time-domain Monte Carlo reaching 1 % standard error / the spectral RMS (plate3dof.ride),
     the wagon on FRA 4 at 30 speeds (goal >= 100x).
  11. the native wagon SSP (railway_wagon_native.ssp, plate3dof's SSP runner) on FRA 4 at 80 km/h
     (a random-track source of 2048 harmonics) / on the wedge (an obstacle source), per step
     (goal <= 2x: the random source's phasor recurrence, docs/native_sources.md).
  12. the vehicle-system SSP (vehicle_system_native.ssp, FRA 4 at 120 km/h, 1 ms) per simulated
     second: in the project's master (each scheme), in libcosim (this package and the motion-
     coupled one recommended for it), and the monolithic 7-DOF model (plate3dof.vehicle_system's
     exact stepper on the same rail samples: the Python loop, and the batch solver per run),
     side by side; the ratio is the project's master (Jacobi) / libcosim.
  13. lift-off: in the C test host, per step, the native plate with unilateral = true on the wagon
     (plate3dof.vehicles.wagon) over a 50 mm dipped joint at 160 km/h, its four contact events
     located inside the steps / the same run with unilateral = false (goal <= 3x).
  14. in the C test host, per step (get h1..h4, dh1..dh4, doStep at 1 ms): the native rail source
     (FRA 4 at 80 km/h, its default 2048 harmonics) / the native obstacle source (its default
     obstacles); goal: the rail source's step <= 5 us (issue 16), with valgrind also the
     instructions per step of both.

    python benchmarks/run.py                 # full sizes
    python benchmarks/run.py --quick         # small sizes (CI: it must run, speed is not asserted)
    python benchmarks/run.py --write-readme  # also put the results into docs/benchmarks.md "## Performance"

Times are wall-clock minima over repetitions (the machine may be shared); every ratio is of two
measurements taken in this one run.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "docs" / "benchmarks.md"   # the page that holds the "## Performance" section
PERF_HEADING = "## Performance"


@dataclass
class Item:
    number: int
    title: str
    ratio: float | None
    goal: str
    detail: str
    values: dict = field(default_factory=dict)

    def line(self) -> str:
        r = "skipped" if self.ratio is None else f"{self.ratio:.2f}x"
        return f"{self.number}. {self.title}: {r} (goal {self.goal}); {self.detail}"


def best_of(fn: Callable[[], object], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import fmpy
    import scipy

    return (f"{cpu}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
            f"fmpy {fmpy.__version__}")


# --- item 1: plate FMU vs a copy-only FMU with the same variables ---------------------------------
COPY_SCRIPT = '''\
"""Benchmark twin of the plate FMU: the same variables (generated from PLATE_VARIABLES), no
physics: each step copies the inputs to the outputs. pythonfmu's plain attribute registration."""
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

VARIABLES = {variables!r}
INPUTS = {inputs!r}


class Plate3dofBenchCopy(Fmi2Slave):
    author = "plate3dof benchmarks"
    description = "copies inputs to outputs; the variables of the plate FMU"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._outputs = [n for n, c, _, _, _ in VARIABLES if c == "output"]
        for name, causality, typ, variability, start in VARIABLES:
            setattr(self, name, start)
            cls = Real if typ == "Real" else Boolean
            self.register_variable(cls(name, causality=getattr(Fmi2Causality, causality),
                                       variability=getattr(Fmi2Variability, variability)))

    def do_step(self, current_time, step_size):
        u = [getattr(self, n) for n in INPUTS]
        for i, n in enumerate(self._outputs):
            setattr(self, n, u[i % len(u)] if n != "liftoff" else False)
        return True
'''


LEAN_COPY_SCRIPT = '''\
"""Benchmark twin of the plate FMU with the plate's value interface: the same variables
(generated from PLATE_VARIABLES), values in a list indexed by value reference, get_real and
set_real overridden; each step copies the inputs to the outputs."""
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

VARIABLES = {variables!r}
INPUTS = {inputs!r}


class Plate3dofBenchLeanCopy(Fmi2Slave):
    author = "plate3dof benchmarks"
    description = "copies inputs to outputs; the variables and value interface of the plate FMU"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._vals = [start for _, _, _, _, start in VARIABLES]
        self._in = [i for i, v in enumerate(VARIABLES) if v[0] in INPUTS]
        self._outs = [i for i, v in enumerate(VARIABLES) if v[1] == "output" and v[2] == "Real"]
        for i, (name, causality, typ, variability, start) in enumerate(VARIABLES):
            cls = Real if typ == "Real" else Boolean
            self.register_variable(cls(name, causality=getattr(Fmi2Causality, causality),
                                       variability=getattr(Fmi2Variability, variability),
                                       getter=lambda i=i: self._vals[i],
                                       setter=lambda x, i=i: self._vals.__setitem__(i, x)))

    def get_real(self, vrs):
        vals = self._vals
        return [vals[vr] for vr in vrs]

    def set_real(self, vrs, values):
        vals = self._vals
        for vr, v in zip(vrs, values):
            vals[vr] = v

    def do_step(self, current_time, step_size):
        vals = self._vals
        u = [vals[i] for i in self._in]
        for k, i in enumerate(self._outs):
            vals[i] = u[k % len(u)]
        return True
'''


def copy_fmu(out_dir: Path, lean: bool = False) -> Path:
    """Generate a copy FMU's script from PLATE_VARIABLES and build it with pythonfmu. lean: with
    list-based get_real/set_real like the plate FMU's (the plain one uses pythonfmu's getters)."""
    from pythonfmu.builder import FmuBuilder

    from plate3dof.variables import INPUT_NAMES, PLATE_VARIABLES

    table = []
    for v in PLATE_VARIABLES:
        variability = v.variability or ("tunable" if "arameter" in v.causality
                                        else "discrete" if v.type == "Boolean" else "continuous")
        start = v.start if v.start is not None else (False if v.type == "Boolean" else 0.0)
        table.append((v.name, v.causality, v.type, variability, start))
    # each its own module name: two FMUs sharing one cannot live in one process
    template, name = (LEAN_COPY_SCRIPT, "lean_copy") if lean else (COPY_SCRIPT, "copy")
    script = out_dir / f"plate3dof_bench_{name}.py"
    script.write_text(template.format(variables=table, inputs=list(INPUT_NAMES)))
    return Path(FmuBuilder.build_FMU(script, dest=out_dir))


def per_step_loop(fmu_path: Path, n_steps: int, dt: float = 1e-3) -> Callable[[], None]:
    """One instance, initialised once; each call: n_steps of setReal(inputs), getReal(outputs),
    doStep, as a master does."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from plate3dof.outputs import OUTPUT_NAMES
    from plate3dof.variables import INPUT_NAMES

    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    in_vr = [vr[n] for n in INPUT_NAMES]
    out_vr = [vr[n] for n in OUTPUT_NAMES]
    t = dt * np.arange(n_steps)
    u = np.column_stack([0.01 * np.sin(2 * np.pi * 3 * t + j) for j in range(4)]
                        + [0.01 * 6 * np.pi * np.cos(2 * np.pi * 3 * t + j) for j in range(4)]).tolist()
    clock = [0.0]

    def run() -> None:
        for k in range(n_steps):
            fmu.setReal(in_vr, u[k])
            fmu.getReal(out_vr)
            fmu.doStep(clock[0], dt)
            clock[0] += dt
    return run


def item1(fmu_dir: Path, tmp: Path, quick: bool) -> Item:
    from plate3dof.sweep import find_plate_fmu

    plate = find_plate_fmu(fmu_dir, prefer="pythonfmu")
    n, repeat = (300, 3) if quick else (5000, 7)
    # build before any FMU is loaded: a loaded pythonfmu FMU puts its resources (with its own
    # copy of pythonfmu, without the binaries) first on sys.path, and a later build would use it
    copies = {"copy": copy_fmu(tmp), "lean": copy_fmu(tmp, lean=True)}
    runs = {"plate": per_step_loop(plate, n), **{k: per_step_loop(p, n) for k, p in copies.items()}}
    best = {k: float("inf") for k in runs}
    for _ in range(repeat):          # interleaved, so all see the same machine load
        for k, fn in runs.items():
            best[k] = min(best[k], best_of(fn, 1))
    per = {k: v / n * 1e6 for k, v in best.items()}
    return Item(1, "plate FMU / copy-only FMU, per step in fmpy", per["plate"] / per["copy"], "<= 1.3x",
                f"{per['plate']:.1f} us vs {per['copy']:.1f} us per step (setReal 8 inputs, getReal "
                f"44 outputs, doStep; {n} steps); against a copy FMU with the plate's list-based "
                f"value interface ({per['lean']:.1f} us): {per['plate'] / per['lean']:.2f}x",
                {"plate_us": per["plate"], "copy_us": per["copy"], "lean_copy_us": per["lean"],
                 "steps": n})


# --- item 2: batch solver vs a loop of scipy.signal.lsim --------------------------------------------
# what a sweep keeps of each run: every key figure of report.key_figures follows from the
# running mean, mean square and extremes of these outputs
FIGURE_OUTPUTS = ("w", "phi_x", "phi_y", "ddw", "Q1", "Q2", "Q3", "Q4",
                  "unload1", "unload2", "unload3", "unload4")


def _peak_bytes(fn: Callable[[], object]) -> int:
    import tracemalloc

    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def item2(quick: bool) -> Item:
    from scipy.signal import lsim

    from plate3dof import OutputMap, PlateModel, paper_matrix, time_grid
    from plate3dof.batch import sample_excitations, simulate_batch, simulate_batch_stats
    from plate3dof.outputs import OUTPUT_INDEX, peak_relative_errors, state_space

    runs = paper_matrix()
    stop, dt = (0.2, 1e-3) if quick else (2.0, 1e-3)
    repeat = 1 if quick else 7
    t = time_grid(stop, dt)
    h, dh = sample_excitations([r.excitation for r in runs], t)
    params = [r.params for r in runs]
    out = {}

    def batch() -> None:
        out["batch"] = simulate_batch(params, h, dh, dt).y

    def batch_stats() -> None:
        out["stats"] = simulate_batch_stats(params, (h, dh), len(t), dt, FIGURE_OUTPUTS)

    def lsim_loop() -> None:
        ys = []
        for i, p in enumerate(params):
            mdl = PlateModel(p)
            # the Heaviside at t0 acts through the dampers: the state starts at Br h(t0)
            _, y, _ = lsim(state_space(mdl), np.hstack([h[i], dh[i]]), t, X0=mdl.Br @ h[i, 0],
                           interp=True)
            ys.append(y + OutputMap(mdl).matrices[3])
        out["lsim"] = np.array(ys)

    t_lsim = t_batch = t_stats = float("inf")
    for _ in range(repeat):   # interleaved, so all three see the same machine load
        t_lsim = min(t_lsim, best_of(lsim_loop, 1))
        t_batch = min(t_batch, best_of(batch, 1))
        t_stats = min(t_stats, best_of(batch_stats, 1))
    dev = max(max(peak_relative_errors(a, b, lever=0.5).values())
              for a, b in zip(out["batch"], out["lsim"]))
    # the running statistics against the full histories they summarise
    full = out["batch"][..., [OUTPUT_INDEX[n] for n in FIGURE_OUTPUTS]]
    st = out["stats"]
    dev_stats = float(max(np.abs(st.max - full.max(axis=1)).max() / np.abs(full).max(),
                          np.abs(st.rms - np.sqrt(np.mean(full ** 2, axis=1))).max() / np.abs(full).max()))
    out.clear()
    R = len(runs)
    mem = {k: _peak_bytes(f) / R for k, f in (("all", batch), ("stats", batch_stats))}
    out.clear()
    return Item(2, "lsim loop / batch solver (running statistics), 72-run paper matrix",
                t_lsim / t_stats, ">= 10x",
                f"{t_lsim * 1e3:.0f} ms vs {t_stats * 1e3:.0f} ms for {R} runs x {len(t)} points "
                f"keeping the running statistics of the {len(FIGURE_OUTPUTS)} outputs of the key "
                f"figures ({mem['stats'] / 1e3:.0f} kB a run); keeping all histories "
                f"{t_batch * 1e3:.0f} ms ({t_lsim / t_batch:.1f}x, {mem['all'] / 1e6:.2f} MB a run); "
                f"largest deviation from lsim {dev:.1e} of the run's peak (goal <= 1e-9), "
                f"statistics vs histories {dev_stats:.0e}",
                {"lsim_s": t_lsim, "batch_s": t_batch, "stats_s": t_stats, "deviation": dev,
                 "stats_deviation": dev_stats, "points": len(t), "bytes_per_run_all": mem["all"],
                 "bytes_per_run_stats": mem["stats"]})


# --- item 3: the FMU sweep on 1 vs 2 local workers ----------------------------------------------------
def item3(fmu_dir: Path, tmp: Path, quick: bool) -> Item:
    from dask.distributed import Client

    from plate3dof.sweep import local_cluster, run_sweep, sweep_from_dict

    # the pythonfmu plate and source, as this item has measured from the start: a native run
    # costs less than the cluster's own per-task overhead, so it would measure Dask alone
    py_dir = tmp / "fmu_pythonfmu"
    py_dir.mkdir(exist_ok=True)
    for f in fmu_dir.glob("*.fmu"):
        if "Native" not in f.stem and not (py_dir / f.name).exists():
            (py_dir / f.name).symlink_to(f.resolve())

    n_k, stop = (4, 0.2) if quick else (16, 2.0)
    d = {"name": "bench", "method": "fmu", "stop_time": stop, "step_size": 1e-3,
         "base": {"source": {"kind": "heaviside", "amplitude": 0.005}},
         "vary": {"plate": ["M0", "M5"], "k1": list(np.linspace(1.5e4, 2.5e4, n_k))}}
    sw = sweep_from_dict(d, "bench")
    # both clusters up at once (an idle one costs nothing), runs interleaved 1, 2, 1, 2, ...
    # so that both see the same machine load; the first round also warms the workers' FMUs
    clusters = {w: local_cluster(w) for w in (1, 2)}
    clients = {w: Client(c) for w, c in clusters.items()}
    times = {1: float("inf"), 2: float("inf")}
    try:
        for w, c in clients.items():
            c.wait_for_workers(w)
        for _ in range(1 if quick else 3):
            for w, c in clients.items():
                times[w] = min(times[w], best_of(lambda: run_sweep(sw, client=c, fmu_dir=py_dir,
                                                                   progress=False), 1))
    finally:
        for w in (1, 2):
            clients[w].close()
            clusters[w].close()
    n = len(sw.runs())
    what = "pythonfmu Heaviside source FMU driving the pythonfmu plate FMU"
    return Item(3, "FMU sweep on 1 / 2 LocalCluster workers", times[1] / times[2], ">= 1.7x",
                f"{times[1]:.2f} s vs {times[2]:.2f} s for {n} runs x {sw.n_steps} steps ({what})",
                {"one_s": times[1], "two_s": times[2], "runs": n, "steps": sw.n_steps})


# --- item 4: plate3dof's master vs fmpy.simulate_ssp --------------------------------------------------------
SSP_TIMER = """
import sys, time
ssp, stop, dt, which = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
if which == "master":
    from plate3dof.cosim.ssp import run_ssp
    run = lambda: run_ssp(ssp, stop_time=stop, step_size=dt)
else:
    from fmpy.ssp.simulation import simulate_ssp
    import plate3dof.cosim.teardown   # its atexit release: a clean exit (docs/fmus.md)
    run = lambda: simulate_ssp(ssp, stop_time=stop, step_size=dt)
t = time.perf_counter()
res = run()
print(time.perf_counter() - t, len(res), flush=True)
"""


def _ssp_time(ssp: Path, stop: float, dt: float, which: str, tries: int = 3) -> float:
    """One run in a fresh process: fmpy.simulate_ssp cannot load a second copy of a pythonfmu
    FMU into a process that already ran one (each run extracts its own copy). The child exits
    normally (plate3dof.cosim.teardown makes that safe) and must exit 0; a failed run is
    repeated."""
    import subprocess

    why = ""
    for _ in range(tries):
        r = subprocess.run([sys.executable, "-c", SSP_TIMER, str(ssp), repr(stop), repr(dt), which],
                           capture_output=True, text=True, timeout=900)
        parts = r.stdout.split()
        if r.returncode == 0 and len(parts) >= 2:   # timed, finished and exited cleanly
            return float(parts[-2])
        why = (r.stderr.strip().splitlines() or [f"exit status {r.returncode}"])[-1]
    raise RuntimeError(f"{which} on {ssp.name} failed {tries} times: {why}")


def item4(fmu_dir: Path, tmp: Path, quick: bool) -> Item:
    from plate3dof.cosim.ssp_packages import build_ssps

    ssps = {Path(p).stem: Path(p) for p in build_ssps(fmu_dir, tmp / "ssp")}
    ssp = ssps.get("railway_wagon") or next(iter(ssps.values()))
    stop, dt = (0.1, 1e-3) if quick else (2.0, 1e-3)
    repeat = 1 if quick else 3
    t_master = t_fmpy = float("inf")
    try:
        for _ in range(repeat):   # interleaved, one fresh process per run
            t_master = min(t_master, _ssp_time(ssp, stop, dt, "master"))
            t_fmpy = min(t_fmpy, _ssp_time(ssp, stop, dt, "fmpy"))
    except RuntimeError as e:
        return Item(4, "plate3dof master / fmpy.simulate_ssp, same .ssp", None, "report",
                    f"failed: {e}")
    return Item(4, "plate3dof master / fmpy.simulate_ssp, same .ssp", t_master / t_fmpy,
                "report (< 1: ours faster)",
                f"{t_master:.2f} s vs {t_fmpy:.2f} s on {ssp.name}, {round(stop / dt)} steps of {dt} s "
                "(fmpy's run ignores the SSP's parameter bindings, ours applies them)",
                {"master_s": t_master, "fmpy_s": t_fmpy, "ssp": ssp.name})


# --- items 5-8: the native plate FMU in the C test host and in the master ---------------------------
def native_fmus(fmu_dir: Path, tmp: Path) -> dict[str, Path]:
    """The native plate (FMI 2.0) from fmu_dir if built there, else built here, and the native
    copy-only FMU with the same variables (fmu_src/native/copy), this machine's binary only."""
    from plate3dof.fmu_build.native import build_native

    plate = fmu_dir / "Plate3dofNative2.fmu" if fmu_dir else None
    if plate is None or not plate.exists():
        plate = build_native(tmp / "native", "plate", (2,), platforms="host")["Plate3dofNative2"]
    copy = build_native(tmp / "native", "copy", (2,), platforms="host")["Plate3dofCopy2"]
    return {"native": plate, "copy": copy}


def _host():
    sys.path.insert(0, str(ROOT / "tests"))
    import host_support

    return host_support


def _bench_args(f, steps: int, reps: int, extra: tuple[str, ...] = ()) -> list[str]:
    """The host's --bench arguments: set 8 inputs (a constant Heaviside), get every output and
    liftoff, doStep at 1 ms."""
    from plate3dof.outputs import OUTPUT_NAMES
    from plate3dof.variables import INPUT_NAMES

    return f.args(dt=1e-3, steps=steps, inputs=INPUT_NAMES, outputs=OUTPUT_NAMES,
                  bool_outputs=["liftoff"], heaviside=[0.01, 0.0, 0.005, 0.0, 0.0, 0.0, 0.0, 0.0],
                  logging=False, extra=["--bench", str(reps), *extra])


def host_bench(exe: Path, fmu: Path, tmp: Path, steps: int, reps: int, env: dict | None = None,
               extra: tuple[str, ...] = ()) -> tuple[float, int]:
    """ns per step of the host's --bench (best of reps) and the host's exit status (a pythonfmu
    FMU may crash the process at exit, after the numbers were printed: docs/native_hosts.md)."""
    hs = _host()
    f = hs.HostFmu.read(fmu, tmp / "unzipped")
    r = hs.run_host(exe, _bench_args(f, steps, reps, extra), env=env)
    best = [ln for ln in r.stdout.splitlines() if ln.startswith("ns_per_step ")]
    if not best:
        raise RuntimeError(f"the C host failed on {fmu.name} (exit {r.returncode}): {r.stderr[-1500:]}")
    return float(best[-1].split()[1]), r.returncode


def host_instructions(exe: Path, fmu: Path, tmp: Path, steps: int) -> int | None:
    """Instructions per step of the host's --bench under valgrind's callgrind (None without
    valgrind): unlike wall time, the same on every run, so the item-5 ratio can be read without
    the machine's noise. The host's setup (loading, instantiation) is taken out by running
    `steps` and 2 `steps` steps and taking the difference."""
    import shutil
    import subprocess

    if shutil.which("valgrind") is None:
        return None
    f = _host().HostFmu.read(fmu, tmp / "unzipped")
    counts = []
    for n in (steps, 2 * steps):
        out = tmp / "callgrind.out"
        r = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                            str(exe), *map(str, _bench_args(f, n, 1))], capture_output=True, text=True)
        m = re.search(r"refs:\s+([\d,]+)", r.stderr)
        if r.returncode != 0 or not m:
            return None
        counts.append(int(m.group(1).replace(",", "")))
    return round((counts[1] - counts[0]) / steps)


def items5to8(fmu_dir: Path, tmp: Path, quick: bool) -> list[Item]:
    from plate3dof.sweep import find_plate_fmu

    hs = _host()
    exe = hs.build_host(tmp / "host")
    fmus = {**native_fmus(fmu_dir, tmp), "pythonfmu": find_plate_fmu(fmu_dir, prefer="pythonfmu")}
    steps, py_steps, reps, repeat = (2000, 200, 2, 1) if quick else (100_000, 5000, 3, 3)
    ns = {k: float("inf") for k in ("native", "copy", "pythonfmu", "native_dt64")}
    py_exits = []
    env_py = hs.pythonfmu_env()
    for _ in range(repeat):   # interleaved, so all see the same machine load
        ns["native"] = min(ns["native"], host_bench(exe, fmus["native"], tmp, steps, reps)[0])
        ns["copy"] = min(ns["copy"], host_bench(exe, fmus["copy"], tmp, steps, reps)[0])
        ns["native_dt64"] = min(ns["native_dt64"], host_bench(exe, fmus["native"], tmp, steps // 10,
                                                              reps, extra=("--dt-cycle", "64"))[0])
        t, rc = host_bench(exe, fmus["pythonfmu"], tmp, py_steps, reps, env=env_py)
        ns["pythonfmu"] = min(ns["pythonfmu"], t)
        py_exits.append(rc)
    us = {k: v / 1e3 for k, v in ns.items()}
    crashes = sum(rc != 0 for rc in py_exits)
    n_ir = 2000 if quick else 20000
    ir = {k: host_instructions(exe, fmus[k], tmp, n_ir) for k in ("native", "copy")}
    ir_text = (f"; instructions per step (valgrind, the same on every run): {ir['native']} vs "
               f"{ir['copy']}, {ir['native'] / ir['copy']:.2f}x" if None not in ir.values()
               else "; valgrind not installed: no instruction counts")
    items = [
        Item(5, "native plate / native copy-only FMU, per step in the C test host",
             us["native"] / us["copy"], "<= 2x",
             f"{us['native']:.2f} us vs {us['copy']:.2f} us per step (set 8 inputs, get 44 "
             f"outputs + liftoff, doStep; {steps} steps){ir_text}",
             {"native_us": us["native"], "copy_us": us["copy"], "steps": steps,
              "native_instructions": ir["native"], "copy_instructions": ir["copy"]}),
        Item(6, "pythonfmu plate / native plate, per step in the C test host",
             us["pythonfmu"] / us["native"], ">= 20x",
             f"{us['pythonfmu']:.1f} us vs {us['native']:.2f} us per step ({py_steps} and {steps} "
             f"steps; the pythonfmu host process crashed at exit in {crashes} of {len(py_exits)} "
             "runs, after printing)",
             {"pythonfmu_us": us["pythonfmu"], "native_us": us["native"],
              "pythonfmu_exit_statuses": py_exits}),
    ]
    items.append(item7(fmus, quick))
    change = us["native_dt64"] - us["native"]
    items.append(Item(8, "native plate, 64 cycling step sizes / one step size, per step",
                      us["native_dt64"] / us["native"], "report",
                      f"{us['native_dt64']:.2f} us vs {us['native']:.2f} us per step: a step-size "
                      f"change (a new exponential, the cache holds fewer than 64) costs "
                      f"{change:.2f} us",
                      {"cycling_us": us["native_dt64"], "one_dt_us": us["native"],
                       "change_us": change}))
    return items


def item7(fmus: dict[str, Path], quick: bool) -> Item:
    from plate3dof.cosim.master import Cosimulation, time_points
    from plate3dof.variables import INPUT_NAMES

    stop, dt = (0.2, 1e-3) if quick else (2.0, 1e-3)
    repeat = 1 if quick else 5
    t = time_points(0.0, stop, dt)
    arrays = {f"plate.{n}": (0.004 * np.sin(2 * np.pi * 3 * t + j) if j < 4 else
                             0.004 * 6 * np.pi * np.cos(2 * np.pi * 3 * t + j))
              for j, n in enumerate(INPUT_NAMES)}
    sims = {k: Cosimulation({"plate": (fmus[k], {})}) for k in ("pythonfmu", "native")}
    best = {k: float("inf") for k in sims}
    try:
        for _ in range(repeat):   # interleaved
            for k, sim in sims.items():
                # the Python stepping loop for both (the compiled core takes native FMUs only):
                # the item compares the FMUs in one master (benchmarks/master_core.py: the core)
                best[k] = min(best[k], best_of(lambda: sim.run(stop, dt, inputs=arrays,
                                                               core="python"), 1))
    finally:
        for sim in sims.values():
            sim.close()
    n = len(t) - 1
    us = {k: v / n * 1e6 for k, v in best.items()}
    return Item(7, "pythonfmu plate / native plate, per step in the project's master",
                us["pythonfmu"] / us["native"], ">= 3x",
                f"{us['pythonfmu']:.1f} us vs {us['native']:.1f} us per step (8 inputs from arrays, "
                f"every output recorded; {n} steps)",
                {"pythonfmu_us": us["pythonfmu"], "native_us": us["native"], "steps": n})


# --- item 9: the wagon SSP, pythonfmu FMUs vs native FMUs on the same engine ----------------------------
# items 9 and 11 compare FMUs in one runner: its Python stepping loop for every flavour (the
# compiled core, plate3dof.cosim.core, takes native FMUs only; benchmarks/master_core.py)
WAGON_TIMER = """
import sys, time
from plate3dof.cosim.ssp import SSPRunner
ssp, variant, stop = sys.argv[1], sys.argv[2], float(sys.argv[3])
t = time.perf_counter()
with SSPRunner(ssp) as runner:
    res = runner.run(variant, stop_time=stop, outputs=["plate.Q1"], core="python")
print(time.perf_counter() - t, len(res), flush=True)
"""


def item9(fmu_dir: Path, tmp: Path, quick: bool) -> Item:
    """Each run in a fresh process (the pythonfmu FMUs cannot be loaded twice into one), the
    two flavours interleaved; the FRA class 4 run at 80 km/h (a random track of 2048
    harmonics: the source is the heavier part of the pythonfmu system)."""
    import subprocess

    from plate3dof.cosim.ssp_packages import build_ssps

    ssps = {Path(p).stem: Path(p) for p in build_ssps(fmu_dir, tmp / "ssp9")}
    title = "railway wagon SSP, pythonfmu FMUs / native FMUs (same runner)"
    if "railway_wagon_native" not in ssps:
        return Item(9, title, None, "report", "skipped: the native FMUs were not built")
    variant, stop = "fra4_80kmh", (0.1 if quick else 2.0)
    best = {"railway_wagon": float("inf"), "railway_wagon_native": float("inf")}
    for _ in range(1 if quick else 3):
        for name in best:
            r = subprocess.run([sys.executable, "-c", WAGON_TIMER, str(ssps[name]), variant, repr(stop)],
                               capture_output=True, text=True, timeout=1800)
            parts = r.stdout.split()
            if r.returncode != 0 or len(parts) < 2:
                return Item(9, title, None, "report", f"failed: {name}: {r.stderr.strip()[-300:]}")
            best[name] = min(best[name], float(parts[-2]))
    py, nat = best["railway_wagon"] / stop, best["railway_wagon_native"] / stop
    return Item(9, title, py / nat, "report (> 1: native faster)",
                f"{py:.2f} s vs {nat:.2f} s wall per simulated second ({variant}, {round(stop / 1e-3)} "
                "steps of 1 ms, plate3dof's SSP runner on fmpy)",
                {"pythonfmu_s_per_s": py, "native_s_per_s": nat, "variant": variant})


# --- item 11: the native wagon SSP on FRA 4 / on the wedge ----------------------------------------------
def item11(fmu_dir: Path, tmp: Path, quick: bool) -> Item:
    """Both variants of the native wagon package, each run in a fresh process (WAGON_TIMER),
    interleaved, to two stop times: the difference of the two runs' times is the cost of the
    extra steps alone (loading and instantiating the FMUs taken out)."""
    import subprocess

    from plate3dof.cosim.ssp_packages import build_ssps

    ssps = {Path(p).stem: Path(p) for p in build_ssps(fmu_dir, tmp / "ssp11")}
    title = "native wagon SSP per step, FRA 4 at 80 km/h / wedge at 5 km/h"
    if "railway_wagon_native" not in ssps:
        return Item(11, title, None, "<= 2x", "skipped: the native FMUs were not built")
    # quick (CI: it must run): one short stop time, the whole runs' times (setup included)
    stops = (0.0, 0.3) if quick else (1.0, 4.0)
    best = {(v, stop): float("inf") for v in ("fra4_80kmh", "wedge_5kmh") for stop in stops}
    for _ in range(1 if quick else 5):
        for variant, stop in best:
            if stop == 0.0:
                best[variant, stop] = 0.0
                continue
            r = subprocess.run([sys.executable, "-c", WAGON_TIMER, str(ssps["railway_wagon_native"]),
                                variant, repr(stop)], capture_output=True, text=True, timeout=1800)
            parts = r.stdout.split()
            if len(parts) < 2:
                return Item(11, title, None, "<= 2x", f"failed: {variant}: {r.stderr.strip()[-300:]}")
            best[variant, stop] = min(best[variant, stop], float(parts[-2]))
    steps = round((stops[1] - stops[0]) / 1e-3)
    fra, wedge = ((best[v, stops[1]] - best[v, stops[0]]) / steps * 1e6
                  for v in ("fra4_80kmh", "wedge_5kmh"))
    return Item(11, title, fra / wedge, "<= 2x",
                f"{fra:.1f} us vs {wedge:.1f} us per step of 1 ms (the {steps} steps between two "
                "stop times; whole SSP: source, plate, master in plate3dof's runner on fmpy)",
                {"fra4_us_per_step": fra, "wedge_us_per_step": wedge, "steps": steps})
# --- item 14: a random-track source per step in the C test host --------------------------------------
SOURCE_BENCH = {"rail": {"spectrum": "FRA4", "v": 80 / 3.6}, "obstacles": {}}


def item14(fmu_dir: Path, tmp: Path, quick: bool) -> Item:
    """The two native source FMUs (FMI 2.0) in the host's --bench, interleaved, many short
    repetitions (the minimum is the step on an unshared core); callgrind's count of the
    instructions a step (the difference of two run lengths, setup taken out) where valgrind is
    installed."""
    import shutil
    import subprocess

    from plate3dof.fmu_build.native import build_native, fmu_file

    hs = _host()
    exe = hs.build_host(tmp / "host14")
    fmus = {}
    for kind in SOURCE_BENCH:
        f = Path(fmu_dir) / fmu_file(f"source_{kind}", 2) if fmu_dir else None
        if f is None or not f.exists():
            f = next(iter(build_native(tmp / "native14", f"source_{kind}", (2,), platforms="host").values()))
        fmus[kind] = hs.HostFmu.read(f, tmp / f"unzipped14_{kind}")
    outs = [f"{s}{j}" for s in ("h", "dh") for j in range(1, 5)]

    def args(kind: str, steps: int, reps: int) -> list[str]:
        return fmus[kind].args(dt=1e-3, steps=steps, params=SOURCE_BENCH[kind], outputs=outs,
                               logging=False, extra=["--bench", str(reps)])

    steps, reps, repeat = (500, 10, 1) if quick else (500, 200, 3)
    us = {k: float("inf") for k in SOURCE_BENCH}
    for _ in range(repeat):
        for kind in SOURCE_BENCH:
            r = hs.run_host(exe, args(kind, steps, reps))
            best = [ln for ln in r.stdout.splitlines() if ln.startswith("ns_per_step ")]
            if r.returncode != 0 or not best:
                return Item(14, "native rail / obstacle source", None, "<= 5 us",
                            f"failed: {kind}: {r.stderr.strip()[-300:]}")
            us[kind] = min(us[kind], float(best[-1].split()[1]) / 1e3)
    ir = {}
    if shutil.which("valgrind"):
        n = 200 if quick else 2000
        for kind in SOURCE_BENCH:
            counts = []
            for m in (n, 2 * n):
                r = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={tmp / 'cg14.out'}",
                                    str(exe), *args(kind, m, 1)], capture_output=True, text=True)
                hit = re.search(r"refs:\s+([\d,]+)", r.stderr)
                counts.append(int(hit.group(1).replace(",", "")) if hit else None)
            ir[kind] = round((counts[1] - counts[0]) / n) if None not in counts else None
    ir_text = (f"; instructions per step (valgrind): {ir['rail']} vs {ir['obstacles']}"
               if ir and None not in ir.values() else "; valgrind not installed: no instruction counts")
    return Item(14, "native rail source (FRA 4, 2048 harmonics) / obstacle source, per step in the C test host",
                us["rail"] / us["obstacles"], "report; rail <= 5 us",
                f"{us['rail']:.2f} us vs {us['obstacles']:.2f} us per step (get 8 outputs, doStep at 1 ms; "
                f"best of {repeat * reps} runs of {steps} steps){ir_text}",
                {"rail_us": us["rail"], "obstacles_us": us["obstacles"],
                 "rail_instructions": ir.get("rail"), "obstacles_instructions": ir.get("obstacles")})


# --- item 12: the vehicle SSP in two masters and the monolithic model -------------------------------
LIBCOSIM_TIMER = """
import json, os, sys, time
from pathlib import Path
from plate3dof.cosim.ssp import _run_libcosim_here
ssp, variant, short, stop, dt, outs = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5]), json.loads(sys.argv[6])
keep = []
times = []
for T in (short, short, stop):   # the first pays libcosim's import and set-up
    t = time.perf_counter()
    keep.append(_run_libcosim_here(Path(ssp), variant, outs, T, dt))
    times.append(time.perf_counter() - t)
print(times[1], times[2], flush=True)
os._exit(0)   # no teardown (see plate3dof.cosim.ssp.run_ssp_libcosim)
"""


def item12(fmu_dir: Path, tmp: Path, quick: bool) -> Item:
    """Wall time per simulated second. libcosim runs in a child process (run_ssp_libcosim):
    its start-up (process, FMU loading) is taken out by timing a run of 1 % of the length too
    and dividing the difference by the difference of simulated time. The project's master
    reuses its instances (SSPRunner); the monolithic model's time includes sampling the rails
    (numpy, vectorised) and its Python loop over the steps (plate3dof.linear_system.march);
    the batch solver (linear_system.march_many, as vehicle_ride.vehicle_monte_carlo uses it)
    marches BATCH runs at once, its time per run. libcosim runs both packages: the force-coupled
    one and the motion-coupled one the docs recommend for it."""
    from plate3dof.cosim.ssp import SSPRunner, pack_ssp, run_ssp_libcosim
    from plate3dof.cosim.ssp_packages import NATIVE, packages, vehicle_run, wagon_set
    from plate3dof.profiles.tables import SOURCES
    from plate3dof.vehicle_system import simulate_vehicle, wagon_system

    title = "vehicle SSP per simulated second, project master (Jacobi) / libcosim"
    pkgs = {p.name: p for p in packages((NATIVE,))}
    pkg, mot = pkgs["vehicle_system_native"], pkgs["vehicle_system_motion_native"]
    fmus = {p.name: p for p in Path(fmu_dir).glob("*.fmu")}
    if not {c.fmu for q in (pkg, mot) for c in q.default.components} <= set(fmus):
        return Item(12, title, None, "report", "skipped: the native FMUs were not built")
    ssp = pack_ssp(tmp / "ssp12" / pkg.file_name, pkg.default, fmus, dict(pkg.variants))
    ssp_motion = pack_ssp(tmp / "ssp12" / mot.file_name, mot.default, fmus, dict(mot.variants))
    variant, dt = "fra4_120kmh", 1e-3
    stop = 0.2 if quick else 2.0
    short = round(stop / 100, 3) or dt
    repeat = 1 if quick else 3
    outs = [f"plate.w{j}" for j in range(1, 5)] + [f"plate.S{j}" for j in range(1, 5)]
    run = vehicle_run(variant)
    spec = SOURCES[run.source]
    names = {v.name for v in spec.parameters}
    vals = {k: v for k, v in wagon_set(run).values.items() if k in names}
    vs = wagon_system()

    prof = spec.build(vals)   # the native source builds its harmonics at initialization too

    def monolithic() -> None:
        t = dt * np.arange(round(stop / dt) + 1)
        simulate_vehicle(vs, prof.h(t), prof.dh(t), dt, on_inputs=True)

    BATCH = 16

    def batch() -> None:   # BATCH runs of the same track in one march_many, outputs w_j, S_j
        from plate3dof.linear_system import march_many

        t = dt * np.arange(round(stop / dt) + 1)
        r, dr = np.broadcast_to(prof.h(t), (BATCH, len(t), 4)), np.broadcast_to(prof.dh(t), (BATCH, len(t), 4))
        sy = vs.system
        s0 = np.broadcast_to(sy.on_ramp(r[0, 0], dr[0, 0]), (BATCH, 2 * sy.n))
        s = march_many(sy, r, dr, dt, s0, r[:, 0])
        C, Du, Ddu, y0 = vs.output_matrices
        rows = [vs.output_index[f"{n}{j}"] for n in ("w", "S") for j in range(1, 5)]
        _ = s @ C[rows].T + r @ Du[rows].T + dr @ Ddu[rows].T + y0[rows]

    per_s = {}
    with SSPRunner(ssp) as runner:
        for scheme in ("jacobi", "gauss-seidel", "iterative"):
            rates = {"rates": {f"plate.h{j}": f"plate.dh{j}" for j in range(1, 5)}} \
                if scheme == "iterative" else {}
            per_s[scheme] = best_of(lambda: runner.run(variant, stop_time=stop, step_size=dt,
                                                       outputs=outs, scheme=scheme, **rates),
                                    repeat) / stop
    import subprocess

    motion_outs = [f"plate.{n}{j}" for n in ("w", "dw") for j in range(1, 5)] + [
        f"{ws}.{n}_{side}" for ws in ("front", "rear") for n in ("h", "dh") for side in ("L", "R")]
    for label, path, cols in (("libcosim", ssp, outs), ("libcosim motion", ssp_motion, motion_outs)):
        best_lc, t_short = float("inf"), float("nan")
        for _ in range(repeat):   # a fresh process each time: a short run, then the long one
            r = subprocess.run([sys.executable, "-c", LIBCOSIM_TIMER, str(path), variant,
                                repr(short), repr(stop), repr(dt), json.dumps(cols)],
                               capture_output=True, text=True, timeout=1800)
            parts = r.stdout.split()
            if len(parts) < 2:
                return Item(12, title, None, "report", f"failed: {label}: {r.stderr.strip()[-300:]}")
            t_short, t_long = float(parts[-2]), float(parts[-1])
            # quick (CI: it must run): runs too short for the difference to beat the timer's
            # noise (it came out negative), so the whole run's time, start-up included
            best_lc = min(best_lc, t_long / stop if quick else (t_long - t_short) / (stop - short))
        per_s[label] = best_lc
    per_s["monolithic"] = best_of(monolithic, repeat) / stop
    per_s["monolithic batch, per run"] = best_of(batch, repeat) / stop / BATCH
    return Item(12, title, per_s["jacobi"] / per_s["libcosim"], "report (< 1: ours faster)",
                ", ".join(f"{k} {v:.3f} s" for k, v in per_s.items())
                + f" wall per simulated second ({variant}, steps of {dt * 1e3:g} ms, "
                f"{stop:g} s runs; libcosim: the time of a {short:g} s run in the same process "
                f"({t_short:.2f} s: loading, initialization) taken out; the monolithic model's "
                "includes sampling the 2048-harmonic track)",
                {"s_per_simulated_s": per_s, "variant": variant, "libcosim_startup_s": t_short})


# --- README ------------------------------------------------------------------------------------------
# --- item 10: ride, spectral RMS for 30 speeds vs the Monte Carlo reaching the same accuracy ---------
RIDE_TARGET = 0.01   # relative standard error of every RMS the Monte Carlo must reach


def item10(quick: bool) -> Item:
    """The wagon on FRA 4, 40..160 km/h: RMS of w, ddwA (mid-car) and Q1 by the spectral path
    for all speeds at once, against the time-domain Monte Carlo (random sources + the batch
    solver's running statistics). The Monte Carlo is measured at a few of the speeds with a
    pilot number of seeds; the seeds each speed needs to bring every RMS to RIDE_TARGET
    relative standard error follow from the measured scatter (SE ~ 1 / sqrt(seeds)), and its
    cost is the measured time per seed times that number (the solve is linear in the runs)."""
    from plate3dof.ride import monte_carlo, response_spectrum, source_values, track_spectrum
    from plate3dof.vehicles import KMH, wagon

    p = wagon()
    n_v = 6 if quick else 30
    speeds = np.linspace(40, 160, n_v) * KMH
    outs = ("w", "ddwA", "Q1")
    xA, yA = -p.ex, -p.ey
    vals = {"spectrum": "FRA4"}
    spec = track_spectrum("rail", source_values("rail", p, speeds[0], vals))

    def spectral() -> None:
        response_spectrum(p, spec, speeds, outs, xA=xA, yA=yA)

    t_spec = best_of(spectral, 1 if quick else 5)
    # the spectral path's own accuracy: against a grid 4x finer
    coarse = response_spectrum(p, spec, speeds, outs, xA=xA, yA=yA)
    fine = response_spectrum(p, spec, speeds, outs, xA=xA, yA=yA, n_points=4 * coarse.n.size)
    spec_err = float(np.max(np.abs(coarse.rms / fine.rms - 1)))
    pilot = 4 if quick else 16
    duration, dt = (5.0, 5e-3) if quick else (30.0, 5e-3)
    probe = speeds[[0, len(speeds) // 2, -1]]
    t_mc = 0.0
    for v in probe:
        t = time.perf_counter()
        mc = monte_carlo(p, "rail", float(v), range(pilot), duration, dt, outs, values=vals,
                         settle=5.0, xA=xA, yA=yA)
        per_seed = (time.perf_counter() - t) / pilot
        need = pilot * float(np.max(mc.rms_standard_error / mc.rms / RIDE_TARGET) ** 2)
        t_mc += per_seed * max(need, 1.0)
    t_mc *= len(speeds) / len(probe)
    return Item(10, "ride: Monte Carlo / spectral RMS, wagon on FRA 4 at 30 speeds", t_mc / t_spec,
                ">= 100x",
                f"spectral {t_spec * 1e3:.0f} ms for {len(speeds)} speeds x {len(outs)} outputs "
                f"(grid error {spec_err:.0e}); Monte Carlo to {RIDE_TARGET:.0%} standard error "
                f"{t_mc:.0f} s ({duration:g} s runs, seeds from the scatter of {pilot} measured "
                f"at {len(probe)} speeds, time per seed measured there)",
                {"spectral_s": t_spec, "monte_carlo_s": t_mc, "speeds": len(speeds),
                 "grid_error": spec_err, "target": RIDE_TARGET})


def item13(fmu_dir: Path | None, tmp: Path, quick: bool) -> Item:
    """The wagon's dipped-joint run with its events against the same run linear, in the host."""
    from plate3dof import simulate_exact
    from plate3dof.fmu_build.native import build_native
    from plate3dof.outputs import OUTPUT_NAMES
    from plate3dof.liftoff import dipped_joint_rails
    from plate3dof.variables import INPUT_NAMES
    from plate3dof.vehicle_system import wagon_system
    from plate3dof.vehicles import wagon

    hs = _host()
    exe = hs.build_host(tmp / "host13")
    fmu = fmu_dir / "Plate3dofNative2.fmu" if fmu_dir else None
    if fmu is None or not fmu.exists():
        fmu = build_native(tmp / "native13", "plate", (2,), platforms="host")["Plate3dofNative2"]
    dt = 1e-3
    _, h, dh = dipped_joint_rails(wagon_system(), 160 / 3.6, depth=0.05, dt=dt)
    p = wagon()
    n_events = len(simulate_exact(p, h, dh, dt, unilateral=True).events)
    rows = hs.write_inputs(tmp / "joint.in", np.hstack([h, dh]))
    f = hs.HostFmu.read(fmu, tmp / "unzipped13")
    reps, repeat = (5, 1) if quick else (200, 3)
    extra = [f"{n}{j}" for n in ("F", "n_liftoff", "t_flight") for j in range(1, 5)]
    contacts = [f"contact{j}" for j in range(1, 5)]
    ns = {True: float("inf"), False: float("inf")}
    for _ in range(repeat):   # interleaved: both see the same machine load
        for uni in (False, True):
            args = f.args(dt=dt, steps=len(h) - 1, params={**p.as_dict(), "unilateral": uni},
                          inputs=INPUT_NAMES, outputs=(*OUTPUT_NAMES, *extra),
                          bool_outputs=("liftoff", *contacts), input_file=rows, logging=False,
                          extra=["--bench", str(reps)])
            r = hs.run_host(exe, args)
            best = [ln for ln in r.stdout.splitlines() if ln.startswith("ns_per_step ")]
            if r.returncode != 0 or not best:
                raise RuntimeError(f"the C host failed (exit {r.returncode}): {r.stderr[-1500:]}")
            ns[uni] = min(ns[uni], float(best[-1].split()[1]))
    us = {k: v / 1e3 for k, v in ns.items()}
    return Item(13, "lift-off: native plate unilateral / linear, the wagon over a dipped joint, "
                "per step in the C test host", us[True] / us[False], "<= 3x",
                f"{us[True]:.2f} us vs {us[False]:.2f} us per step ({len(h) - 1} steps of 1 ms, "
                f"{n_events} contact events inside them, best of {reps} runs x {repeat}; set 8 "
                "inputs, get 60 outputs + 5 Booleans, doStep)",
                {"unilateral_us": us[True], "linear_us": us[False], "steps": len(h) - 1,
                 "events": n_events})


def load() -> str:
    try:
        return "load average %.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        return "load average unknown"


def readme_section(items: list[Item], where: str, quick: bool, loads: tuple[str, str]) -> str:
    lines = [PERF_HEADING, "",
             f"Last results of `python benchmarks/run.py{' --quick' if quick else ''}` "
             f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}), on {where}; {loads[0]} "
             f"before, {loads[1]} after. Each ratio compares two measurements from that one run "
             "(wall-clock minima over interleaved repetitions); on a shared or busy machine "
             "(load above the core count) they move by tens of percent, and the 2-worker sweep "
             "cannot get two free cores.", "",
             "| # | ratio | measured | goal | details |", "| --- | --- | --- | --- | --- |"]
    for it in items:
        r = "skipped" if it.ratio is None else f"{it.ratio:.2f}x"
        lines.append(f"| {it.number} | {it.title} | {r} | {it.goal} | {it.detail} |")
    return "\n".join(lines) + "\n"


def write_readme(section: str, path: Path = README) -> None:
    text = path.read_text()
    start = text.index(PERF_HEADING)
    nxt = re.search(r"^## ", text[start + len(PERF_HEADING):], flags=re.M)
    end = start + len(PERF_HEADING) + nxt.start() if nxt else len(text)
    path.write_text(text[:start] + section + ("\n" if nxt else "") + text[end:])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, for CI")
    ap.add_argument("--fmu-dir", help="built FMUs to use (default: build them into a temp folder)")
    ap.add_argument("--only", type=int, action="append", choices=range(1, 15), help="run only item N")
    ap.add_argument("--json", help="also write the results as JSON here")
    ap.add_argument("--write-readme", action="store_true",
                    help=f"write the results into {README.name}'s '{PERF_HEADING}' section")
    args = ap.parse_args(argv)
    only = set(args.only or range(1, 15))
    where = machine()
    before = load()
    print(f"plate3dof benchmarks{' (quick)' if args.quick else ''} on {where} ({before})", flush=True)
    items = []
    with tempfile.TemporaryDirectory(prefix="plate3dof_bench_") as tmpdir:
        tmp = Path(tmpdir)
        fmu_dir = Path(args.fmu_dir) if args.fmu_dir else None
        if fmu_dir is None and only & {1, 3, 4, 5, 6, 7, 8, 9, 11, 12, 14}:
            from plate3dof.fmu_build.build import build_all

            fmu_dir = tmp / "fmu"
            build_all(fmu_dir)
        for n in sorted(only):
            if n in (5, 6, 7, 8):   # measured together, side by side: once, at the first of them
                if n == min(only & {5, 6, 7, 8}):
                    for it in items5to8(fmu_dir, tmp, args.quick):
                        if it.number in only:
                            items.append(it)
                            print(it.line(), flush=True)
                continue
            if n == 1:
                it = item1(fmu_dir, tmp, args.quick)
            elif n == 2:
                it = item2(args.quick)
            elif n == 3:
                it = item3(fmu_dir, tmp, args.quick)
            elif n == 4:
                it = item4(fmu_dir, tmp, args.quick)
            elif n == 10:
                it = item10(args.quick)
            elif n == 11:
                it = item11(fmu_dir, tmp, args.quick)
            elif n == 12:
                it = item12(fmu_dir, tmp, args.quick)
            elif n == 13:
                it = item13(fmu_dir, tmp, args.quick)
            elif n == 14:
                it = item14(fmu_dir, tmp, args.quick)
            else:
                it = item9(fmu_dir, tmp, args.quick)
            items.append(it)
            print(it.line(), flush=True)
    after = load()
    print(f"({after})")
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": where, "quick": args.quick,
                                               "load": [before, after],
                                               "items": [asdict(i) for i in items]}, indent=2))
    if args.write_readme:
        write_readme(readme_section(items, where, args.quick, (before, after)))
        print(f"wrote the results into {README}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
