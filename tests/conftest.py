"""Shared fixtures. `fmu_dir`: every FMU of the project (fmu_src/plate3dof_*.py and the native
plate FMUs, these for the host platform only: the all-platform build has its own test), built
once per test session into a temporary folder; returns that folder (files <model name>.fmu)."""
from __future__ import annotations

from pathlib import Path

import pytest

# The test process itself loads the pythonfmu FMUs (fmpy's FMU2Slave in fmu_support.py and
# others): release their binaries at exit, so pytest's own exit status stays clean (issue 22)
import plate3dof.cosim.teardown  # noqa: F401,E402


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from plate3dof.cosim.build import build_all

    out = tmp_path_factory.mktemp("fmu")
    build_all(out, native="host")
    return out
