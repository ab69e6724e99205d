"""Abnormal exits of plain fmpy scripts that ran the pythonfmu FMUs (issue 34 item 13).

Runs tests/plain_fmpy_exit.py (fmpy's FMU2Slave on the pythonfmu plate, and optionally a
pythonfmu source first; no plate3dof import, so not the project's exit helper) RUNS times, JOBS
at a time, each in a fresh interpreter with a clean environment, and counts the outcomes:

    python benchmarks/plain_fmpy_exit.py build/fmu/Plate3dofPlate.fmu --runs 200
    python benchmarks/plain_fmpy_exit.py build/fmu/Plate3dofPlate.fmu \
        --source build/fmu/SourceHeaviside.fmu --runs 200

Prints one JSON line: runs, outcomes ({"exit 0": n, "SIGABRT": m, ...}), the stderr lines of the
abnormal ones (first of each kind), and the wall time. Not a test: the rate without the fix is
a random quantity (docs/fmus.md).
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "tests" / "plain_fmpy_exit.py"


def describe(rc: int) -> str:
    if rc < 0:
        try:
            return signal.Signals(-rc).name
        except ValueError:
            return f"signal {-rc}"
    return f"exit {rc}"


def child_env() -> dict[str, str]:
    """The user's environment: nothing that steers Python or the loader (no PYTHONPATH, so
    plate3dof is not importable by accident; no PYTHONHOME or LD_PRELOAD that a C-host test of
    the same process may have set)."""
    return {k: v for k, v in os.environ.items()
            if not k.startswith(("PYTHON", "LD_", "PLATE3DOF", "PYTEST", "COV_"))}


def one_run(fmus: list[str], python: str = sys.executable, timeout: float = 120.0,
            steps: int = 5):
    p = subprocess.run([python, str(SCRIPT), "--steps", str(steps), *fmus], capture_output=True, text=True,
                       env=child_env(), timeout=timeout, cwd="/")
    return p.returncode, p.stdout, p.stderr


def exit_counts(plate: str, runs: int, jobs: int = 2, source: str | None = None,
                python: str = sys.executable, steps: int = 5) -> dict:
    """Outcome counts of `runs` child processes, `jobs` at a time."""
    fmus = [str(Path(plate).resolve())] + ([str(Path(source).resolve())] if source else [])
    t0 = time.perf_counter()
    with ThreadPoolExecutor(jobs) as pool:
        results = list(pool.map(lambda _: one_run(fmus, python, steps=steps), range(runs)))
    outcomes = collections.Counter(describe(rc) for rc, _, _ in results)
    stderr = {}
    for rc, _, err in results:
        if rc != 0:
            stderr.setdefault(describe(rc), err.strip().splitlines()[-3:])
    values = sorted({out.strip() for rc, out, _ in results if rc == 0})
    return {"runs": runs, "jobs": jobs, "steps": steps, "outcomes": dict(outcomes), "stderr": stderr,
            "values": values, "wall_s": round(time.perf_counter() - t0, 1)}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("plate", help="the pythonfmu plate FMU (Plate3dofPlate.fmu)")
    ap.add_argument("--source", help="a pythonfmu source FMU, run first in the same process")
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--steps", type=int, default=5, help="plate steps a run (default 5)")
    args = ap.parse_args()
    print(json.dumps(exit_counts(args.plate, args.runs, args.jobs, args.source, steps=args.steps)))
