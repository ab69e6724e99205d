"""The native motion-coupled wheelset FMU outside Python: the C test host (tests/c_host) runs
its x86_64 Linux binary in an empty environment against the library's motion_coupling
(plate3dof.motion_coupling under FOHStepper: another code), its win64 DLL under wine, the
host's checks of refused calls and FMU state, and a gcc ASan/UBSan build of the FMU's shipped
sources through all of it."""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from host_support import (HostFmu, build_host, read_csv, run_host, sanitized_host, wine_command,
                          write_inputs)
from plate3dof.fmu_build.native import build_native
from plate3dof.wheelset_variables import SPRING_WHEELSET_INPUTS as INPUTS
from plate3dof.wheelset_variables import SPRING_WHEELSET_OUTPUTS as OUTPUTS
from test_native_spring_wheelset import P0, library_run, scenario

VERSIONS = (2, 3)
DT, STEPS = 1e-3, 200


@pytest.fixture(scope="module")
def native(tmp_path_factory) -> dict[int, Path]:
    out = tmp_path_factory.mktemp("spring_wheelset_native")
    built = build_native(out, "wheelset_spring", VERSIONS, platforms="host")
    return {v: built[f"Plate3dofWheelsetSpring{v}"] for v in VERSIONS}


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("spring_wheelset_host")


@pytest.fixture(scope="module")
def host(work) -> Path:
    return build_host(work / "bin")


def reference() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    u = scenario(DT, STEPS)
    return u, library_run(P0, u, DT, start_on_inputs=False)


def check_reference(y: np.ndarray, ref: dict[str, np.ndarray]) -> None:
    for i, n in enumerate(OUTPUTS):
        peak = np.max(np.abs(ref[n]))
        assert peak > 0 and np.max(np.abs(y[:, 1 + i] - ref[n])) <= 1e-12 * peak, n


@pytest.mark.parametrize("version", VERSIONS)
def test_host_in_empty_environment_mirrors_the_library(native, host, work, version):
    """The C host, in a process with an empty environment: every output within 1e-12 of its
    peak of the library's run on the same inputs (w mismatches and rail steps included)."""
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    u, ref = reference()
    infile = write_inputs(work / f"in{version}.txt", u)
    csv = work / f"run{version}.csv"
    args = fmu.args(dt=DT, steps=STEPS, inputs=INPUTS, outputs=OUTPUTS,
                    bool_outputs=["contact_lost"], input_file=infile, csv=csv)
    r = subprocess.run(["env", "-i", str(host), *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    header, y = read_csv(csv)
    assert header[1:] == [str(fmu.vr[n]) for n in (*OUTPUTS, "contact_lost")]
    check_reference(y, ref)


@pytest.mark.parametrize("version", VERSIONS)
def test_windows_binary_under_wine_gives_the_linux_numbers(host, work, version, tmp_path):
    """The win64 DLL in the host compiled for Windows, under wine: the Linux binary's numbers
    to <= 1e-15 of the peak (libm's exp may differ in the last bit between glibc and UCRT)."""
    wine_command()
    built = build_native(tmp_path, "wheelset_spring", (version,),
                         platforms=["x86_64-linux", "x86_64-windows"])
    fmu = HostFmu.read(built[f"Plate3dofWheelsetSpring{version}"], tmp_path / "unzipped")
    wine_host = build_host(work / f"win{version}", target="windows")
    u, _ = reference()
    ys = {}
    for plat, exe, wine in (("linux", host, False), ("windows", wine_host, True)):
        infile = write_inputs(tmp_path / f"in_{plat}.txt", u)
        csv = tmp_path / f"{plat}.csv"
        args = fmu.args(dt=DT, steps=STEPS, inputs=INPUTS, outputs=OUTPUTS,
                        bool_outputs=["contact_lost"], input_file=infile, csv=csv, platform=plat)
        r = run_host(exe, args, wine=wine)
        assert r.returncode == 0, (plat, r.stderr[-3000:])
        ys[plat] = read_csv(csv)[1]
    for i, n in enumerate(OUTPUTS):
        peak = np.max(np.abs(ys["linux"][:, 1 + i]))
        assert peak > 0 and np.max(np.abs(ys["windows"][:, 1 + i] - ys["linux"][:, 1 + i])) \
            <= 1e-15 * peak, n


@pytest.mark.parametrize("version", VERSIONS)
def test_host_checks_refused_calls_and_state(native, host, work, version):
    """NaN inputs, bad step sizes, illegal call sequences and invalid parameters (a negative
    spring) are refused with the FMU staying usable; FMU state get/set/serialize repeats the
    run bit for bit; 20 instances side by side equal each one alone."""
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    base = fmu.args(dt=DT, steps=40, inputs=INPUTS, outputs=OUTPUTS, bool_outputs=["contact_lost"],
                    heaviside=[1e-3, -5e-4, 1e-3, 0.0, 0.02, 0.0, 0.05, 0.0])
    cases = {"nan-input": ["--check", "nan-input"], "bad-dt": ["--check", "bad-dt"],
             "sequence": ["--check", "sequence"], "state": ["--check", "state"],
             "bad-spring": ["--check", "bad-param", "--bad", f"{fmu.vr['k_L']}=-2.0"],
             "instances": ["--instances", "20", "--csv", str(work / f"inst{version}.csv")]}
    for name, extra in cases.items():
        r = run_host(host, [*base, *extra])
        assert r.returncode == 0, (name, r.stderr[-3000:])
    r = run_host(host, [*base, "--check", "bad-param", "--bad", f"{fmu.vr['b_R']}=-2.0"])
    assert "parameter b_R = -2.0 breaks the rule: b_R >= 0 (axle-box damping)" in r.stderr


@pytest.mark.needs_tool("gcc")
@pytest.mark.parametrize("version", VERSIONS)
def test_sanitizer_build_runs_the_reference_and_every_check_clean(native, work, version):
    """The FMU's own sources/ compiled with gcc -fsanitize=address,undefined, run by the host
    built the same way: the reference run (within 1e-12 of the library's peaks) and every
    check exit 0 with no sanitizer report, leak checking on."""
    out = work / f"asan{version}"
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    lib, exe, env = sanitized_host(native[version], out, fmu.model_identifier)
    u, ref = reference()
    infile = write_inputs(out / "in.txt", u)
    base = fmu.args(dt=DT, steps=STEPS, inputs=INPUTS, outputs=OUTPUTS,
                    bool_outputs=["contact_lost"], input_file=infile)
    base[base.index("--lib") + 1] = str(lib)
    cases = {"run": ["--csv", str(out / "run.csv")], "nan-input": ["--check", "nan-input"],
             "bad-dt": ["--check", "bad-dt"], "sequence": ["--check", "sequence"],
             "state": ["--check", "state"],
             "bad-param": ["--check", "bad-param", "--bad", f"{fmu.vr['k_R']}=-1.0"],
             "instances": ["--instances", "10", "--csv", str(out / "inst.csv")]}
    for name, extra in cases.items():
        r = run_host(exe, [*base, *extra], env=env)
        assert r.returncode == 0, (name, r.stderr[-4000:])
        for marker in ("AddressSanitizer", "LeakSanitizer", "runtime error:"):
            assert marker not in r.stderr, (name, r.stderr[-4000:])
    _, y = read_csv(out / "run.csv")
    check_reference(y, ref)
