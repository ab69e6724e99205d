"""The native wheelset FMU outside Python: built for every platform by the project's build, run
by the C test host (tests/c_host/fmi2_host.c) on its reference scenario, under wine too, and
through the host's checks of refused calls and FMU state.

The reference is fmu_src/native/wheelset/wheelset_ref.csv: the closed form of the spec's
equations (fmu_src/native/wheelset/reference.py), which shares no code with the C model.
"""
from __future__ import annotations

import importlib.util
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from host_support import (HostFmu, build_host, read_csv, run_host, sanitized_host, wine_command,
                          write_inputs)
from plate3dof.fmu_build.native import build_native
from plate3dof.fmu_build.toolchain import TARGETS
from plate3dof.wheelset_variables import WHEELSET_INPUTS, WHEELSET_OUTPUTS

ROOT = Path(__file__).resolve().parents[1]
VERSIONS = (2, 3)
REAL_OUTPUTS = WHEELSET_OUTPUTS


def _reference():
    path = ROOT / "fmu_src" / "native" / "wheelset" / "reference.py"
    spec = importlib.util.spec_from_file_location("wheelset_reference", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


REF = _reference()


@pytest.fixture(scope="module")
def native(tmp_path_factory) -> dict[int, Path]:
    """The wheelset FMUs with every platform's binary, as build_all builds them."""
    out = tmp_path_factory.mktemp("wheelset_native")
    built = build_native(out, "wheelset", VERSIONS, platforms="all")
    return {v: built[f"Plate3dofWheelset{v}"] for v in VERSIONS}


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("wheelset_host")


@pytest.fixture(scope="module")
def host(work) -> Path:
    return build_host(work / "bin")


def reference() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    header, data = REF.read_reference()
    col = {n: i for i, n in enumerate(header)}
    return data[:, [col[n] for n in WHEELSET_INPUTS]], {n: data[:, col[n]] for n in
                                                         (*WHEELSET_OUTPUTS, "contact_lost")}


def host_run(exe: Path, fmu: HostFmu, work: Path, tag: str, *, platform: str = "linux",
             wine: bool = False, env: str | None = None) -> np.ndarray:
    u, _ = reference()
    infile = write_inputs(work / f"{tag}_in.txt", u)
    csv = work / f"{tag}.csv"
    args = fmu.args(dt=REF.DT, steps=REF.STEPS, inputs=WHEELSET_INPUTS, outputs=REAL_OUTPUTS,
                    bool_outputs=["contact_lost"], input_file=infile, csv=csv, platform=platform)
    if env == "empty":
        r = subprocess.run(["env", "-i", str(exe), *args], capture_output=True, text=True)
    else:
        r = run_host(exe, args, wine=wine)
    assert r.returncode == 0, r.stderr[-3000:]
    header, data = read_csv(csv)
    assert header[1:] == [str(fmu.vr[n]) for n in (*REAL_OUTPUTS, "contact_lost")]
    return data


@pytest.mark.parametrize("version", VERSIONS)
def test_build_all_builds_the_wheelset_for_every_platform(native, version):
    """build_all's model list holds the wheelset; its FMUs carry every platform's binary and
    their sources (the shared linalg.c among them)."""
    from plate3dof.fmu_build.native import DEFAULT_MODELS

    assert "wheelset" in DEFAULT_MODELS
    want = {2: {"linux64", "aarch64-linux", "win64", "darwin64"},
            3: {t.fmi3 for t in TARGETS.values()}}[version]
    with zipfile.ZipFile(native[version]) as z:
        dirs = {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/")}
        assert dirs == want
        assert "sources/model.c" in z.namelist() and "sources/linalg.c" in z.namelist()


@pytest.mark.parametrize("version", VERSIONS)
def test_host_in_empty_environment_reproduces_the_reference_csv(native, host, work, version):
    """The C host, in a process with an empty environment, runs the x86_64 Linux binary on the
    reference inputs: every output within 1e-12 of its peak of the closed form, the contact
    flag exactly where the closed form has it."""
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    y = host_run(host, fmu, work, f"empty{version}", env="empty")
    _, ref = reference()
    for i, n in enumerate(REAL_OUTPUTS):
        peak = np.max(np.abs(ref[n]))
        assert np.max(np.abs(y[:, 1 + i] - ref[n])) <= 1e-12 * peak, n
    assert np.array_equal(y[:, -1], ref["contact_lost"])


@pytest.mark.parametrize("version", VERSIONS)
def test_windows_binary_under_wine_gives_the_linux_numbers(native, host, work, version):
    """The win64 DLL in the host compiled for Windows, under wine: the Linux numbers to
    <= 1e-15 of the peak (libm's exp, cos may differ in the last bit between glibc and UCRT)."""
    wine_command()
    wine_host = build_host(work / "win", target="windows")
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    y_linux = host_run(host, fmu, work, f"linux{version}")
    y_win = host_run(wine_host, fmu, work, f"wine{version}", platform="windows", wine=True)
    for i, n in enumerate(REAL_OUTPUTS):
        peak = np.max(np.abs(y_linux[:, 1 + i]))
        assert np.max(np.abs(y_win[:, 1 + i] - y_linux[:, 1 + i])) <= 1e-15 * peak, n
    assert np.array_equal(y_win[:, -1], y_linux[:, -1])


@pytest.mark.parametrize("version", VERSIONS)
def test_host_checks_refused_calls_and_state(native, host, work, version):
    """The host's checks: NaN inputs, bad step sizes, illegal call sequences and invalid
    parameters are refused with the FMU staying usable; FMU state get/set/serialize repeats
    the run bit for bit; 20 instances side by side equal each one alone."""
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    base = fmu.args(dt=REF.DT, steps=40, inputs=WHEELSET_INPUTS, outputs=REAL_OUTPUTS,
                    bool_outputs=["contact_lost"],
                    heaviside=[1.2e5, 1.0e5, 1e-3, 0.0, 0.05, 0.0])
    cases = {"nan-input": ["--check", "nan-input"], "bad-dt": ["--check", "bad-dt"],
             "sequence": ["--check", "sequence"], "state": ["--check", "state"],
             "bad-param": ["--check", "bad-param", "--bad", f"{fmu.vr['m_ws']}=-2.0"],
             "bad-contact": ["--check", "bad-param", "--bad", f"{fmu.vr['k_c']}=0.0"],
             "instances": ["--instances", "20", "--csv", str(work / f"inst{version}.csv")]}
    for name, extra in cases.items():
        r = run_host(host, [*base, *extra])
        assert r.returncode == 0, (name, r.stderr[-3000:])
    r = run_host(host, [*base, "--check", "bad-param", "--bad", f"{fmu.vr['m_ws']}=-2.0"])
    assert "parameter m_ws = -2.0 breaks the rule: m_ws > 0 (mass matrix positive definite)" \
        in r.stderr


@pytest.mark.needs_tool("gcc")
@pytest.mark.parametrize("version", VERSIONS)
def test_sanitizer_build_runs_the_reference_and_every_check_clean(native, work, version):
    """The FMU's own sources/ compiled with gcc -fsanitize=address,undefined, run by the host
    built the same way: the reference run (within 1e-12 of the CSV's peaks) and every check
    exit 0 with no sanitizer report, leak checking on."""
    out = work / f"asan{version}"
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    lib, exe, env = sanitized_host(native[version], out, fmu.model_identifier)
    u, ref = reference()
    infile = write_inputs(out / "in.txt", u)
    base = fmu.args(dt=REF.DT, steps=REF.STEPS, inputs=WHEELSET_INPUTS, outputs=REAL_OUTPUTS,
                    bool_outputs=["contact_lost"], input_file=infile)
    base[base.index("--lib") + 1] = str(lib)
    cases = {"run": ["--csv", str(out / "run.csv")], "nan-input": ["--check", "nan-input"],
             "bad-dt": ["--check", "bad-dt"], "sequence": ["--check", "sequence"],
             "state": ["--check", "state"],
             "bad-param": ["--check", "bad-param", "--bad", f"{fmu.vr['k_c']}=0.0"],
             "instances": ["--instances", "10", "--csv", str(out / "inst.csv")]}
    for name, extra in cases.items():
        r = run_host(exe, [*base, *extra], env=env)
        assert r.returncode == 0, (name, r.stderr[-4000:])
        for marker in ("AddressSanitizer", "LeakSanitizer", "runtime error:"):
            assert marker not in r.stderr, (name, r.stderr[-4000:])
    _, y = read_csv(out / "run.csv")
    for i, n in enumerate(REAL_OUTPUTS):
        assert np.max(np.abs(y[:, 1 + i] - ref[n])) <= 1e-12 * np.max(np.abs(ref[n])), n
