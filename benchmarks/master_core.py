"""The co-simulation master's cost per communication step (issue 31): the project's runner
(plate3dof.cosim.ssp.SSPRunner) with the Python stepping loop and with the compiled core
(plate3dof.cosim.core), libcosim (libcosimpy, as run_ssp_libcosim runs it: one Python call per
step and per recorded value) and ecos (ecospy, its CSV writer recording), side by side in one
run, on native SSP packages at 1 ms with one output recorded (plate.w).

    PYTHONPATH=src python benchmarks/master_core.py SSP_DIR          # the table
    PYTHONPATH=src python benchmarks/master_core.py SSP_DIR sweep [STOP [CORES]]
        # 64 closed-loop runs of STOP seconds each (default 2), CORES among python, c

SSP_DIR holds railway_wagon_native.ssp, vehicle_system_native.ssp and
vehicle_system_motion_native.ssp (build_fmu.py --native host, or plate3dof.cosim.ssp_packages
.build_ssps). Per step = (time of a 5 s run - time of a 1 s run) / 4000: the start-up
(extracting, instantiating, initializing) cancels. Every engine and package runs in a child
process of its own (the engines load the same FMU binaries; a fresh process each also keeps
their allocations apart), each time the best of REPEAT. The iterative scheme is also given per
pass (its mean passes per step). ecos reads an archive's SystemStructure.ssd only: a variant is
packed as the default of an archive of its own. Goals (issue 31): the compiled runner at or
below ecos on each package, the iterative scheme at or below 1.5 x ecos's Jacobi per pass.

`sweep`: 64 runs of the closed-loop vehicle (vehicle_system_motion_native, its five variants
in turn, 2 s each) through plate3dof.sweep's dask machinery on both cores, wall time against
the same 64 runs one after another in one process, for the Python loop and the compiled core.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REPEAT = 5
STEP = 1e-3
STOPS = (1.0, 5.0)
OUTPUT = "plate.w"
CASES = (("railway_wagon_native", "wedge_5kmh"), ("vehicle_system_motion_native", "fra4_120kmh"),
         ("vehicle_system_native", None))
ENGINES = ("python", "core", "core gauss-seidel", "core iterative", "libcosim", "ecos")


# --- one engine in a child process -------------------------------------------------------------
class _Best:
    """The best wall and the best CPU time (of the process, all its threads: what the work
    costs, however many other processes share the cores) over repetitions."""

    def __init__(self):
        self.wall = self.cpu = np.inf

    def __enter__(self):
        self._w, self._c = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = min(self.wall, time.perf_counter() - self._w)
        self.cpu = min(self.cpu, time.process_time() - self._c)

    def pair(self) -> list[float]:
        return [self.wall, self.cpu]


def _time_plate3dof(ssp: Path, variant, engine: str) -> dict:
    from plate3dof.cosim.ssp import SSPRunner

    core = "python" if engine == "python" else "c"
    scheme = engine.split(" ", 1)[1] if " " in engine else "jacobi"
    out = {}
    with SSPRunner(ssp) as runner:
        runner.run(variant, stop_time=0.01, step_size=STEP, outputs=[OUTPUT], core=core,
                   scheme=scheme)   # extraction, the core's loading: not timed
        for stop in STOPS:
            best = _Best()
            for _ in range(REPEAT):
                with best:
                    res = runner.run(variant, stop_time=stop, step_size=STEP, outputs=[OUTPUT],
                                     core=core, scheme=scheme)
            out[stop] = best.pair()
        out["passes"] = float(runner.last.iterations.mean())
        out["last"] = float(res[OUTPUT][-1])
        assert runner.last.core == ("python" if core == "python" else "c")
    return out


def _time_libcosim(ssp: Path, variant) -> dict:
    from plate3dof.cosim.ssp import _run_libcosim_here

    out, keep = {}, []
    _run_libcosim_here(ssp, variant, [OUTPUT], 0.01, STEP)
    for stop in STOPS:
        best = _Best()
        for _ in range(REPEAT):
            with best:
                res, ex = _run_libcosim_here(ssp, variant, [OUTPUT], stop, STEP)
            keep.append(ex)   # not torn down (run_ssp_libcosim says why)
        out[stop] = best.pair()
    out["last"] = float(res[OUTPUT][-1])
    return out


def _variant_archive(ssp: Path, variant, folder: Path) -> Path:
    """An archive whose SystemStructure.ssd is the variant's SSD (ecos reads no other)."""
    if variant is None:
        return ssp
    dest = folder / f"{variant}.ssp"
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zf:
        for n in src.namelist():
            if n.endswith(".ssd") and "/" not in n:
                if n == f"{variant}.ssd":
                    zf.writestr("SystemStructure.ssd", src.read(n))
                continue
            zf.writestr(n, src.read(n))
    return dest


def _time_ecos(ssp: Path, variant) -> dict:
    from ecospy import EcosSimulation
    from ecospy.lib import EcosLib

    from plate3dof.cosim.ssp import resolve

    EcosLib.set_log_level("warn")
    out = {}
    # ecos applies one named parameter set at init; the bound values (every binding of the
    # SSD, as the project's runner resolves them) are set one by one before init instead
    bound = [(f"{inst}::{k}", v) for inst, (_, vals) in resolve(ssp, variant).components.items()
             for k, v in vals.items()]
    with tempfile.TemporaryDirectory(prefix="plate3dof_ecos_") as tmp:
        archive = _variant_archive(ssp, variant, Path(tmp))

        def run(stop: float, csv: Path) -> float:
            sim = EcosSimulation(ssp_path=str(archive), step_size=STEP)
            for ident, v in bound:
                {bool: sim.set_bool, int: sim.set_integer, float: sim.set_real,
                 str: sim.set_string}[type(v)](ident, v)
            sim.add_csv_writer(str(csv), identifiers=[OUTPUT.replace(".", "::", 1)])
            sim.init()
            sim.step(round(stop / STEP))
            last = sim.get_real(OUTPUT.replace(".", "::", 1))
            sim.terminate()
            sim.free()
            return last

        run(0.01, Path(tmp) / "warm.csv")
        for stop in STOPS:
            best = _Best()
            for i in range(REPEAT):
                csv = Path(tmp) / f"r{stop}-{i}.csv"
                with best:
                    last = run(stop, csv)
            out[stop] = best.pair()
        out["rows"] = len(csv.read_text().strip().splitlines()) - 1   # recorded: a row a step
        out["last"] = last
    return out


def child(args: str) -> None:
    engine, ssp, variant = json.loads(args)
    if engine == "libcosim":
        res = _time_libcosim(Path(ssp), variant)
    elif engine == "ecos":
        res = _time_ecos(Path(ssp), variant)
    else:
        res = _time_plate3dof(Path(ssp), variant, engine)
    sys.stdout.write("RESULT " + json.dumps({str(k): v for k, v in res.items()}) + "\n")
    sys.stdout.flush()
    os._exit(0)   # no teardown of libcosim's or ecos's executions (see run_ssp_libcosim)


def measure(engine: str, ssp: Path, variant) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--child", json.dumps([engine, str(ssp), variant])],
                          capture_output=True, text=True)
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
    if proc.returncode != 0 or not line:
        return {"error": (proc.stderr or proc.stdout).strip().splitlines()[-1:]}
    return json.loads(line[0][len("RESULT "):])


def table(ssp_dir: Path) -> None:
    print(f"# PYTHONPATH=src python benchmarks/master_core.py SSP_DIR ({time.strftime('%Y-%m-%d %H:%M')} UTC, "
          f"load {os.getloadavg()[0]:.1f}, {os.cpu_count()} cores shared)")
    print("# us per communication step at 1 ms: (5 s run - 1 s run) / 4000, best of "
          f"{REPEAT}; one output recorded ({OUTPUT}); CPU time of the engine's process (all "
          "its threads), wall time in brackets")
    print(f"{'package, variant':42s}" + "".join(f"{e:>24s}" for e in ENGINES))
    n = round((STOPS[1] - STOPS[0]) / STEP)
    for pkg, variant in CASES:
        ssp = ssp_dir / f"{pkg}.ssp"
        row, notes, per = [], [], {}
        for e in ENGINES:
            r = measure(e, ssp, variant)
            if "error" in r:
                row.append(f"{'failed':>24s}")
                notes.append(f"{e}: {r['error']}")
                continue
            wall, cpu = ((r["5.0"][i] - r["1.0"][i]) / n * 1e6 for i in (0, 1))
            per[e] = cpu
            cell = f"{cpu:.1f} ({wall:.1f})"
            if r.get("passes", 1) > 1:
                per[e + " pass"] = cpu / r["passes"]
                cell = f"{cpu / r['passes']:.1f}/pass " + cell
            row.append(f"{cell:>24s}")
            notes.append(f"{e}: {OUTPUT} at the end {r['last']:.9g}"
                         + (f", {r['rows']} rows recorded" if "rows" in r else "")
                         + (f", {r['passes']:.2f} passes a step" if r.get("passes", 1) > 1 else ""))
        print(f"{pkg + ', ' + (variant or 'SystemStructure'):42s}" + "".join(row), flush=True)
        if "ecos" in per and "core" in per:
            it = per.get("core iterative pass", per.get("core iterative", np.nan))
            print(f"    CPU: compiled Jacobi / ecos {per['core'] / per['ecos']:.2f} (goal <= 1); "
                  f"iterative per pass / ecos Jacobi {it / per['ecos']:.2f} (goal <= 1.5); "
                  f"Python / compiled {per['python'] / per['core']:.1f}")
        for line in notes:
            print("    " + line)


# --- the sweep -----------------------------------------------------------------------------------
N_RUNS = 64
SWEEP_STOP = 2.0


_RUNNERS: dict = {}   # this process's runners (a worker's, or the serial runs')


def sweep_chunk(ssp: str, variants: list[str], core: str, stop: float = SWEEP_STOP) -> list[float]:
    """Closed-loop runs in a worker, on one SSPRunner per worker process (kept: its instances
    are reused run after run, as plate3dof.sweep's workers reuse theirs): each run's peak
    front wheel load."""
    from plate3dof.cosim.ssp import SSPRunner

    if ssp not in _RUNNERS:
        _RUNNERS[ssp] = SSPRunner(Path(ssp))
    out = []
    for v in variants:
        res = _RUNNERS[ssp].run(v, stop_time=stop, step_size=STEP,
                               outputs=[OUTPUT, "front.N_L"], core=core)
        out.append(float(np.abs(res["front.N_L"]).max()))
    return out


def sweep(ssp_dir: Path, stop: float = SWEEP_STOP, cores: tuple[str, ...] = ("python", "c")) -> None:
    """plate3dof.sweep's way (run_sweep): its LocalCluster (a worker process per core, one
    thread each) and the runs sent in chunks of about a quarter of a worker's share."""
    import math

    from dask.distributed import Client

    from plate3dof.cosim.ssp import list_variants
    from plate3dof.sweep import _chunks, local_cluster

    # the task function by reference from an importable module (the workers import it; this
    # script's __main__ would be pickled by value, its runners with it)
    here = str(Path(__file__).resolve().parent)
    os.environ["PYTHONPATH"] = os.pathsep.join([here, os.environ.get("PYTHONPATH", "")])
    sys.path.insert(0, here)
    import master_core

    task = master_core.sweep_chunk
    ssp = str(ssp_dir / "vehicle_system_motion_native.ssp")
    variants = list_variants(Path(ssp))
    jobs = [variants[i % len(variants)] for i in range(N_RUNS)]
    workers = os.cpu_count() or 1
    chunks = _chunks(jobs, max(1, math.ceil(N_RUNS / (4 * workers))))
    print(f"# {N_RUNS} runs of vehicle_system_motion_native ({len(variants)} variants in turn), "
          f"{stop:g} s at 1 ms, Jacobi, {len(chunks)} tasks; load {os.getloadavg()[0]:.1f}")
    for core in cores:
        task(ssp, jobs[:1], core)   # the runner made, the core loaded: not timed
        t0 = time.perf_counter()
        serial = task(ssp, jobs, core, stop)
        t_serial = time.perf_counter() - t0
        with local_cluster(workers) as cluster, Client(cluster) as client:
            client.run(task, ssp, jobs[:1], core)   # every worker warm
            t0 = time.perf_counter()
            futures = [client.submit(task, ssp, c, core, stop, pure=False) for c in chunks]
            par = [x for f in futures for x in f.result()]
            t_par = time.perf_counter() - t0
        assert par == serial, "the sweep's results differ from the runs in one process"
        print(f"{core:7s}: one process {t_serial:7.2f} s, dask ({workers} workers) {t_par:7.2f} s "
              f"(x{t_serial / t_par:.2f}); {t_serial / N_RUNS * 1e3:.0f} ms a run in one process",
              flush=True)


if __name__ == "__main__":
    if sys.argv[1] == "--child":
        child(sys.argv[2])
    elif len(sys.argv) > 2 and sys.argv[2] == "sweep":
        sweep(Path(sys.argv[1]), *([float(sys.argv[3])] if len(sys.argv) > 3 else []),
              *([tuple(sys.argv[4].split(","))] if len(sys.argv) > 4 else []))
    else:
        table(Path(sys.argv[1]))
