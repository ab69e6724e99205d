"""The native source FMUs in the project's C test host (tests/c_host/fmi2_host.c): the Linux
binaries, and the win64 DLLs in the host compiled for Windows under wine (marked needs_tool("wine"):
tasks.py test installs Debian's wine64 when it is missing, .ci/run fails if these are skipped).

Each source kind, FMI 2.0 and 3.0, runs on the parameter sets of tests/test_native_sources.py
(the defaults, and sets that change Reals, Integers and Strings: road class, seed, obstacle
text; the default CSV file is read from the FMU's resources, which the DLL opens through the
Windows form of the resources URI). The reference
is independent of the C code: the Python profile of the same kind and parameters
(plate3dof.profiles, what the pythonfmu source FMU evaluates) at the host's communication
points.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from host_support import HostFmu, build_host, read_csv, run_host
from plate3dof.fmu_build.native import build_native, fmu_file
from support.cache import cached_build
from plate3dof.profiles import SOURCES
from test_native_source_fmus import OUTS, peak_errors, rtol_source
from test_native_sources import PARAMETER_SETS

#: communication points per kind: the random tracks cost milliseconds a point in pythonfmu, and
#: over 10 s their peak reaches the track amplitude, against which numpy's summation error is
#: a few 1e-15 (tests/test_native_source_fmus.py)
GRID = {"iso8608": (0.05, 200), "rail": (0.05, 200)}   # 10 s: the peak is the track amplitude
DEFAULT_GRID = (1e-3, 2000)


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("source_hosts")


@pytest.fixture(scope="module")
def native_sources(work) -> Path:
    """Every native source FMU with its Linux and win64 binaries (the session's fmu_dir holds
    the host's binaries only)."""
    def build(out: Path) -> None:
        for kind in SOURCES:
            build_native(out, f"source_{kind}", (2, 3), platforms=["x86_64-linux", "x86_64-windows"])

    return cached_build("sources-linux-windows", build, fallback=work / "fmus")  # support/cache.py


@pytest.fixture(scope="module")
def linux_host(work) -> Path:
    return build_host(work / "linux", target="linux")


@pytest.fixture(scope="module")
def wine_host(work) -> Path:
    return build_host(work / "win", target="windows")


def host_outputs(exe: Path, fmu: HostFmu, work: Path, tag: str, dt: float, steps: int,
                 values: dict, platform: str = "linux") -> np.ndarray:
    csv = work / f"{tag}.csv"
    args = fmu.args(dt=dt, steps=steps, params=values, outputs=OUTS, csv=csv, platform=platform)
    r = run_host(exe, args, wine=platform == "windows")
    assert r.returncode == 0, r.stderr[-3000:]
    header, data = read_csv(csv)
    assert header[1:] == [str(fmu.vr[n]) for n in OUTS]
    assert np.array_equal(data[:, 0], np.arange(steps + 1) * dt)   # t_k = k dt, as written
    return data[:, 1:]


CASES = [(kind, i) for kind in SOURCES for i in range(len(PARAMETER_SETS[kind]))]


@pytest.mark.needs_tool("wine")
@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("kind,case", CASES, ids=[f"{k}-{i}" for k, i in CASES])
def test_native_source_in_the_c_host_on_linux_and_under_wine(native_sources, work, linux_host,
                                                             wine_host, kind, case, version):
    dt, steps = GRID.get(kind, DEFAULT_GRID)
    values = PARAMETER_SETS[kind][case]
    fmu = HostFmu.read(native_sources / fmu_file(f"source_{kind}", version),
                       work / f"unzipped_{kind}{version}")
    tag = f"{kind}{case}_{version}"
    linux = host_outputs(linux_host, fmu, work, f"{tag}_linux", dt, steps, values)
    windows = host_outputs(wine_host, fmu, work, f"{tag}_wine", dt, steps, values, "windows")

    # the host's communication points: row 0 at t0 = 0, row k + 1 after doStep(k dt, dt), at
    # the source's own time k dt + dt (not (k + 1) dt: the two differ in the last bit, which on
    # a random track's dh is 1e-13 of its peak)
    t = np.concatenate([[0.0], np.arange(steps) * dt + dt])
    profile = SOURCES[kind].build(values, str(fmu.unzipped / "resources"))
    ref = np.hstack([profile.h(t), profile.dh(t)])
    assert np.abs(ref[:, :4]).max() > 0, "the run must excite: a zero run would prove nothing"
    err = peak_errors(linux, ref)
    assert max(err.values()) <= rtol_source(kind), (kind, err)
    # the same C for two ABIs; libm (glibc vs the UCRT) may differ in a last bit (a random
    # track's 2048 phasors carry their cos/sin bits for up to 64 steps: a few 1e-16 more)
    err_win = peak_errors(windows, linux)
    assert max(err_win.values()) <= (5e-15 if kind in ("iso8608", "rail") else 1e-15), (kind, err_win)
