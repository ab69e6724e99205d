"""Build every FMU of the project: each fmu_src/plate3dof_*.py script (the plate), the six track
source scripts generated from one definition (SOURCE_SCRIPT), one Fmi2Slave class each, and the
native FMUs of fmu_src/native/ (plate3dof.fmu_build.native).

For each script: pythonfmu builds the FMU with the plate3dof package bundled in its resources
(so it runs wherever numpy and scipy import), then `model_description.fix_fmu` completes the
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

import importlib.util
import inspect
import sys
import tempfile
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
import os
import sys

# Use the plate3dof copy bundled in this FMU's resources folder (the folder of this file).
_RESOURCES = os.path.dirname(os.path.abspath(__file__))
if _RESOURCES not in sys.path:
    sys.path.insert(0, _RESOURCES)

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


def build_fmu(script: Path, out_dir: Path) -> Path:
    """Build one FMU from one script into out_dir; returns the FMU path."""
    from pythonfmu import Fmi2Slave
    from pythonfmu import builder
    from pythonfmu.builder import FmuBuilder

    script = Path(script).resolve()
    saved_path, saved_modules = list(sys.path), set(sys.modules)
    # A pythonfmu FMU run in this process imports pythonfmu from its own resources, a copy of
    # the .py files without the binaries the builder puts into every FMU: built with that
    # copy, an FMU would have no binaries. The builder finds them through builder.HERE.
    saved_here = builder.HERE
    if not (builder.HERE / "resources" / "binaries").is_dir():
        builder.HERE = _installed_pythonfmu()
    try:
        cls = _slave_class(script)
        saves_state = cls._get_fmu_state is not Fmi2Slave._get_fmu_state
        with tempfile.TemporaryDirectory(prefix="plate3dof_fmu_") as tmp:
            built = FmuBuilder.build_FMU(script, dest=Path(tmp) / f"{cls.__name__}.fmu",
                                         project_files=[PACKAGE],
                                         canGetAndSetFMUstate=saves_state,
                                         canSerializeFMUstate=saves_state)
            fix_fmu(built, cls.VARIABLES, _default_experiment(cls))
            out_dir.mkdir(parents=True, exist_ok=True)
            target = out_dir / built.name
            target.write_bytes(built.read_bytes())
        return target
    finally:
        builder.HERE = saved_here
        # The build imports the script: drop it again, so that an FMU instantiated later in
        # this process imports the copy inside the FMU's resources, not this one.
        sys.path[:] = saved_path
        for name in set(sys.modules) - saved_modules:
            if name in (script.stem, f"_plate3dof_build_{script.stem}"):
                del sys.modules[name]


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
