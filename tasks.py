#!/usr/bin/env python3
"""The two quick-start commands, on a fresh machine with only Python and the package registries.

    python3 tasks.py main   # build the FMUs and SSPs, run the paper's scenarios, plots + table
    python3 tasks.py test   # the test suite (what CI runs)

Each first makes .venv/ and installs the project with all extras into it (again only when
pyproject.toml changed), then runs inside it. Standard library only.
"""
from __future__ import annotations

import hashlib
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
PY = VENV / ("Scripts/python.exe" if sys.platform == "win32" else "bin/python")


# The main job: build every FMU and SSP, then the paper's matrix (library, then through the
# SSP), the travelling wedge and ISO road example, the railway wagon through its SSP, and the
# ride-comfort analysis of the wagon and the lab plate (frequency domain), and lift-off.
MAIN_JOB = (
    ["build_fmu.py"],
    ["examples/paper_matrix.py"],
    ["examples/paper_matrix_ssp.py"],
    ["examples/road_and_wedge.py"],
    ["examples/railway_wagon.py"],
    ["examples/ride_wagon.py"],
    ["examples/liftoff.py"],
)


def ensure_env() -> None:
    stamp = VENV / ".plate3dof-installed"
    want = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if stamp.exists() and stamp.read_text() == want and PY.exists():
        return
    if not PY.exists():
        print("tasks: creating .venv", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    print("tasks: installing plate3dof[all] into .venv", flush=True)
    subprocess.run([str(PY), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                    "-e", f"{ROOT}[all]"], check=True)
    stamp.write_text(want)


def run(*args: str) -> int:
    return subprocess.run([str(PY), *args], cwd=ROOT).returncode


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("main", "test"):
        print(__doc__)
        return 2
    ensure_env()
    if argv[0] == "test":
        return run("-m", "pytest", *argv[1:])
    for step in MAIN_JOB:
        print(f"tasks: {' '.join(step)}", flush=True)
        rc = run(*step)
        if rc:
            return rc
    print("tasks: main job done; results in out/ (tables: */results.md, plots: */*.png)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
