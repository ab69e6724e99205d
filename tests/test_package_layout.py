"""The package layout: making FMUs (plate3dof.fmu_build) apart from running them
(plate3dof.cosim), the old import paths of the moved modules, and imports without circles.

Each check runs in a fresh interpreter where it depends on what a process has imported before.
"""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "plate3dof"
# the modules the split moved, old path -> new path (written out here, not read from the shim)
MOVED = {f"plate3dof.cosim.{m}": f"plate3dof.fmu_build.{m}"
         for m in ("build", "model_description", "native", "native_config", "native_sources")}


def _python(code: str, *args: str) -> subprocess.CompletedProcess:
    env_path = str(SRC)
    return subprocess.run([sys.executable, *args, "-c", code], capture_output=True, text=True,
                          env={"PYTHONPATH": env_path, "PATH": "/usr/bin:/bin"}, timeout=300)


@pytest.mark.parametrize("style", ["import", "from-import", "from-package"])
@pytest.mark.parametrize("old", sorted(MOVED))
def test_old_path_imports_the_new_module_with_a_warning_naming_it(old, style):
    new = MOVED[old]
    package, name = old.rsplit(".", 1)
    stmt = {"import": f"import {old} as m",
            "from-import": f"from {old} import __name__ as _n; import sys; m = sys.modules[{old!r}]",
            "from-package": f"from {package} import {name} as m"}[style]
    code = ("import json, warnings\n"
            "with warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always')\n"
            f"    {stmt}\n"
            f"import {new} as n\n"
            "print(json.dumps({'same': m is n, 'name': m.__name__, "
            "'warnings': [(c.category.__name__, str(c.message), c.filename) for c in w]}))\n")
    proc = _python(code)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["same"] and out["name"] == new   # one module object: patches through either name
    assert len(out["warnings"]) == 1, out["warnings"]
    category, message, filename = out["warnings"][0]
    assert category == "DeprecationWarning" and f"moved to {new}" in message and old in message
    assert filename == "<string>"   # blamed on the importing line, not on importlib


def test_old_path_runs_as_main(tmp_path):
    """`python -m plate3dof.cosim.native_config OUT.h` (documented before the split) still writes
    the header, the same text as the new path writes."""
    old_h, new_h = tmp_path / "old.h", tmp_path / "new.h"
    stderr = {}
    for mod, out in (("plate3dof.cosim.native_config", old_h),
                     ("plate3dof.fmu_build.native_config", new_h)):
        proc = subprocess.run([sys.executable, "-m", mod, str(out)], capture_output=True,
                              text=True, env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"})
        assert proc.returncode == 0, proc.stderr
        stderr[mod] = proc.stderr
    assert "DeprecationWarning: plate3dof.cosim.native_config moved to " \
        "plate3dof.fmu_build.native_config" in stderr["plate3dof.cosim.native_config"]
    assert stderr["plate3dof.fmu_build.native_config"] == ""
    assert old_h.read_text() == new_h.read_text()
    assert "#define MODEL_IDENTIFIER" in new_h.read_text()


def test_an_unknown_name_still_fails():
    proc = _python("import plate3dof.cosim.nonexistent")
    assert proc.returncode != 0 and "No module named 'plate3dof.cosim.nonexistent'" in proc.stderr
    proc = _python("import plate3dof.cosim as c; c.nonexistent")
    assert "has no attribute 'nonexistent'" in proc.stderr


def test_making_fmus_imports_nothing_of_running_them():
    """plate3dof.fmu_build (making FMUs) never imports plate3dof.cosim (running them): read
    from the sources, every import statement, top level or inside a function."""
    import ast

    offenders = []
    for path in sorted((PACKAGE / "fmu_build").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                target = ("." * node.level) + (node.module or "")
                if "cosim" in target.split("."):
                    offenders.append(f"{path.name}:{node.lineno} {target}")
            elif isinstance(node, ast.Import):
                offenders += [f"{path.name}:{node.lineno} {a.name}" for a in node.names
                              if a.name.startswith("plate3dof.cosim")]
    assert offenders == []


# ---- the import graph ----------------------------------------------------------------------------

def _modules(root: Path = PACKAGE) -> dict[str, Path]:
    """{dotted name: file} of every module of the package (packages by their __init__.py)."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root.parent).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        out[".".join(parts)] = path
    return out


def _is_dynamic_submodule_import(node: ast.AST) -> bool:
    """importlib.import_module(f"{__name__}.{...}"): a package importing its own submodules by
    name (the CLI's commands); the checker counts it as importing every submodule."""
    if not (isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "import_module"
            and node.args and isinstance(node.args[0], ast.JoinedStr)):
        return False
    first = node.args[0].values[0] if node.args[0].values else None
    return isinstance(first, ast.FormattedValue) and getattr(first.value, "id", None) == "__name__"


def import_graph(root: Path = PACKAGE) -> dict[str, set[str]]:
    """Module -> the package's modules it imports: every import statement, at the top or inside
    a function (a deferred import hides a circle, it does not break it), relative ones resolved;
    `from P import x` counts as importing P.x when that is a module, else P."""
    modules = _modules(root)
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                edges |= {a.name for a in node.names if a.name in modules}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                for a in node.names:
                    if f"{target}.{a.name}" in modules:
                        edges.add(f"{target}.{a.name}")
                    elif target in modules:
                        edges.add(target)
            elif _is_dynamic_submodule_import(node) and path.name == "__init__.py":
                edges |= {m for m in modules if m.rpartition(".")[0] == name
                          and not m.endswith(".__main__")}   # run by -m, never imported
        edges.discard(name)
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle [a, b, ..., a], or None (depth-first search, three colours)."""
    state: dict[str, int] = {}   # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_cycle_finder_finds_the_circles_it_is_meant_to(tmp_path):
    """The checker against small packages with a known answer: the two circles this project
    had (a deferred import inside a function; a package importing its commands by name while a
    command imports the package back), and their fixed forms."""
    def package(files: dict[str, str]) -> Path:
        root = tmp_path / f"p{len(list(tmp_path.iterdir()))}" / "pkg"
        for rel, text in {"__init__.py": "", **files}.items():
            (root / rel).parent.mkdir(parents=True, exist_ok=True)
            (root / rel).write_text(text)
        return root

    deferred = package({"native.py": "from .native_sources import KIND\n",
                        "native_sources.py": "def f():\n    from .native import host\n"})
    assert find_cycle(import_graph(deferred)) == ["pkg.native", "pkg.native_sources", "pkg.native"]
    fixed = package({"native.py": "from .native_sources import KIND\nfrom .toolchain import host\n",
                     "native_sources.py": "def f():\n    from .toolchain import host\n",
                     "toolchain.py": "import sys\n"})
    assert find_cycle(import_graph(fixed)) is None
    commands = package({"cli/__init__.py": "def p():\n    import importlib\n    for c in ('ride',):\n"
                        "        importlib.import_module(f'{__name__}.{c}')\nclass UsageError(Exception):"
                        "\n    pass\n",
                        "cli/ride.py": "from ..ride_cli import cmd\n",
                        "ride_cli.py": "def cmd():\n    from .cli import UsageError\n"})
    assert find_cycle(import_graph(commands)) == ["pkg.cli", "pkg.cli.ride", "pkg.ride_cli", "pkg.cli"]
    shared = package({"cli/__init__.py": "def p():\n    import importlib\n    for c in ('ride',):\n"
                      "        importlib.import_module(f'{__name__}.{c}')\n"
                      "from .common import UsageError\n",
                      "cli/common.py": "class UsageError(Exception):\n    pass\n",
                      "cli/ride.py": "from .common import UsageError\n"})
    assert find_cycle(import_graph(shared)) is None


def test_the_package_imports_without_circles():
    assert find_cycle(import_graph()) is None


def test_the_graph_sees_the_project_imports():
    """The graph is read right: edges the sources plainly have are in it (so an empty graph
    cannot pass the test above)."""
    graph = import_graph()
    assert "plate3dof.fmu_build.model_description" in graph["plate3dof.fmu_build.native"]
    assert "plate3dof.fmu_build.native" in graph["plate3dof.cosim.ssp_packages"]   # deferred
    assert "plate3dof.cli.run" in graph["plate3dof.cli"]                           # by name


def test_every_module_imports_alone():
    """Each module imported first, no other module of plate3dof before it: an import that works
    only after another module was loaded first (the mark of a circle papered over) fails here.
    One interpreter loads the third-party modules the package loads (numpy, scipy, ...) and forks
    a child per module, where a fresh interpreter per module cost 21 CPU-s, mostly numpy and
    scipy again. The modules that need an optional package the environment lacks are named,
    not hidden."""
    names = [n for n in _modules() if not n.endswith("__main__")]
    ours = "lambda m: m == 'plate3dof' or m.startswith('plate3dof.')\n"
    def try_imports(modules: list[str]) -> str:
        return ("import importlib, json, os, sys\n"
                f"ours = {ours}"
                f"for m in {modules!r}:\n"
                "    try: importlib.import_module(m)\n"
                "    except Exception: pass\n")
    code = try_imports(names) + "print(json.dumps(sorted(m for m in sys.modules if not ours(m))))\n"
    proc = _python(code)
    assert proc.returncode == 0, proc.stderr
    third_party = json.loads(proc.stdout)
    code = (try_imports(third_party) +
            "assert not any(map(ours, sys.modules))\n"
            f"names = {names!r}\n"
            "def one(n):\n"
            "    r, w = os.pipe()\n"
            "    pid = os.fork()\n"
            "    if pid == 0:\n"
            "        os.close(r)\n"
            "        try:\n"
            "            importlib.import_module(n); err = ''\n"
            "        except BaseException as e:\n"
            "            err = f'{type(e).__name__}: {e}'\n"
            "        os.write(w, err.encode()); os._exit(1 if err else 0)\n"
            "    os.close(w)\n"
            "    with os.fdopen(r) as f: err = f.read()\n"
            "    return n, os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]), err\n"
            "print(json.dumps([one(n) for n in names]))\n")
    proc = _python(code)
    assert proc.returncode == 0, proc.stderr
    results = json.loads(proc.stdout)
    assert len(results) == len(names) >= 60
    failed = {n: err for n, rc, err in results if rc != 0}
    assert failed == {}


def test_moved_study_names_say_where_they_went():
    """The lift-off study left plate3dof.unilateral (it runs plate3dof.vehicle_system, which
    runs unilateral): the old names raise, naming the new home; the new home gives them."""
    proc = _python("from plate3dof.unilateral import liftoff_table")
    assert proc.returncode != 0
    assert ("ImportError: plate3dof.unilateral.liftoff_table moved to "
            "plate3dof.liftoff.liftoff_table") in proc.stderr
    proc = _python("import plate3dof.unilateral as u, plate3dof.liftoff as l, plate3dof.simulate as s, "
                   "plate3dof.results as r, plate3dof.vehicle_system as v, plate3dof\n"
                   "print(callable(l.liftoff_table), s.Result is r.Result is plate3dof.Result, "
                   "v.VehicleResult is r.VehicleResult, hasattr(u, 'simulate_unilateral'))")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True"] * 4
