#!/usr/bin/env python3
"""The two quick-start commands, on a fresh machine with only Python and the package registries.

    python3 tasks.py main   # build the FMUs and SSPs, run the paper's scenarios, plots + table
    python3 tasks.py test   # the test suite (what CI runs); further arguments go to pytest

Each first makes .venv/ and installs the project with all extras into it (again only when
pyproject.toml changed), then runs inside it. `test` also gets the system tools the suite uses
(SYSTEM_TOOLS): on Debian/Ubuntu as root it installs the missing ones with apt-get, elsewhere
it says which are missing and pytest skips the tests that need them (a one-line reason each;
with CI=true or PLATE3DOF_REQUIRE_TOOLS=1, as .ci/run sets, those tests fail instead).
Standard library only: tests/support/tools.py reads SYSTEM_TOOLS from here.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import threading
import time
import tomllib
import venv
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent
_START = time.monotonic()
VENV = ROOT / ".venv"
PY = VENV / ("Scripts/python.exe" if sys.platform == "win32" else "bin/python")


@dataclass(frozen=True)
class SystemTool:
    """A program (or library) some tests run. Found when one of `commands` is on PATH (or is
    an existing absolute path) and every file of `files` exists (no commands: a library, found
    by its files alone); `debian` installs it."""

    commands: tuple[str, ...]
    debian: tuple[str, ...]
    files: tuple[str, ...] = ()
    why: str = ""


def _multiarch_lib(name: str) -> str:
    """Debian's path of a shared library of this machine's architecture."""
    import platform

    arch = {"x86_64": "x86_64", "amd64": "x86_64", "aarch64": "aarch64", "arm64": "aarch64"}.get(
        platform.machine().lower(), platform.machine().lower())
    return f"/usr/lib/{arch}-linux-gnu/{name}"


#: every system tool the test suite uses: name (as in @pytest.mark.needs_tool("...")) -> tool
SYSTEM_TOOLS: dict[str, SystemTool] = {
    # Debian's wine64 installs /usr/lib/wine/wine64; the `wine` package adds the commands
    "wine": SystemTool(("wine64", "wine", "/usr/lib/wine/wine64",
                        "/usr/lib/x86_64-linux-gnu/wine/wine64"), ("wine64",),
                       why="runs the win64 FMU binaries in the C test host"),
    "gcc": SystemTool(("gcc",), ("gcc", "libc6-dev"), files=("/usr/include/stdio.h",),
                      why="sanitizer builds (ASan, UBSan) and the system-compiler checks"),
    "qemu-aarch64": SystemTool(("qemu-aarch64", "qemu-aarch64-static"),
                               ("qemu-user", "libc6-arm64-cross"),
                               files=("/usr/aarch64-linux-gnu/lib/ld-linux-aarch64.so.1",),
                               why="runs the aarch64 Linux FMU binaries"),
    "valgrind": SystemTool(("valgrind",), ("valgrind",), why="memory and instruction checks"),
    "gdb": SystemTool(("gdb",), ("gdb",), why="the pythonfmu FMUs' exit check (breakpoints)"),
    # a library, not a program: found by its file (no command)
    "libtbb12": SystemTool((), ("libtbb12",), files=(_multiarch_lib("libtbb.so.12"),),
                           why="oneTBB, which ecos (ecospy's libecos) links against"),
}

def say(message: str) -> None:
    """One line on the console, with the seconds since the command started (where the time goes)."""
    print(f"tasks [{time.monotonic() - _START:.0f} s]: {message}", flush=True)


#: a comma-separated list of tool names treated as missing (to try the suite without them)
HIDE_ENV = "PLATE3DOF_HIDE_TOOLS"


def find_tool(name: str) -> str | None:
    """The program of a system tool (a path), or None when it is missing (or hidden)."""
    tool = SYSTEM_TOOLS[name]
    if name in {n.strip() for n in os.environ.get(HIDE_ENV, "").split(",")}:
        return None
    if not all(Path(f).exists() for f in tool.files):
        return None
    if not tool.commands:   # a library: its files are the tool
        return tool.files[0]
    for cmd in tool.commands:
        if os.path.isabs(cmd):
            if os.access(cmd, os.X_OK):
                return cmd
        elif shutil.which(cmd):
            return shutil.which(cmd)
    return None


def missing_tools() -> list[str]:
    return [name for name in SYSTEM_TOOLS if find_tool(name) is None]


def ensure_tools() -> list[str]:
    """Install the missing system tools where this command can (Debian/Ubuntu as root, with
    apt-get); returns the names still missing."""
    missing = missing_tools()
    if not missing:
        return []
    hidden = set(os.environ.get(HIDE_ENV, "").split(","))
    wanted = [n for n in missing if n not in hidden]
    can_apt = (sys.platform.startswith("linux") and shutil.which("apt-get") is not None
               and hasattr(os, "geteuid") and os.geteuid() == 0)
    if wanted and can_apt:
        pkgs = [p for n in wanted for p in SYSTEM_TOOLS[n].debian]
        say(f"installing system tools {', '.join(wanted)}: apt-get install {' '.join(pkgs)}")
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        ok = subprocess.run(["apt-get", "update", "-qq"], env=env).returncode == 0
        ok = ok and subprocess.run(["apt-get", "install", "-y", "-qq", *pkgs], env=env,
                                   stdout=subprocess.DEVNULL).returncode == 0
        if not ok:
            say("apt-get failed; running the tests anyway")
        missing = missing_tools()
    for name in missing:
        t = SYSTEM_TOOLS[name]
        say(f"system tool {name} missing (Debian/Ubuntu: apt-get install {' '.join(t.debian)}): "
            "the tests that need it will be skipped")
    return missing


# The main job: build every FMU and SSP, then the paper's matrix (library, then through the
# SSP), the travelling wedge and ISO road example, the railway wagon through its SSP, and the
# ride-comfort analysis of the wagon and the lab plate (frequency domain), and lift-off.
MAIN_JOB = (
    ["build_fmu.py"],
    ["examples/paper_matrix.py"],
    ["examples/paper_matrix_ssp.py"],
    ["examples/road_and_wedge.py"],
    ["examples/railway_wagon.py"],
    ["examples/ride_wagon.py"],
    ["examples/liftoff.py"],
)


def ensure_env() -> subprocess.Popen | None:
    """Make .venv and install the project into it (again only when pyproject.toml changed).
    On a fresh install the C compiler (ziglang) comes first, alone, and zig then builds its C
    runtimes for the five targets in the background (toolchain.py run as a script: it needs
    only the standard library), on one core, while pip installs the rest on the other: a cold
    Windows MinGW alone is about 70 CPU-s. A build that asks for a runtime still being built
    waits on zig's cache lock and takes it (measured: 0.3 CPU-s for the second of two
    concurrent cold builds), so the tests and the main job both gain. Returns that background
    process, or None."""
    stamp = VENV / ".plate3dof-installed"
    want = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if stamp.exists() and stamp.read_text() == want and PY.exists():
        return None
    if not PY.exists():
        say("creating .venv")
        venv.EnvBuilder(with_pip=True).create(VENV)
    pip = [str(PY), "-m", "pip", "install", "-q", "--disable-pip-version-check"]
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    background = None
    if subprocess.run([*pip, *project["optional-dependencies"]["native"]]).returncode == 0:
        say("warming zig's cache for the five targets in the background (build/warm-compiler.log)")
        log = ROOT / "build" / "warm-compiler.log"
        log.parent.mkdir(exist_ok=True)
        background = subprocess.Popen(
            [str(PY), str(ROOT / "src" / "plate3dof" / "fmu_build" / "toolchain.py")],
            env=tool_env(), cwd=ROOT, stdout=log.open("w"), stderr=subprocess.STDOUT)
    say("installing plate3dof[all] into .venv")
    subprocess.run([*pip, "-e", f"{ROOT}[all]"], check=True)
    stamp.write_text(want)
    return background


def tool_env() -> dict[str, str]:
    """Caches inside the project's ignored build/, kept across runs: zig's (five targets from
    cold cost minutes) and one wine prefix for every test that runs wine."""
    env = dict(os.environ)
    env.setdefault("ZIG_GLOBAL_CACHE_DIR", str(ROOT / "build" / "zig-cache"))
    env.setdefault("ZIG_LOCAL_CACHE_DIR", str(ROOT / "build" / "zig-cache"))
    env.setdefault("WINEPREFIX", str(ROOT / "build" / "wine"))
    env.setdefault("WINEDEBUG", "-all")
    return env


def run(*args: str) -> int:
    return subprocess.run([str(PY), *args], cwd=ROOT, env=tool_env()).returncode


#: the test command's pytest options (before the caller's, which may override them): one
#: worker per core (pytest-xdist), each test file on one worker (its module fixtures are built
#: once, its tests keep their order), the 20 slowest tests listed at the end
PYTEST_DEFAULTS = ("-n", str(max(1, min(os.cpu_count() or 1, 8))), "--dist", "loadfile",
                   "--durations=20")


def test(args: list[str]) -> int:
    say("pytest " + " ".join((*PYTEST_DEFAULTS, *args)))
    rc = run("-m", "pytest", *PYTEST_DEFAULTS, *args)
    if rc == 5:   # pytest: no test was collected; never a pass
        say("pytest collected no tests")
    return rc


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("main", "test"):
        print(__doc__)
        return 2
    # the test command's system tools (apt-get: 29 s on a fresh machine) beside pip's install
    tools = threading.Thread(target=ensure_tools) if argv[0] == "test" else None
    if tools:
        tools.start()
    warm = ensure_env()
    try:
        if tools:
            tools.join()
            return test(argv[1:])
        for step in MAIN_JOB:
            say(" ".join(step))
            rc = run(*step)
            if rc:
                return rc
        say("main job done; results in out/ (tables: */results.md, plots: */*.png)")
        return 0
    finally:
        if warm is not None and warm.wait() != 0:   # long done by now; its failure is not ours
            say("the compiler warm-up failed (build/warm-compiler.log)")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
