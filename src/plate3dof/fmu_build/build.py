"""Build every FMU of the project: each fmu_src/plate3dof_*.py script (the plate), the six track
source scripts generated from one definition (SOURCE_SCRIPT), one Fmi2Slave class each, and the
native FMUs of fmu_src/native/ (plate3dof.fmu_build.native).

For each script: pythonfmu builds the FMU with the plate3dof package bundled in its resources
under a private package name (so it runs wherever numpy and scipy import, and never touches
the importer's modules: OWN_PACKAGE_LOADER below), its Linux binary's exit is fixed
(pythonfmu_exit), then `model_description.fix_fmu` completes the
modelDescription from the class's VARIABLES table and re-zips deterministically. The model name
(and FMU file name) is the class name. FMU state support is declared only for classes that save
their whole state themselves (override Fmi2Slave._get_fmu_state): pythonfmu's default keeps only
the registered variables.

The source scripts are written at build time, one per plate3dof.profiles.SOURCES entry, into a
temporary folder (write_source_scripts), then built like a script of fmu_src/: pythonfmu builds
an FMU from a script file, and that file's name is the FMU's Python module name, so each keeps
its own, plate3dof_src_<kind>.py (two FMUs whose modules share a name cannot live in one
process: pythonfmu issue 228).
"""
from __future__ import annotations

import ast
import hashlib
import importlib.util
import inspect
import re
import sys
import tempfile
import zipfile
from pathlib import Path

import plate3dof

from ..paths import SCRIPT_GLOB, fmu_src as default_fmu_src
from .model_description import fix_fmu

PACKAGE = Path(plate3dof.__file__).resolve().parent

#: the one definition of every track source FMU's script: a subclass of SourceSlave named after
#: its SourceSpec, SPEC = that spec (everything else comes from it); {kind} a key of SOURCES
SOURCE_SCRIPT = '''"""Source FMU {model}: generated at build time by plate3dof.fmu_build.build from
SOURCE_SCRIPT, the one definition of the track source shells.

A thin shell: variables, description and profile all come from plate3dof.profiles.SOURCES[{kind!r}]
(see plate3dof.profiles.tables); the FMI bookkeeping from plate3dof.cosim.source_slave.
Outputs h1..h4 [m], dh1..dh4 [m/s] connect one-to-one to the plate's inputs. Timing: after
initialization the outputs are the values at t0, after doStep(t, dt) those at t + dt.
"""
# In the FMU, plate3dof is the FMU's own copy under a private package name (the build rewrites
# these imports: plate3dof.fmu_build.build, OWN_PACKAGE_LOADER).
from plate3dof.cosim.source_slave import SourceSlave, keep_namespace  # noqa: E402
from plate3dof.profiles.tables import SOURCES  # noqa: E402

keep_namespace(globals())   # pythonfmu 0.7.0 loader drops a reference per instance


class {model}(SourceSlave):
    SPEC = SOURCES[{kind!r}]
'''


def source_script_name(kind: str) -> str:
    """The file (and so the FMU's Python module) name of a source script: one per kind."""
    return f"plate3dof_src_{kind}.py"


def write_source_scripts(folder: Path) -> dict[str, Path]:
    """Write every track source FMU's script into folder; returns {model name: script}."""
    from ..profiles.tables import SOURCES

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for kind, spec in SOURCES.items():
        path = folder / source_script_name(kind)
        path.write_text(SOURCE_SCRIPT.format(kind=kind, model=spec.model_name))
        out[spec.model_name] = path
    return out


def fmu_src_scripts(fmu_src: Path | None = None) -> dict[str, Path]:
    """{model name: script} of the scripts kept in fmu_src: the one top-level class of each
    (its name is the model name), read without importing the script."""
    import ast

    fmu_src = Path(fmu_src) if fmu_src is not None else default_fmu_src()
    out = {}
    for script in sorted(fmu_src.glob(SCRIPT_GLOB)):
        classes = [n.name for n in ast.parse(script.read_text()).body if isinstance(n, ast.ClassDef)]
        if len(classes) == 1:
            out[classes[0]] = script
    return out


def script_models(fmu_src: Path | None = None) -> list[str]:
    """Every pythonfmu FMU's model name: fmu_src's scripts', then the generated sources'."""
    from ..profiles.tables import SOURCES

    return [*fmu_src_scripts(fmu_src), *(spec.model_name for spec in SOURCES.values())]


def _slave_class(script: Path):
    """The one Fmi2Slave subclass defined in the script (imported under a throw-away name)."""
    from pythonfmu import Fmi2Slave

    name = f"_plate3dof_build_{script.stem}"
    spec = importlib.util.spec_from_file_location(name, script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    classes = [c for c in vars(module).values() if inspect.isclass(c) and issubclass(c, Fmi2Slave)
               and c.__module__ == name and not inspect.isabstract(c)]
    if len(classes) != 1:
        raise ValueError(f"{script}: expected one Fmi2Slave class, found {[c.__name__ for c in classes]}")
    cls = classes[0]
    if not hasattr(cls, "VARIABLES"):
        raise ValueError(f"{script}: class {cls.__name__} has no VARIABLES table")
    return cls


def _default_experiment(cls) -> tuple[float, float, float] | None:
    de = getattr(cls, "default_experiment", None)
    if de is None:
        return (0.0, 1.0, 1e-3)
    return (de.start_time or 0.0, de.stop_time if de.stop_time is not None else 1.0,
            de.step_size if de.step_size is not None else 1e-3)


def _installed_pythonfmu() -> Path:
    """The installed pythonfmu package folder (the one with resources/binaries)."""
    from importlib import metadata

    return Path(metadata.distribution("pythonfmu").locate_file("pythonfmu"))


# --- the FMU's own modules -------------------------------------------------------------------
# An FMU runs inside its importer's Python process (fmpy, the project's master). pythonfmu puts
# the FMU's resources folder first on sys.path and imports the script from it; a script that
# imported `plate3dof` from there would replace the importer's plate3dof in sys.modules with the
# FMU's copy (whose folder fmpy deletes after the run: issue 34). So each FMU ships its copy of
# plate3dof, with pythonfmu's Python part inside it, under a package name of its own
# (private_package_name: the model name and a hash of the sources), the script's and the copy's
# absolute imports of plate3dof and pythonfmu are rewritten to that name (private_source), and
# the script starts with OWN_PACKAGE_LOADER, which loads that package from the script's folder
# and takes the folder off sys.path again. The importer's sys.path and modules stay as they
# were; the FMU adds only its script module and its private package.

#: the first statements of every FMU script (after its docstring and __future__ imports)
OWN_PACKAGE_LOADER = '''
def _load_own_package():
    """This FMU's copy of plate3dof (pythonfmu's Python part inside it) as {package!r}, a name
    no other module uses; and, inside an extracted FMU, this folder taken off sys.path again
    (pythonfmu put it first for the import of this script), so that the importing process's
    modules and path stay as they were (added by plate3dof.fmu_build.build)."""
    import importlib.util
    import os
    import sys

    here = os.path.realpath(os.path.dirname(os.path.abspath(__file__)))
    if os.path.isfile(os.path.join(here, "slavemodule.txt")):   # pythonfmu's loader file
        sys.path[:] = [p for p in sys.path if not (p and os.path.realpath(p) == here)]
    if {package!r} not in sys.modules:
        folder = os.path.join(here, {package!r})
        spec = importlib.util.spec_from_file_location(
            {package!r}, os.path.join(folder, "__init__.py"), submodule_search_locations=[folder])
        module = importlib.util.module_from_spec(spec)
        sys.modules[{package!r}] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[{package!r}]
            raise


_load_own_package()
'''

_OWN = ("plate3dof", "pythonfmu")   # the top-level packages an FMU carries a copy of


def private_package_name(model: str, files: dict[str, bytes]) -> str:
    """The FMU's package name: its model name and a hash of its sources, so that two FMUs (or
    two versions of one) in one process never share a module."""
    digest = hashlib.sha256(model.encode())
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
    return f"_plate3dof_{model}_{digest.hexdigest()[:10]}"


def private_source(text: str, package: str, where: str = "<script>") -> str:
    """Python source with its absolute imports of plate3dof and pythonfmu rewritten to the
    FMU's private package (plate3dof -> package, pythonfmu -> package.pythonfmu). Only import
    statements change (found by the syntax tree, not in strings); any other form of such an
    import is refused, and the result is checked to have none left."""
    def target(module: str) -> str:
        top, _, rest = module.partition(".")
        base = package if top == "plate3dof" else f"{package}.pythonfmu"
        return base + (f".{rest}" if rest else "")

    lines = text.splitlines(keepends=True)
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and \
                node.module.partition(".")[0] in _OWN:
            i = node.lineno - 1
            lines[i] = re.sub(rf"\bfrom\s+{re.escape(node.module)}\b", f"from {target(node.module)}",
                              lines[i], count=1)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.partition(".")[0] not in _OWN:
                    continue
                if len(node.names) != 1 or "." in alias.name or alias.asname is not None:
                    raise ValueError(f"{where}:{node.lineno}: write `import {alias.name}` on a "
                                     "line of its own, or `from ... import ...`")
                i = node.lineno - 1
                lines[i] = re.sub(rf"\bimport\s+{alias.name}\b",
                                  f"import {target(alias.name)} as {alias.name}", lines[i], count=1)
    out = "".join(lines)
    for node in ast.walk(ast.parse(out)):
        names = ([node.module] if isinstance(node, ast.ImportFrom) and node.level == 0
                 else [a.name for a in node.names] if isinstance(node, ast.Import) else [])
        if any(n.partition(".")[0] in _OWN for n in names):
            raise ValueError(f"{where}:{node.lineno}: an import of {names} is left")
    return out


def _with_loader(text: str, package: str) -> str:
    """The script with OWN_PACKAGE_LOADER after its docstring and __future__ imports."""
    body = ast.parse(text).body
    head = 0
    for node in body:
        is_doc = (isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
                  and isinstance(node.value.value, str) and head == 0 and node is body[0])
        if is_doc or (isinstance(node, ast.ImportFrom) and node.module == "__future__"):
            head = node.end_lineno
        else:
            break
    lines = text.splitlines(keepends=True)
    return "".join(lines[:head]) + OWN_PACKAGE_LOADER.format(package=package) + "".join(lines[head:])


def _tree_files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and "__pycache__" not in p.parts}


def _model_name(script: Path) -> str:
    classes = [n.name for n in ast.parse(script.read_text()).body if isinstance(n, ast.ClassDef)]
    if len(classes) != 1:
        raise ValueError(f"{script}: expected one class, found {classes}")
    return classes[0]


def private_sources(script: Path, folder: Path) -> tuple[Path, str]:
    """Write the FMU's sources into folder: the script (its imports rewritten, the loader
    first) and its private package (plate3dof's files and pythonfmu's Python files, in
    pythonfmu/ inside it, their imports rewritten). Returns (the script, the package name)."""
    import pythonfmu

    script = Path(script)
    own = {f"plate3dof/{n}": b for n, b in _tree_files(PACKAGE).items()}
    own.update({f"pythonfmu/{p.name}": p.read_bytes()
                for p in sorted(Path(pythonfmu.__file__).parent.glob("*.py"))})
    package = private_package_name(_model_name(script), {script.name: script.read_bytes(), **own})
    for name, data in own.items():
        top, _, rest = name.partition("/")
        target = folder / package / (rest if top == "plate3dof" else f"pythonfmu/{rest}")
        target.parent.mkdir(parents=True, exist_ok=True)
        if name.endswith(".py"):
            data = private_source(data.decode(), package, name).encode()
        target.write_bytes(data)
    out = folder / script.name
    out.write_text(_with_loader(private_source(script.read_text(), package, script.name), package))
    return out, package


def _finish_zip(fmu: Path, package: str) -> None:
    """The FMU as pythonfmu wrote it, less the top-level copy of pythonfmu's Python files
    (the FMU uses the one in its private package), with the Linux binary's exit fixed
    (pythonfmu_exit.fix_exit)."""
    from .pythonfmu_exit import fix_exit

    with zipfile.ZipFile(fmu) as zf:
        files = {n: zf.read(n) for n in zf.namelist() if not n.endswith("/")}
    files = {n: b for n, b in files.items() if not n.startswith("resources/pythonfmu/")}
    for name in files:
        if name.startswith("binaries/linux64/") and name.endswith(".so"):
            files[name] = fix_exit(files[name])
    from .model_description import write_zip

    write_zip(fmu, files)


def build_fmu(script: Path, out_dir: Path) -> Path:
    """Build one FMU from one script into out_dir; returns the FMU path."""
    from pythonfmu import Fmi2Slave
    from pythonfmu import builder
    from pythonfmu.builder import FmuBuilder

    script = Path(script).resolve()
    saved_path, saved_modules = list(sys.path), set(sys.modules)
    saved_here = builder.HERE
    if not (builder.HERE / "resources" / "binaries").is_dir():   # a copy without binaries
        builder.HERE = _installed_pythonfmu()
    stashed: dict = {}
    try:
        with tempfile.TemporaryDirectory(prefix="plate3dof_fmu_") as tmp:
            src, package = private_sources(script, Path(tmp) / "src")
            # an FMU of this script already running in this process (its script module, its
            # private package) steps aside for the build, and gets its modules back after it
            stashed = {n: sys.modules.pop(n) for n in list(sys.modules)
                       if n in (script.stem, package) or n.startswith(f"{package}.")}
            # At build time the script's pythonfmu is this process's (pythonfmu's builder checks
            # the class against its own Fmi2Slave); inside the FMU, the private copy.
            for name, module in list(sys.modules.items()):
                if name == "pythonfmu" or name.startswith("pythonfmu."):
                    sys.modules[f"{package}.{name}"] = module
            cls = _slave_class(src)
            saves_state = cls._get_fmu_state is not Fmi2Slave._get_fmu_state
            built = FmuBuilder.build_FMU(src, dest=Path(tmp) / f"{cls.__name__}.fmu",
                                         project_files=[Path(tmp) / "src" / package],
                                         canGetAndSetFMUstate=saves_state,
                                         canSerializeFMUstate=saves_state)
            _finish_zip(built, package)
            fix_fmu(built, cls.VARIABLES, _default_experiment(cls))
            out_dir.mkdir(parents=True, exist_ok=True)
            target = out_dir / built.name
            target.write_bytes(built.read_bytes())
        return target
    finally:
        builder.HERE = saved_here
        # the build imported the script and its private package: drop them again (and the
        # build-time aliases), leaving this process's modules and path as they were
        sys.path[:] = saved_path
        for name in set(sys.modules) - saved_modules | set(stashed):
            if name.startswith("_plate3dof_") or name in (script.stem, f"_plate3dof_build_{script.stem}"):
                sys.modules.pop(name, None)
        sys.modules.update(stashed)


def build_script_fmu(model: str, out_dir: Path, fmu_src: Path | None = None) -> Path:
    """Build one pythonfmu FMU by model name (a script of fmu_src, or a generated source)."""
    kept = fmu_src_scripts(fmu_src)
    if model in kept:
        return build_fmu(kept[model], out_dir)
    with tempfile.TemporaryDirectory(prefix="plate3dof_scripts_") as tmp:
        generated = write_source_scripts(Path(tmp))
        if model in generated:
            return build_fmu(generated[model], out_dir)
    raise ValueError(f"model = {model!r} breaks the rule: one of {', '.join(script_models(fmu_src))}")


def build_all(out_dir: Path = Path("build/fmu"), fmu_src: Path | None = None,
              native: str | None = "all") -> dict[str, Path]:
    """Build every fmu_src/plate3dof_*.py script, the generated source scripts, and the native
    FMUs (FMI 2.0 and 3.0, plate3dof.fmu_build.native) for `native` = "all" platforms, "host"
    only, or None (not at all); returns {model name: FMU path}."""
    fmu_src = Path(fmu_src) if fmu_src is not None else default_fmu_src()
    scripts = sorted(fmu_src.glob(SCRIPT_GLOB))
    if not scripts:
        raise FileNotFoundError(f"no FMU scripts {SCRIPT_GLOB} in {fmu_src}")
    out = {}
    with tempfile.TemporaryDirectory(prefix="plate3dof_scripts_") as tmp:
        for script in [*scripts, *write_source_scripts(Path(tmp)).values()]:
            fmu = build_fmu(script, Path(out_dir))
            if fmu.stem in out:
                raise ValueError(f"two scripts define the model name {fmu.stem}")
            out[fmu.stem] = fmu
    if native is not None:
        from .native import DEFAULT_MODELS, build_natives

        # the plate, the six track sources and the two wheelsets, in one pool of compiles
        out.update(build_natives(Path(out_dir), DEFAULT_MODELS, platforms=native))
    return out
