"""The test command's system tools (tasks.py SYSTEM_TOOLS, tests/support/tools.py): a test that
needs a missing tool is skipped with a one-line reason naming the tool and its Debian package,
and fails instead in CI mode (PLATE3DOF_REQUIRE_TOOLS=1, set by .ci/run). The tool is hidden
with PLATE3DOF_HIDE_TOOLS, so this runs the same whether wine is installed or not."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from support.tools import SYSTEM_TOOLS, find_tool

ROOT = Path(__file__).resolve().parents[1]
WINE_TEST = ("tests/test_native_source_hosts.py::"
             "test_native_source_in_the_c_host_on_linux_and_under_wine[csv-0-2]")


def pytest_run(*args: str, **env: str) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items()
            if k not in ("CI", "PLATE3DOF_REQUIRE_TOOLS", "PLATE3DOF_HIDE_TOOLS")}
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-ra", "-p", "no:cacheprovider",
                           "-p", "no:xdist", *args], cwd=ROOT, capture_output=True, text=True,
                          env={**base, **env}, timeout=600)


def test_the_table_names_debian_packages_for_every_tool():
    assert {"wine", "gcc", "qemu-aarch64", "valgrind"} <= set(SYSTEM_TOOLS)
    assert SYSTEM_TOOLS["wine"].debian == ("wine64",)
    assert SYSTEM_TOOLS["gcc"].debian == ("gcc", "libc6-dev")
    assert SYSTEM_TOOLS["qemu-aarch64"].debian == ("qemu-user", "libc6-arm64-cross")


def test_a_library_tool_is_found_by_its_file(monkeypatch):
    """libtbb12 (ecos's oneTBB) has no command: it is there when its shared library is, and
    hidden like any tool."""
    tool = SYSTEM_TOOLS["libtbb12"]
    assert tool.commands == () and tool.debian == ("libtbb12",)
    assert find_tool("libtbb12") == (tool.files[0] if Path(tool.files[0]).is_file() else None)
    monkeypatch.setenv("PLATE3DOF_HIDE_TOOLS", "libtbb12")
    assert find_tool("libtbb12") is None


def test_a_hidden_tool_is_missing(monkeypatch):
    monkeypatch.setenv("PLATE3DOF_HIDE_TOOLS", "wine,gcc")
    assert find_tool("wine") is None and find_tool("gcc") is None


def test_missing_tool_skips_with_its_reason_and_its_package():
    r = pytest_run(WINE_TEST, PLATE3DOF_HIDE_TOOLS="wine")
    assert r.returncode == 0, r.stdout[-3000:]
    assert "1 skipped" in r.stdout
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("SKIPPED"))
    assert "test_native_source_hosts.py" in line and "needs system tool wine" in line
    assert "apt-get install wine64" in line


def test_missing_tool_fails_in_ci_mode():
    for env in ({"PLATE3DOF_REQUIRE_TOOLS": "1"}, {"CI": "true"}):
        r = pytest_run(WINE_TEST, PLATE3DOF_HIDE_TOOLS="wine", **env)
        assert r.returncode == 1, (env, r.stdout[-3000:])
        assert "1 error" in r.stdout and "needs system tool wine" in r.stdout, env


def test_the_compiler_warm_up_builds_every_target(capsys):
    """tasks.py's background warm-up (zig's C libraries for the five targets, while pip
    installs the rest) compiles its probe for every platform: a failure would only print, so
    the test reads what it printed (zig's Mach-O linker once crashed on a probe that exported
    nothing)."""
    from plate3dof.fmu_build.toolchain import TARGETS, warm_compiler_cache

    warm_compiler_cache(TARGETS)
    assert "warm-up failed" not in capsys.readouterr().out
