"""The native plate FMU outside Python: the project's C test host (tests/c_host/fmi2_host.c) runs
it in a process with an empty environment and under wine; every platform's binary is checked for
its format, its dependencies and the FMI functions it exports; crashes, a sanitizer build,
memory over 1e6 steps and 100 instances side by side (issue 12, "what it must show").

References are independent of the code under test: the library's exact stepper
(plate3dof.simulate_exact), the FMI headers' own list of functions, and the host's comparison of
each instance run side by side against the same instance run alone.
"""
from __future__ import annotations

import re
import subprocess
import zipfile
from pathlib import Path

import lief
import numpy as np
import pytest

from host_support import (HostFmu, build_host, fmi_headers, read_csv, run_host,
                          sanitized_host, write_inputs)
from plate3dof import lab_plate, simulate_exact
from plate3dof.fmu_build.native import build_native
from support.cache import cached_build
from plate3dof.outputs import OUTPUT_NAMES, peak_relative_errors
from plate3dof.params import PARAMETER_NAMES
from plate3dof.variables import INPUT_NAMES


FMI_VERSIONS = (2, 3)
DT, STEPS = 1e-3, 400
LEVER = 0.5          # angles count as the displacement 0.5 m away (as in the other FMU tests)
XA, YA = 0.31, -0.17


@pytest.fixture(scope="module")
def native(tmp_path_factory) -> dict[int, Path]:
    """The native plate FMUs, every platform's binary in each: {FMI version: FMU}."""
    out = tmp_path_factory.mktemp("native")   # one build for every worker (support/cache.py)
    built = cached_build("plate-all", lambda d: build_native(d, "plate", FMI_VERSIONS,
                                                             platforms="all"), fallback=out)
    return {v: built / f"Plate3dofNative{v}.fmu" for v in FMI_VERSIONS}


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("host")


@pytest.fixture(scope="module")
def host(work) -> Path:
    return build_host(work / "bin")


def inputs() -> tuple[np.ndarray, np.ndarray]:
    """Support heights and rates at the communication points: a 5 mm step under supports 1 and
    3 at 0.05 s (through the dampers: the jump rule), a 2 mm, 7 Hz wave under 2 and 4 with its
    exact rate (the first-order hold)."""
    t = DT * np.arange(STEPS + 1)
    h = np.zeros((len(t), 4))
    dh = np.zeros_like(h)
    h[t >= 0.05, 0] = h[t >= 0.05, 2] = 5e-3
    w = 2 * np.pi * 7.0
    h[:, 1], dh[:, 1] = 2e-3 * np.sin(w * t), 2e-3 * w * np.cos(w * t)
    h[:, 3], dh[:, 3] = 2e-3 * np.sin(w * t + 1.0), 2e-3 * w * np.cos(w * t + 1.0)
    return h, dh


def plate_params() -> dict[str, float]:
    """Case M5 (general mass asymmetry) with unequal supports: every parameter set by the host."""
    p = lab_plate("M5").as_dict()
    p.update(k2=26000.0, b3=90.0, lx4=0.41, ly2=0.29)
    return {**{n: p[n] for n in PARAMETER_NAMES}, "xA": XA, "yA": YA}


def reference() -> np.ndarray:
    from plate3dof.params import PlateParams

    p = plate_params()
    h, dh = inputs()
    params = PlateParams(**{n: p[n] for n in PARAMETER_NAMES})
    return simulate_exact(params, h, dh, dt=DT, xA=XA, yA=YA).y


def host_run(exe: Path, fmu: HostFmu, work: Path, tag: str, *, platform: str = "linux",
             wine: bool = False, env: dict | None = None, extra=()) -> tuple[np.ndarray, str]:
    h, dh = inputs()
    infile = write_inputs(work / f"{tag}_in.txt", np.hstack([h, dh]))
    csv = work / f"{tag}.csv"
    args = fmu.args(dt=DT, steps=STEPS, params=plate_params(), inputs=INPUT_NAMES,
                    outputs=OUTPUT_NAMES, bool_outputs=["liftoff"], input_file=infile, csv=csv,
                    platform=platform, extra=extra)
    if env == "empty":   # a process started with an empty environment
        r = subprocess.run(["env", "-i", str(exe), *args], capture_output=True, text=True)
    else:
        r = run_host(exe, args, env=env, wine=wine)
    assert r.returncode == 0, r.stderr[-3000:]
    header, data = read_csv(csv)
    assert header[1:] == [str(fmu.vr[n]) for n in (*OUTPUT_NAMES, "liftoff")]
    return data, r.stderr


# ---- the Linux binary needs nothing but the C runtime ------------------------------------------

@pytest.mark.parametrize("platform_dir", ["linux64", "x86_64-linux", "aarch64-linux"])
def test_linux_binaries_depend_on_libc_and_libm_only(native, platform_dir):
    """DT_NEEDED of every Linux binary: libc and libm, nothing else (no libpython, no
    libstdc++, no libgcc_s); the glibc symbol versions it asks for are at most 2.17."""
    checked = 0
    for version, fmu in native.items():
        with zipfile.ZipFile(fmu) as z:
            names = [n for n in z.namelist() if n.startswith(f"binaries/{platform_dir}/")]
            for name in names:
                elf = lief.ELF.parse(list(z.read(name)))
                assert elf.header.file_type == lief.ELF.Header.FILE_TYPE.DYN, name
                assert set(elf.libraries) <= {"libc.so.6", "libm.so.6"}, (name, elf.libraries)
                for req in elf.symbols_version_requirement:
                    for aux in req.get_auxiliary_symbols():
                        major, minor = map(int, aux.name.removeprefix("GLIBC_").split(".")[:2])
                        assert (major, minor) <= (2, 17), (name, req.name, aux.name)
                checked += 1
    assert checked == sum(platform_dir in PLATFORM_DIRS_OF[v] for v in native)


PLATFORM_DIRS_OF = {2: ("linux64", "aarch64-linux", "win64", "darwin64"),
                    3: ("x86_64-linux", "aarch64-linux", "x86_64-windows", "x86_64-darwin",
                        "aarch64-darwin")}


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_host_in_empty_environment_equals_library(native, host, work, version):
    """The C host in a process started with `env -i` (no PATH, no PYTHONHOME, nothing) runs the
    x86_64 Linux binary: every output equals simulate_exact to <= 1e-12 of its peak."""
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    y, _ = host_run(host, fmu, work, f"empty{version}", env="empty")
    ref = reference()
    err = peak_relative_errors(y[:, 1:1 + len(OUTPUT_NAMES)], ref, LEVER)
    assert max(err.values()) <= 1e-12, err
    liftoff = y[:, -1].astype(bool)
    assert np.array_equal(liftoff, (ref[:, [OUTPUT_NAMES.index(f"Q{j}") for j in range(1, 5)]] < 0).any(axis=1))


# ---- Windows under wine ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def wine_host(work) -> Path:
    return build_host(work / "win", target="windows")


@pytest.mark.needs_tool("wine")
@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_windows_binary_under_wine_gives_the_linux_numbers(native, host, wine_host, work, version):
    """The host compiled for x86_64 Windows runs the FMU's win64 DLL under wine (tasks.py test
    installs Debian's wine64 when it is missing; .ci/run fails if this test is skipped): the same
    numbers as the Linux binary in the Linux host, to <= 1e-15 of the peak (the same C compiled for two ABIs; libm's
    exp may differ in the last bit between glibc and the UCRT)."""
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    y_linux, _ = host_run(host, fmu, work, f"linux{version}")
    y_win, _ = host_run(wine_host, fmu, work, f"wine{version}", platform="windows", wine=True)
    assert y_win.shape == y_linux.shape
    err = peak_relative_errors(y_win[:, 1:1 + len(OUTPUT_NAMES)], y_linux[:, 1:1 + len(OUTPUT_NAMES)], LEVER)
    assert max(err.values()) <= 1e-15, err
    assert np.array_equal(y_win[:, -1], y_linux[:, -1])


# ---- every platform: format and exported FMI functions ------------------------------------------

def standard_functions(version: int) -> set[str]:
    """Every function the FMI standard's header declares (fmiXFunctions.h, shipped by fmpy)."""
    text = (fmi_headers() / f"fmi{version}Functions.h").read_text()
    names = set(re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+)\s*;", text))
    assert len(names) >= {2: 40, 3: 70}[version]   # the header parsed, not an empty set
    return names


def _exports(binary) -> set[str]:
    return {f.name.lstrip("_") if isinstance(binary, lief.MachO.Binary) else f.name
            for f in binary.exported_functions}


EXPECTED = {   # FMI platform folder -> (parser, check of the header)
    "linux64": ("ELF", lief.ELF.ARCH.X86_64), "x86_64-linux": ("ELF", lief.ELF.ARCH.X86_64),
    "aarch64-linux": ("ELF", lief.ELF.ARCH.AARCH64),
    "win64": ("PE", lief.PE.Header.MACHINE_TYPES.AMD64),
    "x86_64-windows": ("PE", lief.PE.Header.MACHINE_TYPES.AMD64),
    "x86_64-darwin": ("MachO", (lief.MachO.Header.CPU_TYPE.X86_64,)),
    "aarch64-darwin": ("MachO", (lief.MachO.Header.CPU_TYPE.ARM64,)),
    "darwin64": ("MachO", (lief.MachO.Header.CPU_TYPE.ARM64, lief.MachO.Header.CPU_TYPE.X86_64)),
}


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_every_platform_binary_has_its_format_and_all_fmi_functions(native, version):
    """Parsed with lief: ELF x86_64 / aarch64 shared objects, a PE x86_64 DLL, Mach-O dylibs
    (FMI 2: one universal darwin64 binary holding an x86_64 and an arm64 slice; FMI 3: one
    thin binary per folder); each exports every function of the standard's header, and pulls
    in nothing beyond the C runtime of its platform."""
    want = standard_functions(version)
    with zipfile.ZipFile(native[version]) as z:
        binaries = {n.split("/")[1]: z.read(n) for n in z.namelist()
                    if n.startswith("binaries/") and not n.endswith("/")}
    assert sorted(binaries) == sorted(PLATFORM_DIRS_OF[version])
    for folder, data in binaries.items():
        kind, machine = EXPECTED[folder]
        if kind == "ELF":
            b = lief.ELF.parse(list(data))
            assert b.header.machine_type == machine, folder
            assert set(b.libraries) <= {"libc.so.6", "libm.so.6"}, (folder, b.libraries)
            slices = [b]
        elif kind == "PE":
            b = lief.PE.parse(list(data))
            assert b.header.machine == machine, folder
            assert b.header.has_characteristic(lief.PE.Header.CHARACTERISTICS.DLL), folder
            crt = [d for d in b.libraries if not (d.lower().startswith("api-ms-win-crt-")
                                                   or d.lower() in ("kernel32.dll", "msvcrt.dll"))]
            assert crt == [], (folder, b.libraries)
            slices = [b]
        else:
            fat = lief.MachO.parse(list(data))
            slices = list(fat)
            assert sorted(str(s.header.cpu_type) for s in slices) == sorted(map(str, machine)), folder
            for s in slices:
                assert s.header.file_type == lief.MachO.Header.FILE_TYPE.DYLIB, folder
                deps = [lib.name for lib in s.libraries
                        if lib.command == lief.MachO.LoadCommand.TYPE.LOAD_DYLIB]
                assert deps == ["/usr/lib/libSystem.B.dylib"], (folder, deps)
        for s in slices:
            missing = want - _exports(s)
            assert not missing, (folder, sorted(missing))


# ---- crashes, sanitizers, memory, instances ------------------------------------------------------

@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_no_crash_in_100_host_runs(native, host, work, version):
    """100 fresh processes of the host on the native FMU (10 steps each, loaded, run, freed,
    unloaded, exited): every one exits 0 with its results written."""
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    csv = work / f"short{version}.csv"
    args = fmu.args(dt=DT, steps=10, inputs=INPUT_NAMES, outputs=OUTPUT_NAMES,
                    heaviside=[0.01, 0, 0, 0, 0, 0, 0, 0], csv=csv, logging=False)
    outcomes = []
    for _ in range(100):
        csv.unlink(missing_ok=True)
        r = run_host(host, args)
        outcomes.append((r.returncode, csv.exists() and len(csv.read_text().splitlines())))
    assert outcomes == [(0, 12)] * 100, sorted(set(outcomes))


@pytest.mark.needs_tool("gcc")
@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_sanitizer_build_runs_every_host_case_clean(native, work, version):
    """FMU sources (from the FMU's sources/ folder) and host built with gcc
    -fsanitize=address,undefined: a normal run (equal to the library), the error cases (NaN/inf
    inputs, step sizes <= 0 or not finite, an invalid parameter at initialization and during the
    run, illegal call sequences), FMU state get/set/serialize and 100 instances: each exits 0
    with no sanitizer report, leak checking on."""
    out = work / f"asan{version}"
    out.mkdir()
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    lib, exe, env = sanitized_host(native[version], out, fmu.model_identifier)
    base = fmu.args(dt=DT, steps=40, inputs=INPUT_NAMES, outputs=OUTPUT_NAMES,
                    bool_outputs=["liftoff"], heaviside=[0.01, 0, 0.005, 0, 0.1, 0, 0, 0])
    base[base.index("--lib") + 1] = str(lib)
    cases = {"run": ["--csv", str(out / "run.csv")], "nan-input": ["--check", "nan-input"],
             "bad-dt": ["--check", "bad-dt"], "sequence": ["--check", "sequence"],
             "state": ["--check", "state"],
             "bad-param": ["--check", "bad-param", "--bad", f"{fmu.vr['Jx']}=-2.0"],
             "bad-param-inertia": ["--check", "bad-param", "--bad", f"{fmu.vr['Dxy']}=50.0"],
             "instances": ["--instances", "100", "--csv", str(out / "inst.csv")]}
    for name, extra in cases.items():
        r = run_host(exe, [*base, *extra], env=env)
        assert r.returncode == 0, (name, r.stderr[-4000:])
        for marker in ("AddressSanitizer", "LeakSanitizer", "runtime error:"):
            assert marker not in r.stderr, (name, r.stderr[-4000:])
    _, y = read_csv(out / "run.csv")
    h = np.tile([0.01, 0, 0.005, 0], (41, 1))
    dh = np.tile([0.1, 0, 0, 0], (41, 1))
    ref = simulate_exact(lab_plate("M0"), h, dh, dt=DT).y
    assert max(peak_relative_errors(y[:, 1:1 + len(OUTPUT_NAMES)], ref, LEVER).values()) <= 1e-12


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_one_million_steps_with_flat_memory(native, host, work, version):
    """1e6 steps (inputs set, outputs read, doStep): resident memory sampled every 1e5 steps
    grows by less than 64 kB after the first 1e5 (no heap growth per step)."""
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    args = fmu.args(dt=DT, steps=1_000_000, inputs=INPUT_NAMES, outputs=OUTPUT_NAMES,
                    bool_outputs=["liftoff"], heaviside=[0.01, 0, 0, 0, 0, 0, 0, 0],
                    logging=False, extra=["--memory"])
    r = run_host(host, args)
    assert r.returncode == 0, r.stderr[-2000:]
    rss = {int(k): int(kb) for _, k, kb in (ln.split() for ln in r.stdout.splitlines()
                                            if ln.startswith("rss "))}
    assert sorted(rss) == list(range(0, 1_000_001, 100_000))
    growth = max(rss.values()) - rss[100_000]
    assert growth < 64, rss


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_100_instances_in_one_process_are_independent(native, host, work, version):
    """100 instances side by side, instance i fed the inputs scaled by i + 1 and stepped
    interleaved: the host finds each bit-identical to the same instance run alone; and a few
    instances checked against the library with their scaled inputs."""
    fmu = HostFmu.read(native[version], work / f"unzipped{version}")
    h, dh = inputs()
    steps = 100
    infile = write_inputs(work / f"inst{version}_in.txt", np.hstack([h, dh])[:steps + 1])
    csv = work / f"inst{version}.csv"
    args = fmu.args(dt=DT, steps=steps, inputs=INPUT_NAMES, outputs=OUTPUT_NAMES,
                    input_file=infile, csv=csv, logging=False, extra=["--instances", "100"])
    r = run_host(host, args)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "100 instances side by side equal each run alone, bit for bit" in r.stderr
    header, data = read_csv(csv)
    n_out = len(OUTPUT_NAMES)
    assert data.shape == (steps + 1, 1 + 100 * n_out)
    for i in (0, 1, 49, 99):
        y = data[:, 1 + i * n_out:1 + (i + 1) * n_out]
        ref = simulate_exact(lab_plate("M0"), (i + 1) * h[:steps + 1], (i + 1) * dh[:steps + 1], dt=DT).y
        assert max(peak_relative_errors(y, ref, LEVER).values()) <= 1e-12, i
