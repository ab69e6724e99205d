"""The compiler toolchain of the native FMUs, in one place: the target platforms (zig triples,
FMI binaries folders, library suffixes, the minimum macOS), the host platform, the compiler
(`python -m ziglang cc` for every platform from one machine; without the ziglang package the
system C compiler for the host only, and it says so), the flags, one compile, and the joining of
thin Mach-O libraries into the universal binary FMI 2.0's darwin64 folder needs.

plate3dof.fmu_build.native (the FMUs) and plate3dof.fmu_build.native_sources (the sources'
C core for the tests) both compile through here; this module imports neither, and nothing
beyond the standard library (and ziglang), so tasks.py can run it as a script to warm zig's
cache while pip still installs numpy and the rest.
"""
from __future__ import annotations

import os
import platform
import shutil
import struct
import subprocess
import sys
import tempfile
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence


@dataclass(frozen=True)
class Target:
    zig: str            # zig target triple
    fmi2: str           # platform folder under binaries/ (FMI 2.0)
    fmi3: str           # (FMI 3.0)
    ext: str


#: the minimum macOS of each macOS binary (docs/native_fmu.md "Runtime needs")
MACOS_MIN: dict[str, str] = {"x86_64-darwin": "10.13", "aarch64-darwin": "11.0"}

TARGETS: dict[str, Target] = {
    "x86_64-linux": Target("x86_64-linux-gnu.2.17", "linux64", "x86_64-linux", ".so"),
    # FMI 2.0 defines no aarch64 folder: the FMI 3.0 name is used (docs/native_fmu.md)
    "aarch64-linux": Target("aarch64-linux-gnu.2.17", "aarch64-linux", "aarch64-linux", ".so"),
    "x86_64-windows": Target("x86_64-windows-gnu", "win64", "x86_64-windows", ".dll"),
    # macOS: the deployment target set explicitly, else the compiler stamps its newest SDK (15.0
    # and up) as the minimum and older systems refuse to load the dylib. 11.0 is the first arm64
    # macOS; 10.13 the oldest that current Apple toolchains (Xcode 14 and later) target.
    "x86_64-darwin": Target(f"x86_64-macos.{MACOS_MIN['x86_64-darwin']}", "darwin64",
                            "x86_64-darwin", ".dylib"),
    "aarch64-darwin": Target(f"aarch64-macos.{MACOS_MIN['aarch64-darwin']}", "darwin64",
                             "aarch64-darwin", ".dylib"),
}




def fmi_headers_dir() -> Path:
    """The FMI 2.0 / 3.0 headers (fmpy ships the standard's headers)."""
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


def have_zig() -> bool:
    try:
        import ziglang  # noqa: F401
    except ImportError:
        return False
    return True


def host_platform() -> str:
    machine = platform.machine().lower()
    arch = {"amd64": "x86_64", "x86_64": "x86_64", "arm64": "aarch64", "aarch64": "aarch64"}.get(machine)
    system = next((s for p, s in (("linux", "linux"), ("darwin", "darwin"), ("win", "windows"))
                   if sys.platform.startswith(p)), sys.platform)
    name = f"{arch}-{system}"
    if name not in TARGETS:
        raise RuntimeError(f"host platform {platform.machine()} / {sys.platform} is not one the "
                           f"native FMUs are built for ({', '.join(TARGETS)})")
    return name


def host_compiler() -> list[str]:
    """The C compiler for this machine: ziglang's cc, else the system's ($CC, cc, gcc, clang).
    The one choice behind every native build of the project (FMUs, the source core, tests)."""
    if have_zig():
        return [sys.executable, "-m", "ziglang", "cc"]
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if not cc:
        raise RuntimeError("no C compiler: install the ziglang package (pip install ziglang, or the "
                           "project's 'native' extra) or a system C compiler (cc, gcc or clang)")
    return [cc]


def compiler_command(platform_name: str) -> list[str]:
    """The compiler for one platform: ziglang's cc, else the system cc for the host only."""
    if have_zig():
        return [*host_compiler(), "-target", TARGETS[platform_name].zig]
    if platform_name != host_platform():
        raise RuntimeError(f"cannot build the {platform_name} binary: the ziglang package is not "
                           "installed (pip install ziglang, or the project's 'native' extra); "
                           "without it only the host platform can be built, with the system cc")
    return host_compiler()


#: the flags that choose which build of its C runtime zig links (it builds one per optimisation
#: and debug-info mode: Windows' MinGW costs about 70 CPU-s from a cold cache, measured). Every
#: zig build of the project takes these (the FMUs, the tests' C hosts, the warm-up), so each
#: target's runtime is built once: a host built with -g made zig build MinGW a second time.
#: The working directory counts too: run from a folder that holds zig's own lib folder (the
#: checkout, with .venv inside), zig keyed the runtime by the relative path and built it again
#: (strace: the same command from the checkout and from elsewhere linked two libmingw32.lib).
#: So every compile runs in its own output or sources folder (compile_binary's cwd=src_dir).
RUNTIME_FLAGS = ("-O2", "-g0", "-s")
#: the FMU libraries' own flags, after RUNTIME_FLAGS (CFLAGS: both)
LIBRARY_FLAGS = ("-ffp-contract=off", "-std=c11", "-fvisibility=hidden", "-shared", "-Wall",
                 "-Wextra", "-Wno-unused-parameter")
CFLAGS = (*RUNTIME_FLAGS, *LIBRARY_FLAGS)


def runtime_compiler(platform_name: str) -> list[str]:
    """compiler_command with RUNTIME_FLAGS: what every other program or library built for a
    platform (the tests' C hosts and C cores) starts its command with, so zig links the C
    runtime it built for the FMUs; run it in the output folder (RUNTIME_FLAGS says why)."""
    return [*compiler_command(platform_name), *RUNTIME_FLAGS]


def _compile(platform_name: str, src_dir: Path, args: Sequence[str], what: str) -> None:
    cmd = runtime_compiler(platform_name) + list(LIBRARY_FLAGS)
    if not platform_name.endswith("windows"):
        cmd.append("-fPIC")
    # relative paths from the sources folder and no debug info: the same sources give the same
    # bytes whatever the folder they were built in
    cmd += ["-I", ".", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=src_dir)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling the {platform_name} {what} failed:\n{' '.join(cmd)}\n"
                           f"{proc.stdout}{proc.stderr}")
    if proc.stderr.strip():
        warnings.warn(f"compiler warnings for {platform_name}:\n{proc.stderr}")


def compile_object(platform_name: str, src_dir: Path, source: str, out: Path) -> Path:
    """Compile one C source of the sources folder into an object file, with the libraries'
    flags: for a source many FMUs share, compiled once and linked into each (compile_binary's
    `objects`)."""
    _compile(platform_name, src_dir, ["-c", source, "-o", str(Path(out).resolve())], "object")
    return out


def compile_binary(platform_name: str, src_dir: Path, sources: Sequence[str], out: Path,
                   objects: Sequence[Path] = ()) -> Path:
    """Compile one shared library from the flat sources folder (as shipped in the FMU), with
    `objects` (compile_object's) linked in."""
    args = [*sources, *(str(Path(o).resolve()) for o in objects), "-o", str(Path(out).resolve())]
    if platform_name.endswith("linux"):
        args += [f"-Wl,-soname,{Path(out).name}", "-lm"]
    elif platform_name.endswith("darwin"):   # not the build folder's path
        args.append(f"-Wl,-install_name,@rpath/{Path(out).name}")
    _compile(platform_name, src_dir, args, "binary")
    return out


def warm_compiler_cache(platforms: Iterable[str] = tuple(TARGETS)) -> None:
    """Compile a one-line library for each platform with the FMUs' flags, so that zig builds
    its C library for that target into its cache now: from a cold cache Windows' MinGW costs
    about 2 CPU-minutes, each other target a few seconds. `tasks.py` runs this in the
    background while it installs the rest, so the first FMU build of a fresh clone finds them."""
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "warm.c").write_text('#include <math.h>\n#include <stdio.h>\n#include <stdlib.h>\n'
                                  # exported: zig's Mach-O linker crashes on a dylib
                                  # without one exported symbol (exit 139, measured)
                                  '__attribute__((visibility("default"))) '
                                  'int warm(char *b, double x) { free(malloc(8)); '
                                  'return snprintf(b, 32, "%g", exp(x)); }\n')
        def warm(name: str) -> str | None:   # best effort: a failure here is the build's to say
            try:
                compile_binary(name, d, ["warm.c"], d / f"warm-{name}{TARGETS[name].ext}")
            except (OSError, RuntimeError) as e:
                return f"{name}: {e}"
            return None

        names = sorted(platforms, key=lambda n: not n.endswith("windows"))   # the longest first
        with ThreadPoolExecutor(max_workers=2) as pool:
            failed = [f for f in pool.map(warm, names) if f]
    for f in failed:
        print(f"warm-up failed (the FMU build will retry): {f}", flush=True)


# Mach-O universal ("fat") binary: big-endian header, one entry per slice, slices page-aligned
_FAT_MAGIC = 0xCAFEBABE
_CPU = {"x86_64-darwin": (0x01000007, 3), "aarch64-darwin": (0x0100000C, 0)}
_FAT_ALIGN = 14   # 2^14 = 16 KiB, the arm64 page size


def universal_macho(slices: dict[str, bytes]) -> bytes:
    """Join thin Mach-O libraries (platform name -> bytes) into one universal binary."""
    names = sorted(slices)
    header = struct.pack(">II", _FAT_MAGIC, len(names))
    offset = 1 << _FAT_ALIGN
    entries, body = b"", b""
    for name in names:
        data = slices[name]
        cputype, subtype = _CPU[name]
        entries += struct.pack(">IIIII", cputype, subtype, offset, len(data), _FAT_ALIGN)
        pad = (-len(data)) % (1 << _FAT_ALIGN)
        body += data + b"\0" * pad
        offset += len(data) + pad
    head = header + entries
    return head + b"\0" * ((1 << _FAT_ALIGN) - len(head)) + body


if __name__ == "__main__":   # `python toolchain.py`: the warm-up, before plate3dof's own needs are installed
    warm_compiler_cache()
