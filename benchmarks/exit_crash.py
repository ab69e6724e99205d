"""Crash rate at process exit after the pythonfmu FMUs ran, in a C host or in Python.

C host: the project's C test host (tests/c_host/fmi2_host.c) runs a short simulation of the FMU
RUNS times, each in a fresh process, and the exit statuses are counted (0 = clean; a negative
status is the signal that killed the process).

    python benchmarks/exit_crash.py --fmu build/fmu/Plate3dofPlate.fmu --runs 100
    python benchmarks/exit_crash.py --fmu ... --preload scipy.integrate   # add one import
    python benchmarks/exit_crash.py --fmu ... --glibc-tunables glibc.malloc.tcache_count=65535

For a pythonfmu FMU the host gets the environment of README "The importer's environment"
(LD_PRELOAD of libpython, PYTHONHOME, PYTHONPATH). --preload MODULE imports MODULE into the FMU's
interpreter at its start (a sitecustomize.py put first on PYTHONPATH), to find which import makes
the interpreter shutdown crash; --glibc-tunables sets GLIBC_TUNABLES for the host (the
workaround of docs/native_hosts.md). Not a test: the rate is a random quantity (docs/native_hosts.md).

Python host (issue 22): --python-host FMU_DIR runs tests/exit_pattern.py (several pythonfmu FMUs
through the project's master, instances reused and freed) RUNS times, JOBS at a time, each in a
fresh interpreter; --no-release measures it with the project's fix switched off:

    python benchmarks/exit_crash.py --python-host build/fmu --runs 500
    python benchmarks/exit_crash.py --python-host build/fmu --runs 500 --no-release
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from host_support import HostFmu, build_host, pythonfmu_env, run_host  # noqa: E402


def describe(rc: int) -> str:
    if rc < 0:
        try:
            return signal.Signals(-rc).name
        except ValueError:
            return f"signal {-rc}"
    return "exit 0" if rc == 0 else f"exit {rc}"


def crash_rate(fmu: Path, runs: int, *, work: Path, steps: int = 10, preload: str | None = None,
               keep_loaded: bool = False, exe: Path | None = None,
               glibc_tunables: str | None = None) -> dict:
    """Run the host `runs` times on `fmu`; counts of each outcome, and the wall time per run."""
    from plate3dof.outputs import OUTPUT_NAMES
    from plate3dof.variables import INPUT_NAMES

    exe = exe or build_host(work / "host")
    f = HostFmu.read(fmu, work / "unzipped")
    u = np.zeros(len(INPUT_NAMES))
    u[0] = 0.01
    args = f.args(dt=1e-3, steps=steps, inputs=INPUT_NAMES, outputs=OUTPUT_NAMES,
                  bool_outputs=["liftoff"], heaviside=u, csv=work / "out.csv",
                  extra=["--keep-loaded"] if keep_loaded else [])
    env = None
    if not _is_native(f):
        env = pythonfmu_env()
        if preload:   # a module name, or a statement (containing a space or a semicolon)
            site = work / "preload"
            site.mkdir(exist_ok=True)
            code = preload if (" " in preload or ";" in preload) else f"import {preload}"
            (site / "sitecustomize.py").write_text(code + "\n")
            env["PYTHONPATH"] = f"{site}:{env['PYTHONPATH']}"
    if glibc_tunables:
        env = {**(env or os.environ), "GLIBC_TUNABLES": glibc_tunables}
    counts: collections.Counter = collections.Counter()
    t = time.perf_counter()
    results_written = 0
    for _ in range(runs):
        (work / "out.csv").unlink(missing_ok=True)
        r = run_host(exe, args, env=env)
        counts[describe(r.returncode)] += 1
        out = work / "out.csv"
        results_written += out.exists() and len(out.read_text().splitlines()) == steps + 2
    return {"fmu": str(fmu), "runs": runs, "preload": preload, "keep_loaded": keep_loaded,
            "glibc_tunables": glibc_tunables,
            "outcomes": dict(counts), "crashes": runs - counts.get("exit 0", 0),
            "results_written": results_written,
            "s_per_run": (time.perf_counter() - t) / max(runs, 1)}


def python_host_rate(fmu_dir: Path, runs: int, *, release: bool = True, jobs: int = 2) -> dict:
    """Run tests/exit_pattern.py `runs` times (`jobs` at a time); counts of each outcome."""
    import subprocess
    from concurrent.futures import ThreadPoolExecutor

    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), *filter(None, [env.get("PYTHONPATH")])])
    cmd = [sys.executable, str(ROOT / "tests" / "exit_pattern.py"), str(fmu_dir)]
    cmd += [] if release else ["--no-release"]
    run = lambda _: subprocess.run(cmd, env=env, capture_output=True, text=True)  # noqa: E731
    t = time.perf_counter()
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        done = list(pool.map(run, range(runs)))
    counts = collections.Counter(describe(r.returncode) for r in done)
    messages = collections.Counter(r.stderr.strip().splitlines()[-1] for r in done
                                   if r.returncode != 0 and r.stderr.strip())
    return {"fmu_dir": str(fmu_dir), "runs": runs, "release": release, "outcomes": dict(counts),
            "crashes": runs - counts.get("exit 0", 0), "messages": dict(messages),
            "results_written": sum(len(r.stdout.split()) == 4 for r in done),
            "s_per_run": (time.perf_counter() - t) / max(runs, 1) * jobs}


def _is_native(f: HostFmu) -> bool:
    """pythonfmu FMUs carry slavemodule.txt in resources/; the native FMUs do not."""
    return not (f.unzipped / "resources" / "slavemodule.txt").exists()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", type=Path, help="C host: the FMU")
    ap.add_argument("--python-host", type=Path, metavar="FMU_DIR",
                    help="Python host: the folder of the built FMUs (python build_fmu.py)")
    ap.add_argument("--no-release", action="store_true",
                    help="Python host: without plate3dof.cosim.teardown's release")
    ap.add_argument("--jobs", type=int, default=2, help="Python host: runs at a time")
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--preload", action="append", default=[],
                    help="import this module (or run this statement) in the FMU's interpreter "
                    "first (repeatable: one measurement each)")
    ap.add_argument("--keep-loaded", action="store_true", help="the host does not dlclose the FMU")
    ap.add_argument("--glibc-tunables", help="GLIBC_TUNABLES for the host process")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    results = []
    if a.python_host:
        r = python_host_rate(a.python_host, a.runs, release=not a.no_release, jobs=a.jobs)
        print(f"Python host, tests/exit_pattern.py, release={r['release']}: {r['crashes']}/{r['runs']} "
              f"exited abnormally {r['outcomes']} {r['messages'] or ''}, results written "
              f"{r['results_written']}/{r['runs']}, {r['s_per_run']:.2f} s a run", flush=True)
        if a.json:
            a.json.write_text(json.dumps([r], indent=1))
        return 0
    if a.fmu is None:
        ap.error("give --fmu (C host) or --python-host FMU_DIR")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        exe = build_host(work / "host")
        for pre in a.preload or [None]:
            r = crash_rate(a.fmu, a.runs, work=work, steps=a.steps, preload=pre,
                           keep_loaded=a.keep_loaded, exe=exe, glibc_tunables=a.glibc_tunables)
            results.append(r)
            print(f"{a.fmu.name} preload={pre or '-'} keep_loaded={a.keep_loaded} "
                  f"GLIBC_TUNABLES={a.glibc_tunables or '-'}: "
                  f"{r['crashes']}/{r['runs']} crashed {r['outcomes']}, results written "
                  f"{r['results_written']}/{r['runs']}, {r['s_per_run']:.2f} s a run", flush=True)
    if a.json:
        a.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
