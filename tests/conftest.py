"""Shared fixtures and the system-tool marker.

`fmu_dir`: every FMU of the project (fmu_src/plate3dof_*.py, the generated source scripts and
the native FMUs, these for the host platform only: the all-platform build has its own test), built once for all of the
session's workers (tests/support/cache.py: keyed by a digest of the sources) and copied into a
temporary folder; returns that folder (files <model name>.fmu).

`@pytest.mark.needs_tool("wine", ...)`: the test runs a system tool (tasks.py SYSTEM_TOOLS); when
it is missing the test is skipped with a one-line reason, or fails under CI=true /
PLATE3DOF_REQUIRE_TOOLS=1 (tests/support/tools.py).
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

# The test process itself loads the pythonfmu FMUs (fmpy's FMU2Slave in fmu_support.py and
# others): release their binaries at exit, so pytest's own exit status stays clean (issue 22)
import plate3dof.cosim.teardown  # noqa: F401,E402

from hypothesis import settings as _hypothesis_settings

# Property tests draw the same examples on every run ("derandomize": a seed per test), so a
# run is reproducible and CI judges the same cases the developer saw; HYPOTHESIS_PROFILE=explore
# draws new ones (and keeps failures in .hypothesis/ to replay).
_hypothesis_settings.register_profile("repeatable", derandomize=True)
_hypothesis_settings.register_profile("explore", derandomize=False)
_hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))

from support.cache import cached_build, copy_of
from support.tools import (SYSTEM_TOOLS, check_names, find_tool, missing_reason, require_tool,
                           tools_required)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "needs_tool(*names): the test runs these system tools ("
                            + ", ".join(SYSTEM_TOOLS) + "); skipped when one is missing, "
                            "failed instead with CI=true or PLATE3DOF_REQUIRE_TOOLS=1")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        for mark in item.iter_markers("needs_tool"):
            check_names(tuple(mark.args), item.nodeid)
            missing = [n for n in mark.args if find_tool(n) is None]
            if missing and not tools_required():   # a skip marker: the summary names the test
                item.add_marker(pytest.mark.skip(reason=missing_reason(missing[0])))


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    if not tools_required():
        return
    for mark in item.iter_markers("needs_tool"):   # fail before the fixtures build anything
        for name in mark.args:
            require_tool(name)


@pytest.fixture(scope="session")
def pythonfmu_plate_and_source(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, str]:
    """The pythonfmu plate and Heaviside source FMUs (paths), built once for all workers and
    copied into this session's folder, as fmu_dir is: in the full suite the cached folder was
    gone while this worker's child processes read it (20 of 30 children: no such file), since
    a cached build of a new digest removes the other digests' folders."""
    from plate3dof.fmu_build.build import build_script_fmu

    out = tmp_path_factory.mktemp("pyfmu")
    d = cached_build("pythonfmu-plate-heaviside",
                     lambda d: [build_script_fmu(m, d) for m in ("Plate3dofPlate", "SourceHeaviside")],
                     fallback=out)
    if d != out:
        d = copy_of(d, out)
    return str(d / "Plate3dofPlate.fmu"), str(d / "SourceHeaviside.fmu")


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from plate3dof.fmu_build.build import build_all

    out = tmp_path_factory.mktemp("fmu")
    built = cached_build("fmu-host", lambda d: build_all(d, native="host"), fallback=out)
    return built if built == out else copy_of(built, out)


# PLATE3DOF_TEST_CPU=FILE: one line per test (nodeid, wall s, CPU s of the worker and its waited
# children) appended to FILE.<worker>: CPU time, unlike pytest's wall --durations, hardly
# depends on the machine's load, so it shows where the suite's time goes on a busy machine
if os.environ.get("PLATE3DOF_TEST_CPU"):
    import time as _time

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
        t0, c0 = _time.perf_counter(), os.times()
        yield
        t1, c1 = _time.perf_counter(), os.times()
        cpu = sum(b - a for a, b in zip(c0[:4], c1[:4]))
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        with open(f"{os.environ['PLATE3DOF_TEST_CPU']}.{worker}", "a") as f:
            f.write(f"{item.nodeid}\t{t1 - t0:.3f}\t{cpu:.3f}\n")
