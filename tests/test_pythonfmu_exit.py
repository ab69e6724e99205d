"""A plain fmpy script that ran the pythonfmu FMUs exits cleanly (issue 34 item 13).

The defect (plate3dof.fmu_build.pythonfmu_exit, docs/fmus.md): pythonfmu's binary released its
interpreter state twice at process exit, the second time (`finalizePythonInterpreter`, called
from the fini array by `_dl_fini`) inside the block the C++ static destructor had just freed,
and now and then the heap corruption aborted the process (`corrupted double-linked list`). The
FMUs' Linux binary no longer has that fini-array entry. Checked three ways, none through the
project's own exit helper (plate3dof.cosim.teardown; tests/plain_fmpy_exit.py never imports
plate3dof): binutils' readelf on the binary, gdb on a plain fmpy script (the release is never
entered from the exit's `_dl_fini`: before the fix it was, every run), and child processes of
that script, none of which may abort (benchmarks/plain_fmpy_exit.py: 200 of them).
"""
from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from plain_fmpy_exit import SCRIPT, child_env, exit_counts  # noqa: E402

DESTRUCTOR = "_ZN12_GLOBAL__N_115onLibraryUnloadEv"


@pytest.fixture(scope="module")
def fmus(pythonfmu_plate_and_source) -> tuple[str, str]:
    return pythonfmu_plate_and_source


def _readelf(*args: str) -> str:
    return subprocess.run(["readelf", "-W", *args], capture_output=True, text=True,
                          check=True).stdout


def fini_array_targets(so: Path) -> list[str]:
    """The functions the loader calls from the binary's fini array, read by binutils' readelf
    (not by the code under test): DT_FINI_ARRAY and its size, the R_X86_64_RELATIVE
    relocations that fill its slots, the symbol at each target address."""
    dyn = _readelf("-d", str(so))
    start = int(re.search(r"\(FINI_ARRAY\)\s+(0x[0-9a-f]+)", dyn).group(1), 16)
    size = int(re.search(r"\(FINI_ARRAYSZ\)\s+(\d+)", dyn).group(1))
    relocs = {int(m.group(1), 16): int(m.group(2), 16) for m in re.finditer(
        r"^([0-9a-f]+)\s+[0-9a-f]+\s+R_X86_64_RELATIVE\s+([0-9a-f]+)", _readelf("-r", str(so)), re.M)}
    symbols: dict[int, str] = {}
    for m in re.finditer(r"^\s*\d+:\s+([0-9a-f]+)\s+\d+\s+FUNC\s+\S+\s+\S+\s+\S+\s+(\S+)",
                         _readelf("-s", str(so)), re.M):
        symbols.setdefault(int(m.group(1), 16), m.group(2))
    return [symbols.get(relocs[slot], hex(relocs[slot])) for slot in range(start, start + size, 8)]


def _linux_binary(fmu: str, where: Path) -> Path:
    with zipfile.ZipFile(fmu) as zf:
        (name,) = [n for n in zf.namelist() if n.startswith("binaries/linux64/")]
        out = where / Path(name).name
        out.write_bytes(zf.read(name))
    return out


def test_the_fmus_linux_binary_releases_pythonfmus_state_only_once(fmus, tmp_path):
    from importlib import metadata

    upstream = Path(metadata.distribution("pythonfmu").locate_file("pythonfmu")) / \
        "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
    # the installed pythonfmu binary has the second release: the premise of the fix
    assert fini_array_targets(upstream) == ["__do_global_dtors_aux", DESTRUCTOR]
    for fmu in fmus:
        so = _linux_binary(fmu, tmp_path)
        assert fini_array_targets(so) == ["__do_global_dtors_aux"], fmu
        # and nothing else of the binary changed: one byte, the fini array's size (16 -> 8)
        a, b = upstream.read_bytes(), so.read_bytes()
        assert len(a) == len(b) and sum(x != y for x, y in zip(a, b)) == 1


GDB = """set pagination off
set breakpoint pending on
set debuginfod enabled off
break finalizePythonInterpreter
commands
bt 4
continue
end
run
"""


@pytest.mark.needs_tool("gdb")
def test_a_plain_fmpy_script_never_releases_the_state_from_the_exit_fini_arrays(fmus, tmp_path):
    """gdb on the plain script (the source FMU, then the plate, as a user would): pythonfmu's
    release is never entered from `_dl_fini`, where, after exit()'s static destructors freed
    the state, it decremented a count in freed memory (valgrind: "Invalid read of size 4 at
    finalizePythonInterpreter ... 8 bytes inside a block of size 128 free'd")."""
    cmds = tmp_path / "gdb.txt"
    cmds.write_text(GDB)
    r = subprocess.run(["gdb", "-q", "-batch", "-x", str(cmds), "--args", sys.executable,
                        str(SCRIPT), fmus[0], fmus[1]], capture_output=True, text=True,
                       env=child_env(), cwd=tmp_path, timeout=600)
    assert re.search(r"^0\.000\d+", r.stdout, re.M), r.stdout[-2000:] + r.stderr[-2000:]
    assert "exited normally" in r.stdout, r.stdout[-2000:]
    hits = r.stdout.split("hit Breakpoint")[1:]
    assert not [h for h in hits if "_dl_fini" in h], hits


#: child runs in the suite (about 1.2 CPU-s each); the 200-run is benchmarks/plain_fmpy_exit.py
RUNS = 30


def test_plain_fmpy_scripts_exit_cleanly(fmus):
    """30 fresh interpreters, 2 at a time, each running the source FMU and the plate FMU with
    fmpy's FMU2Slave and nothing of plate3dof: every one exits 0 with the plate's result."""
    counts = exit_counts(fmus[0], runs=RUNS, jobs=2, source=fmus[1])
    assert counts["outcomes"] == {"exit 0": RUNS}, (counts["outcomes"], counts["stderr"])
    assert len(counts["values"]) == 1 and 1e-5 < float(counts["values"][0]) < 1e-2
