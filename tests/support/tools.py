"""The system tools some tests need (wine, gcc, qemu-aarch64, valgrind): one table, in tasks.py
(SYSTEM_TOOLS, standard library only, so the test command can install them before pytest runs).

    @pytest.mark.needs_tool("wine")      # skipped with a one-line reason when wine is missing
    def test_x(): exe = tool_path("wine")

With CI=true or PLATE3DOF_REQUIRE_TOOLS=1 (.ci/run sets it) a missing tool fails the test
instead: CI must run every test.
"""
from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
REQUIRE_ENV = "PLATE3DOF_REQUIRE_TOOLS"


def _tasks():
    mod = sys.modules.get("_plate3dof_tasks")
    if mod is None:
        spec = importlib.util.spec_from_file_location("_plate3dof_tasks", ROOT / "tasks.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod   # dataclasses look their module up by name
        spec.loader.exec_module(mod)
    return mod


SYSTEM_TOOLS = _tasks().SYSTEM_TOOLS


def find_tool(name: str) -> str | None:
    """The tool's program (a path), None when missing or hidden (PLATE3DOF_HIDE_TOOLS)."""
    return _tasks().find_tool(name)


def tools_required() -> bool:
    """True in CI (CI=true) or with PLATE3DOF_REQUIRE_TOOLS=1: a missing tool is a failure."""
    return any(os.environ.get(k, "").strip().lower() in ("1", "true", "yes")
               for k in ("CI", REQUIRE_ENV))


def missing_reason(name: str) -> str:
    t = SYSTEM_TOOLS[name]
    return (f"needs system tool {name} ({t.why}); Debian/Ubuntu: apt-get install "
            f"{' '.join(t.debian)} (python3 tasks.py test does it as root)")


def check_names(names: tuple[str, ...], where: str) -> None:
    unknown = [n for n in names if n not in SYSTEM_TOOLS]
    if not names or unknown:
        raise pytest.UsageError(f"{where}: needs_tool{names!r} breaks the rule: every name one of "
                                f"{', '.join(SYSTEM_TOOLS)} (tasks.py SYSTEM_TOOLS)")


def require_tool(name: str) -> str:
    """The tool's program; a missing one skips the calling test (fails it in CI)."""
    exe = find_tool(name)
    if exe is None:
        reason = missing_reason(name)
        if tools_required():
            pytest.fail(f"{reason}; CI runs every test", pytrace=False)
        pytest.skip(reason)
    return exe


tool_path = require_tool
