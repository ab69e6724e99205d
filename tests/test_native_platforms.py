"""Binaries that load where users are (issue 21): every binary of every native FMU (the plate and
the six sources, FMI 2 and 3, each Mach-O slice) held to the runtime table of docs/native_fmu.md
("Runtime needs per platform"), and the aarch64 Linux binaries run under qemu-aarch64.

The references are outside the build: the table the docs state (parsed from the page, so page
and binaries cannot drift apart), lief's reading of each format, the Mach-O code directory's
page hashes recomputed from the bytes, and for the emulated runs the x86_64 binary in the x86_64
host and the library's exact stepper.
"""
from __future__ import annotations

import hashlib
import re
import shutil
import struct
import zipfile
from pathlib import Path

import lief
import numpy as np
import pytest

from host_support import HostFmu, build_host, read_csv, run_host, write_inputs
from plate3dof import lab_plate, simulate_exact
from plate3dof.fmu_build.native import DEFAULT_MODELS, build_natives, fmu_file
from plate3dof.outputs import OUTPUT_NAMES, peak_relative_errors
from plate3dof.params import PARAMETER_NAMES, PlateParams
from plate3dof.profiles.tables import OUTPUT_VARIABLES
from plate3dof.variables import INPUT_NAMES

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "native_fmu.md"
lief.logging.disable()


# ---- the documented table ----------------------------------------------------------------------

def runtime_table() -> dict[str, dict]:
    """docs/native_fmu.md's "Runtime needs per platform": platform -> folders, minimum,
    libraries, signature (the backquoted words of each cell)."""
    text = DOC.read_text()
    section = text[text.index("### Runtime needs per platform"):]
    section = section[:section.index("\n###", 1)] if "\n###" in section[1:] else section
    rows = [ln for ln in section.splitlines() if ln.startswith("| ") and "`" in ln]
    table = {}
    for ln in rows:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        words = [re.findall(r"`([^`]+)`", c) for c in cells]
        table[cells[0]] = {"folders": words[1], "minimum": words[2][0] if words[2] else None,
                           "libraries": set(words[3]), "signature": words[4][0] if words[4] else None}
    assert sorted(table) == ["Linux aarch64", "Linux x86_64", "Windows x86_64", "macOS arm64",
                             "macOS x86_64"], sorted(table)
    return table


TABLE = runtime_table()
ARCH_OF_SLICE = {lief.MachO.Header.CPU_TYPE.X86_64: "macOS x86_64",
                 lief.MachO.Header.CPU_TYPE.ARM64: "macOS arm64"}


def test_documented_macos_minimum_is_the_first_arm64_macos():
    """The issue's bar: arm64 at most 11.0 (the first macOS on arm64); x86_64 no higher."""
    def version(row: str) -> tuple[int, ...]:
        return tuple(int(x) for x in TABLE[row]["minimum"].removeprefix("macOS ").split("."))
    assert version("macOS arm64") <= (11, 0)
    assert version("macOS x86_64") <= (11, 0)


# ---- every binary of every native FMU, every platform ------------------------------------------

@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """Every native FMU of the default build (the plate and each source, FMI 2 and 3), with
    every platform's binaries: {FMU file name: path}."""
    out = tmp_path_factory.mktemp("platforms")
    built = {p.name: p
             for p in build_natives(out, DEFAULT_MODELS, (2, 3), platforms="all").values()}
    assert len(built) == 2 * len(DEFAULT_MODELS)
    return built


def binaries(fmus: dict[str, Path]):
    """(FMU name, folder, bytes) of every binary under binaries/ of every FMU."""
    for name, path in sorted(fmus.items()):
        with zipfile.ZipFile(path) as z:
            for entry in z.namelist():
                if entry.startswith("binaries/") and not entry.endswith("/"):
                    yield name, entry.split("/")[1], z.read(entry)


def fat_slices(data: bytes) -> list[bytes]:
    """The thin Mach-O files inside a universal one (fat header: big-endian, one
    (cputype, subtype, offset, size, align) entry per slice), or [data] for a thin one."""
    if data[:4] != b"\xca\xfe\xba\xbe":
        return [data]
    n = struct.unpack(">I", data[4:8])[0]
    return [data[off:off + size] for _, _, off, size, _ in
            (struct.unpack(">5I", data[8 + 20 * i:28 + 20 * i]) for i in range(n))]


def glibc_versions(elf: lief.ELF.Binary) -> list[tuple[int, ...]]:
    return [tuple(int(x) for x in aux.name.removeprefix("GLIBC_").split("."))
            for req in elf.symbols_version_requirement for aux in req.get_auxiliary_symbols()
            if aux.name.startswith("GLIBC_")]


def row_of_folder(folder: str, kind: str) -> str:
    rows = [r for r, v in TABLE.items() if folder in v["folders"]
            and (kind != "macho" or r.startswith("macOS"))]
    assert len(rows) == 1 or kind == "macho", (folder, rows)
    return rows[0]


def test_every_elf_needs_its_documented_glibc_and_libraries(fmus):
    """Each ELF's highest GLIBC_x.y symbol version equals the documented baseline of its
    platform (not only below it: a table that says more than the binaries need is wrong too),
    and its DT_NEEDED set is the documented one."""
    checked = 0
    for name, folder, data in binaries(fmus):
        if data[:4] != b"\x7fELF":
            continue
        row = TABLE[row_of_folder(folder, "elf")]
        elf = lief.ELF.parse(list(data))
        want = tuple(int(x) for x in row["minimum"].removeprefix("GLIBC_").split("."))
        assert max(glibc_versions(elf)) == want, (name, folder, sorted(set(glibc_versions(elf))))
        assert set(elf.libraries) == row["libraries"], (name, folder, elf.libraries)
        checked += 1
    assert checked == 2 * len(fmus)   # FMI 2: linux64, aarch64-linux; FMI 3: x86_64-, aarch64-linux


def test_every_pe_imports_the_documented_dlls(fmus):
    """Each DLL's imports lie in the documented set, all of them together are that set exactly,
    and the header's minimum Windows is the documented one."""
    row = TABLE["Windows x86_64"]
    union, checked = set(), 0
    for name, folder, data in binaries(fmus):
        if data[:2] != b"MZ":
            continue
        assert row_of_folder(folder, "pe") == "Windows x86_64"
        pe = lief.PE.parse(list(data))
        libs = set(pe.libraries)
        assert libs <= row["libraries"], (name, folder, sorted(libs - row["libraries"]))
        union |= libs
        oh = pe.optional_header
        got = f"Windows {oh.major_operating_system_version}.{oh.minor_operating_system_version}"
        assert got == row["minimum"], (name, folder, got)
        checked += 1
    assert checked == len(fmus)
    assert union == row["libraries"], sorted(union ^ row["libraries"])


def macos_minimum(s: lief.MachO.Binary) -> str:
    """The minimum macOS of one slice: LC_BUILD_VERSION's minos, or LC_VERSION_MIN_MACOSX for
    targets below 10.14 (the linker writes one of the two, never both)."""
    assert s.has_build_version != s.has_version_min, "exactly one minimum-OS load command"
    if s.has_build_version:
        assert s.build_version.platform == lief.MachO.BuildVersion.PLATFORMS.MACOS
        v = s.build_version.minos
    else:
        assert s.version_min.command == lief.MachO.LoadCommand.TYPE.VERSION_MIN_MACOSX
        v = s.version_min.version
    return f"macOS {v[0]}.{v[1]}" + (f".{v[2]}" if v[2] else "")


CS_ADHOC = 0x2   # CodeDirectory flag: signed without an identity (what arm64 needs at minimum)


def code_directory_verifies(thin: bytes, s: lief.MachO.Binary) -> int:
    """Parse the slice's signature (SuperBlob -> CodeDirectory, big-endian) and recompute every
    code page's hash from the slice's bytes; returns the CodeDirectory's flags."""
    sig = s.code_signature
    blob = thin[sig.data_offset:sig.data_offset + sig.data_size]
    magic, _, count = struct.unpack(">III", blob[:12])
    assert magic == 0xFADE0CC0, hex(magic)   # CSMAGIC_EMBEDDED_SIGNATURE
    slots = dict(struct.unpack(">II", blob[12 + 8 * i:20 + 8 * i]) for i in range(count))
    cd = blob[slots[0]:]                     # slot 0: the CodeDirectory
    magic, _, _, flags, hash_off, _, _, n_code, code_limit = struct.unpack(">9I", cd[:36])
    hash_size, hash_type, _, page_log2 = cd[36:40]
    assert magic == 0xFADE0C02 and hash_type == 2 and hash_size == 32   # SHA-256
    page = 1 << page_log2
    assert code_limit == sig.data_offset and n_code == -(-code_limit // page)
    for k in range(n_code):
        want = cd[hash_off + k * hash_size:hash_off + (k + 1) * hash_size]
        assert hashlib.sha256(thin[k * page:min((k + 1) * page, code_limit)]).digest() == want, k
    return flags


def test_every_macho_slice_has_its_documented_minimum_libraries_and_signature(fmus):
    """Every slice of every Mach-O (FMI 2's universal darwin64 and FMI 3's thin ones): its
    minimum macOS is the documented one of its architecture; it links libSystem only; the arm64
    slices carry an ad-hoc signature whose page hashes match the bytes (the arm64 kernel refuses
    unsigned code and kills a process on a page that does not match), the x86_64 ones none."""
    seen = {"macOS x86_64": 0, "macOS arm64": 0}
    for name, folder, data in binaries(fmus):
        if data[:4] not in (b"\xca\xfe\xba\xbe", b"\xcf\xfa\xed\xfe"):
            continue
        for thin in fat_slices(data):
            s = lief.MachO.parse(list(thin)).at(0)
            row_name = ARCH_OF_SLICE[s.header.cpu_type]
            row = TABLE[row_name]
            assert folder in row["folders"], (name, folder, row_name)
            assert macos_minimum(s) == row["minimum"], (name, folder, row_name, macos_minimum(s))
            deps = {lib.name for lib in s.libraries
                    if lib.command == lief.MachO.LoadCommand.TYPE.LOAD_DYLIB}
            assert deps == row["libraries"], (name, folder, deps)
            if row["signature"] == "ad-hoc":
                assert s.has_code_signature, (name, folder)
                assert code_directory_verifies(thin, s) & CS_ADHOC, (name, folder)
            else:
                assert row["signature"] is None and not s.has_code_signature, (name, folder)
            seen[row_name] += 1
    # FMI 2: one universal binary with both slices; FMI 3: one thin binary per architecture
    assert seen == {"macOS x86_64": len(fmus), "macOS arm64": len(fmus)}, seen


# ---- the aarch64 Linux binaries under qemu-aarch64 ---------------------------------------------

DT, STEPS = 1e-3, 400
LEVER = 0.5


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("qemu")


@pytest.fixture(scope="module")
def hosts(work) -> dict[str, Path]:
    """The C test host for x86_64 Linux and for aarch64 Linux (one source file, two targets)."""
    return {"linux": build_host(work / "x86_64"), "aarch64-linux": build_host(work / "aarch64",
                                                                             target="aarch64-linux")}


def plate_inputs() -> np.ndarray:
    """A 5 mm step under supports 1 and 3 at 0.05 s and a 2 mm, 7 Hz wave under 2 with its
    exact rate: the jump rule and the first-order hold, as the wine test drives them."""
    t = DT * np.arange(STEPS + 1)
    h, dh = np.zeros((len(t), 4)), np.zeros((len(t), 4))
    h[t >= 0.05, 0] = h[t >= 0.05, 2] = 5e-3
    w = 2 * np.pi * 7.0
    h[:, 1], dh[:, 1] = 2e-3 * np.sin(w * t), 2e-3 * w * np.cos(w * t)
    return np.hstack([h, dh])


def host_run(exe: Path, fmu: HostFmu, work: Path, tag: str, folder: str, qemu: bool,
             **kw) -> np.ndarray:
    """One run of the host on the binary in `folder`'s platform directory; the aarch64 host
    under qemu-aarch64. Exit 0, nothing logged at Warning or Error."""
    csv = work / f"{tag}.csv"
    args = fmu.args(csv=csv, platform=folder, **kw)
    r = run_host(exe, args, qemu=qemu)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Error" not in r.stderr and "Warning" not in r.stderr, r.stderr[-3000:]
    return read_csv(csv)[1]


def recipe_folder(fmu: HostFmu, work: Path) -> HostFmu:
    """docs/native_fmu.md's recipe for FMI 2 importers that read only linux64 on aarch64: the
    unpacked FMU with the aarch64 library copied into binaries/linux64."""
    dest = work / f"{fmu.unzipped.name}_linux64_recipe"
    shutil.copytree(fmu.unzipped, dest)
    lib = f"{fmu.model_identifier}.so"
    shutil.copy(dest / "binaries" / "aarch64-linux" / lib, dest / "binaries" / "linux64" / lib)
    return HostFmu(fmu.fmu, fmu.fmi, fmu.guid, fmu.model_identifier, dest, fmu.vr, fmu.types,
                   fmu.starts)


def plate_params() -> dict[str, float]:
    """Case M5 (general mass asymmetry) with unequal supports, every parameter set."""
    p = lab_plate("M5").as_dict()
    p.update(k2=26000.0, b3=90.0, lx4=0.41, ly2=0.29)
    return {n: p[n] for n in PARAMETER_NAMES}


@pytest.mark.needs_tool("qemu-aarch64")
@pytest.mark.parametrize("version", (2, 3))
def test_aarch64_plate_under_qemu_gives_the_x86_64_numbers(fmus, hosts, work, version):
    """The aarch64 host (qemu-aarch64, Debian's aarch64 glibc) runs the FMU's aarch64-linux
    library, three times: every output at every step equals the x86_64 library's in the x86_64
    host bit for bit (and that one simulate_exact to 1e-12 of the peak). FMI 2 also through the
    docs' linux64 recipe, loaded from binaries/linux64 as fmpy's FMI 2 loader does there."""
    fmu = HostFmu.read(fmus[fmu_file("plate", version)], work / f"plate{version}")
    u = plate_inputs()
    kw = dict(dt=DT, steps=STEPS, params=plate_params(), inputs=INPUT_NAMES,
              outputs=OUTPUT_NAMES, bool_outputs=["liftoff"],
              input_file=write_inputs(work / f"plate{version}_in.txt", u))
    x86 = host_run(hosts["linux"], fmu, work, f"plate{version}_x86", "linux", False, **kw)
    ref = simulate_exact(PlateParams(**plate_params()), u[:, :4], u[:, 4:], dt=DT).y
    err = peak_relative_errors(x86[:, 1:1 + len(OUTPUT_NAMES)], ref, LEVER)
    assert max(err.values()) <= 1e-12, err
    runs = [(fmu, "aarch64-linux")] * 3
    if version == 2:
        recipe = recipe_folder(fmu, work)
        assert fmu.binary("linux").read_bytes() != recipe.binary("linux").read_bytes()
        runs.append((recipe, "linux"))
    for i, (f, folder) in enumerate(runs):
        arm = host_run(hosts["aarch64-linux"], f, work, f"plate{version}_arm{i}", folder, True, **kw)
        assert arm.shape == x86.shape == (STEPS + 1, 2 + len(OUTPUT_NAMES))
        assert np.array_equal(arm, x86), (i, folder, np.abs(arm - x86).max())


#: the random tracks cost ~0.2 ms a step natively, ten times that emulated: a coarser grid
GRID = {"iso8608": (0.05, 200), "rail": (0.05, 200)}


@pytest.mark.needs_tool("qemu-aarch64")
@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("model", [m for m in DEFAULT_MODELS if m.startswith("source_")])
def test_aarch64_sources_under_qemu_give_the_x86_64_numbers(fmus, hosts, work, model, version):
    """Each source FMU at its default parameters (the csv one reading its table from the FMU's
    resources): the aarch64 library under qemu gives the x86_64 library's h and dh bit for bit
    (the x86_64 library is held to the Python profiles by tests/test_native_source_hosts.py)."""
    dt, steps = GRID.get(model.removeprefix("source_"), (1e-3, 2000))
    fmu = HostFmu.read(fmus[fmu_file(model, version)], work / f"{model}{version}")
    outs = [v.name for v in OUTPUT_VARIABLES]
    kw = dict(dt=dt, steps=steps, outputs=outs)
    x86 = host_run(hosts["linux"], fmu, work, f"{model}{version}_x86", "linux", False, **kw)
    arm = host_run(hosts["aarch64-linux"], fmu, work, f"{model}{version}_arm", "aarch64-linux",
                   True, **kw)
    assert np.abs(x86[:, 1:5]).max() > 0, "the run must excite: a zero run would prove nothing"
    assert arm.shape == x86.shape == (steps + 1, 1 + len(outs))
    # the same C for two ABIs, no fused multiply-add (-ffp-contract=off), glibc's libm on both
    assert np.array_equal(arm, x86), dict(zip(outs, np.abs(arm - x86).max(axis=0)[1:]))
