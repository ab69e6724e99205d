"""The project's FMUs by model name, built on first use (in a checkout or an installed wheel).

    from plate3dof import fmus
    fmus.names()                          # every FMU plate3dof builds
    fmu = fmus.path("Plate3dofNative2")   # build/fmu/Plate3dofNative2.fmu, built when absent

The default folder is plate3dof.paths.build_dir() / "fmu" (build/fmu of a checkout; for an
installed package the user's cache, or $PLATE3DOF_BUILD/fmu). A native FMU is built for this
machine only unless `platforms` says otherwise (`plate3dof build` builds every platform). An FMU
already in the folder is returned as it is: delete it (or the folder) to rebuild.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Iterable

from .paths import build_dir


def _scripts() -> list[str]:
    """The pythonfmu FMUs' model names: fmu_src's scripts and the generated source scripts
    (plate3dof.fmu_build.build), read without importing a script."""
    from .fmu_build.build import script_models

    return script_models()


def _native() -> dict[str, tuple[str, int]]:
    """{model identifier: (native model, FMI version)}."""
    from .fmu_build.native import MODELS

    return {ident: (model, version) for model, spec in MODELS.items()
            for version, ident in spec.identifiers.items()}


def names() -> list[str]:
    """Every FMU model name (= file name without .fmu): the pythonfmu ones, then the native."""
    return [*_scripts(), *_native()]


def path(name: str, fmu_dir: Path | str | None = None,
         platforms: str | Iterable[str] = "host") -> Path:
    """The FMU `name` in fmu_dir (default build_dir()/fmu), built there first when absent.
    platforms: for a native FMU, "host" (default), "all" or a list (plate3dof.fmu_build.native)."""
    scripts, native = _scripts(), _native()
    if name not in scripts and name not in native:
        raise ValueError(f"name = {name!r} breaks the rule: one of {', '.join(names())}")
    folder = Path(fmu_dir) if fmu_dir is not None else build_dir() / "fmu"
    target = folder / f"{name}.fmu"
    if target.exists():
        return target
    folder.mkdir(parents=True, exist_ok=True)
    # built beside the target, then renamed: a reader never sees half an FMU, and two
    # processes building the same one at once both end with a whole file
    with tempfile.TemporaryDirectory(prefix=f".{name}_", dir=folder) as tmp:
        if name in scripts:
            from .fmu_build.build import build_script_fmu

            built = build_script_fmu(name, Path(tmp))
        else:
            from .fmu_build.native import build_native

            model, version = native[name]
            built = build_native(Path(tmp), model, (version,), platforms=platforms)[name]
        os.replace(built, target)
    return target
