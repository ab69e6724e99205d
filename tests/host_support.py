"""The project's C test host (tests/c_host/fmi2_host.c) from Python: build it, and build its
command line from an FMU's modelDescription read with fmpy (the C side parses no XML).

Used by tests/test_native_host.py, benchmarks/run.py and benchmarks/exit_crash.py.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HOST_C = ROOT / "tests" / "c_host" / "fmi2_host.c"

#: the FMI platform folder of each binary format the host can run here: (FMI 2, FMI 3)
PLATFORM_DIRS = {"linux": ("linux64", "x86_64-linux"), "windows": ("win64", "x86_64-windows"),
                 "aarch64-linux": ("aarch64-linux", "aarch64-linux")}


def fmi_headers() -> Path:
    """FMI 2/3 headers shipped with fmpy (fmi2FunctionTypes.h, fmi3FunctionTypes.h)."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def target_cc(platform_name: str) -> list[str]:
    """The FMUs' compiler for one platform with their runtime flags (plate3dof.fmu_build.
    toolchain.runtime_compiler): the host is built by the command the FMUs are built by, so zig
    links the C runtime it built for them (a host with -g made it build MinGW again, 80 CPU-s)."""
    from plate3dof.fmu_build.toolchain import runtime_compiler

    return runtime_compiler(platform_name)


def build_host(out_dir: Path, target: str = "linux", *, sanitize: bool = False,
               extra_sources: Sequence[Path] = (), include: Sequence[Path] = (),
               defines: Sequence[str] = ()) -> Path:
    """Compile the host. target "linux" (ziglang, x86_64-linux-gnu.2.17 like the FMUs),
    "windows" (ziglang, x86_64-windows-gnu, to run under wine) or "gcc" (the system gcc; with
    sanitize=True AddressSanitizer + UndefinedBehaviorSanitizer, and extra_sources compiled
    into the same program, e.g. an FMU's C sources)."""
    out_dir = Path(out_dir).resolve()   # absolute: the compiler runs in out_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    extra_sources = [Path(p).resolve() for p in extra_sources]
    inc = [f"-I{fmi_headers()}", *(f"-I{Path(p).resolve()}" for p in include),
           *(f"-D{d}" for d in defines)]
    common = ["-std=c11", "-Wall", *inc]
    if target == "linux":
        exe = out_dir / ("fmi2_host_asan" if sanitize else "fmi2_host")
        cmd = [*target_cc("x86_64-linux"), *common, str(HOST_C),
               *map(str, extra_sources), "-o", str(exe), "-ldl", "-lm"]
    elif target == "aarch64-linux":   # run under qemu-aarch64 (run_host(..., qemu=True))
        exe = out_dir / "fmi2_host_aarch64"
        cmd = [*target_cc("aarch64-linux"), *common, str(HOST_C),
               *map(str, extra_sources), "-o", str(exe), "-ldl", "-lm"]
    elif target == "windows":
        exe = out_dir / "fmi2_host.exe"
        cmd = [*target_cc("x86_64-windows"), *common, str(HOST_C),
               *map(str, extra_sources), "-o", str(exe)]
    elif target == "gcc":
        exe = out_dir / ("fmi2_host_gcc_asan" if sanitize else "fmi2_host_gcc")
        san = ["-fsanitize=address,undefined", "-fno-omit-frame-pointer",
               "-fno-sanitize-recover=all"] if sanitize else []
        # gcc (sanitizers) keeps its symbols for the reports
        cmd = ["gcc", "-O2", "-g", *common, *san, str(HOST_C), *map(str, extra_sources), "-o", str(exe),
               "-ldl", "-lm"]
    else:
        raise ValueError(f"target = {target!r} breaks the rule: one of 'linux', 'aarch64-linux', "
                         "'windows', 'gcc'")
    # in out_dir, not the checkout: see toolchain.RUNTIME_FLAGS on the working directory
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=out_dir)
    if r.returncode != 0:
        raise RuntimeError(f"building the C test host failed ({' '.join(cmd)}):\n{r.stderr}")
    return exe


@lru_cache(maxsize=None)
def _extracted(fmu: str, into: str) -> Path:
    dest = Path(into) / Path(fmu).stem
    if dest.exists():
        shutil.rmtree(dest)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest


def _windows_path(p: Path) -> str:
    """The path as a Windows program under wine sees it (wine maps / to drive Z:)."""
    return "Z:" + str(p).replace("/", "\\")


@dataclass
class HostFmu:
    """What the host needs to know about one FMU, read from its modelDescription with fmpy."""

    fmu: Path
    fmi: int                         # 2 or 3
    guid: str
    model_identifier: str
    unzipped: Path
    vr: dict[str, int] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)
    starts: dict[str, str] = field(default_factory=dict)

    @classmethod
    def read(cls, fmu: Path | str, unzip_dir: Path | str) -> "HostFmu":
        from fmpy import read_model_description

        md = read_model_description(str(fmu))
        fmi = 3 if md.fmiVersion.startswith("3") else 2
        return cls(Path(fmu), fmi, md.guid, md.coSimulation.modelIdentifier,
                   _extracted(str(fmu), str(unzip_dir)),
                   {v.name: v.valueReference for v in md.modelVariables},
                   {v.name: v.type for v in md.modelVariables},
                   {v.name: v.start for v in md.modelVariables})

    def binary(self, platform: str = "linux") -> Path:
        folder = PLATFORM_DIRS[platform][self.fmi - 2]
        ext = {"linux": ".so", "aarch64-linux": ".so", "windows": ".dll"}[platform]
        return self.unzipped / "binaries" / folder / (self.model_identifier + ext)

    def resources(self, platform: str = "linux") -> str:
        """FMI 2: the resources folder as a file URI; FMI 3: as a path ending in a separator."""
        res = self.unzipped / "resources"
        if platform == "windows":
            w = _windows_path(res)
            return w + "\\" if self.fmi == 3 else "file:///" + w.replace("\\", "/")
        return str(res) + "/" if self.fmi == 3 else res.as_uri()

    def args(self, *, dt: float, steps: int,
             params: Mapping[str, float | bool | int | str] | None = None,
             inputs: Sequence[str] = (), outputs: Sequence[str] = (),
             bool_outputs: Sequence[str] = (), t0: float = 0.0,
             heaviside: Sequence[float] | None = None, input_file: Path | None = None,
             csv: Path | None = None, platform: str = "linux", logging: bool = True,
             extra: Sequence[str] = ()) -> list[str]:
        """The host's arguments (without the program) for a run of this FMU."""
        def path(p: Path) -> str:
            return _windows_path(Path(p)) if platform == "windows" else str(p)

        a = ["--fmi", str(self.fmi), "--lib", path(self.binary(platform)), "--guid", self.guid,
             "--resources", self.resources(platform), "--dt", repr(float(dt)),
             "--steps", str(int(steps)), "--t0", repr(float(t0))]
        for name, value in (params or {}).items():
            kind = self.types[name]
            if kind == "Boolean":
                a += ["--bool", f"{self.vr[name]}={'true' if value else 'false'}"]
            elif kind in ("Integer", "Int32"):
                a += ["--int", f"{self.vr[name]}={int(value)}"]
            elif kind == "String":
                a += ["--str", f"{self.vr[name]}={value}"]
            else:
                a += ["--real", f"{self.vr[name]}={float(value)!r}"]
        for opt, names in (("--in", inputs), ("--out", outputs), ("--bout", bool_outputs)):
            if names:
                a += [opt, ",".join(str(self.vr[n]) for n in names)]
        if heaviside is not None:
            a += ["--heaviside", ",".join(repr(float(v)) for v in heaviside)]
        if input_file is not None:
            a += ["--input-file", path(input_file)]
        if csv is not None:
            a += ["--csv", path(csv)]
        if logging:
            a.append("--logging")
        return a + list(extra)


def write_inputs(path: Path, u: np.ndarray) -> Path:
    """Input rows for the host (one row per communication point), exact (%.17g)."""
    np.savetxt(path, np.asarray(u, dtype=float), fmt="%.17g")
    return path


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """The host's CSV: header (value references) and the numbers, exactly as written."""
    lines = Path(path).read_text().splitlines()
    header = lines[0].split(",")
    data = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    return header, data


def pythonfmu_env(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment a non-Python host needs for a pythonfmu FMU on Linux (README "The
    importer's environment"): libpython preloaded, PYTHONHOME, and the packages on PYTHONPATH."""
    env = dict(os.environ if base is None else base)
    libdir = Path(sysconfig.get_config_var("LIBDIR"))
    env["LD_PRELOAD"] = str(libdir / sysconfig.get_config_var("INSTSONAME"))
    env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p.endswith("site-packages"))
    return env


def run_host(exe: Path, args: Sequence[str], *, env: Mapping[str, str] | None = None,
             wine: bool = False, qemu: bool = False, timeout: float = 600
             ) -> subprocess.CompletedProcess:
    """Run the host (under wine for a Windows build, under qemu-aarch64 for an aarch64 Linux
    one); no check of the exit status here."""
    if wine:
        cmd = [wine_command(), str(exe), *args]
        env = {**(os.environ if env is None else env), "WINEDEBUG": "-all"}
        keep_wineserver(cmd[0], env)
        # files, not pipes: the services wine starts for its server inherit the program's
        # output and live as long as the server, so reading a pipe to its end waited for them
        with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
            r = subprocess.run(cmd, stdout=out, stderr=err, env=env, timeout=timeout)
            out.seek(0)
            err.seek(0)
            return subprocess.CompletedProcess(cmd, r.returncode, out.read().decode(errors="replace"),
                                               err.read().decode(errors="replace"))
    elif qemu:   # -L: the aarch64 glibc (ld-linux, libc, libm, libdl) of Debian's cross package
        cmd = [qemu_command(), "-L", str(aarch64_sysroot()), str(exe), *args]
    else:
        cmd = [str(exe), *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)


def qemu_command() -> str:
    """Debian's qemu-user installs qemu-aarch64 (user-mode emulation of one aarch64 process)."""
    path = shutil.which("qemu-aarch64") or shutil.which("qemu-aarch64-static")
    if not path:
        raise FileNotFoundError("qemu-aarch64 is not installed (Debian: apt-get install qemu-user "
                                "libc6-arm64-cross)")
    return path


def aarch64_sysroot() -> Path:
    """The aarch64 glibc the emulated host and the FMU load (Debian's libc6-arm64-cross)."""
    root = Path("/usr/aarch64-linux-gnu")
    if not (root / "lib" / "ld-linux-aarch64.so.1").exists():
        raise FileNotFoundError(f"no aarch64 glibc in {root} (Debian: apt-get install "
                                "libc6-arm64-cross)")
    return root


#: seconds the wine server of the tests' prefix stays up after its last program ended
WINESERVER_LINGER = 30


def keep_wineserver(wine: str, env: Mapping[str, str]) -> None:
    """Start the prefix's wine server as a lasting one (`wineserver -p30`), unless one runs.
    Wine's own server quits 3 s after its last program, taking the prefix's services with it,
    and each run of the host started them again: 2.7 s a run against 0.05 s with the server kept
    (measured; run_host reads the output from files, as those services hold it open). Called
    before every wine run: when a server runs, `wineserver -p` says so (exit 2) and changes
    nothing, so the first run of a session starts the lasting one, and it ends by itself
    WINESERVER_LINGER seconds after the tests stop using it."""
    server = Path(wine).with_name("wineserver")
    if not server.exists():
        server = Path(shutil.which("wineserver") or "wineserver")
    try:   # no pipes: the server forks into the background and would hold them open
        subprocess.run([str(server), f"-p{WINESERVER_LINGER}"], env=dict(env), timeout=60,
                       stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired):   # no server program: wine starts its own
        pass


def wine_command() -> str:
    """The wine program (tasks.py SYSTEM_TOOLS["wine"]); a missing one skips the test (fails it
    in CI), as @pytest.mark.needs_tool("wine") does."""
    from support.tools import require_tool

    return require_tool("wine")


#: a sanitizer report ends the run with an error, leaks are checked
SANITIZER_ENV = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0:halt_on_error=1",
                 "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1"}


def sanitized_host(fmu: Path, out: Path, ident: str) -> tuple[Path, Path, dict[str, str]]:
    """The FMU's sources (sanitized_fmu) and the C host, both built by gcc with ASan + UBSan,
    and the environment to run them in: (library, host, environment)."""
    lib = sanitized_fmu(fmu, out, ident)
    return lib, build_host(out, target="gcc", sanitize=True), {**os.environ, **SANITIZER_ENV}


def sanitized_fmu(fmu: Path, out: Path, ident: str) -> Path:
    """The FMU's own sources/ folder compiled with the system gcc, ASan + UBSan, into a .so."""
    src = out / "sources"
    with zipfile.ZipFile(fmu) as z:
        for n in z.namelist():
            if n.startswith("sources/") and not n.endswith("/"):
                (src / Path(n).name).parent.mkdir(parents=True, exist_ok=True)
                (src / Path(n).name).write_bytes(z.read(n))
    sources = sorted(str(p) for p in src.glob("*.c"))
    lib = out / f"{ident}.so"
    cmd = ["gcc", "-std=c11", "-O1", "-g", "-shared", "-fPIC", "-fsanitize=address,undefined",
           "-fno-omit-frame-pointer", "-fno-sanitize-recover=all", "-I", str(src), *sources,
           "-o", str(lib), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"compiling the FMU's sources with the sanitizers failed:\n{r.stderr}")
    return lib
