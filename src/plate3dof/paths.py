"""Where plate3dof's files are: the one home of the project root, the FMU sources (fmu_src) and
the default build folder, in a checkout and in an installed wheel alike.

In a checkout (src/plate3dof beside pyproject.toml and fmu_src/) the top-level fmu_src/ is the
source. An installed wheel carries a copy of it as package data, plate3dof/_fmu_src/, made by
setup.py's build_py from the top-level folder when the wheel is built (no second copy in the
repository). The compile command lives in plate3dof.fmu_build.toolchain (compiler_command).
"""
from __future__ import annotations

import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
#: the package-data copy of fmu_src/ in a wheel (the folder name setup.py writes)
PACKAGED_FMU_SRC = PACKAGE / "_fmu_src"
SCRIPT_GLOB = "plate3dof_*.py"


def project_root() -> Path | None:
    """The checkout this package runs from (src layout), or None for an installed package."""
    root = PACKAGE.parents[1]
    if (root / "pyproject.toml").is_file() and (root / "fmu_src").is_dir():
        return root
    return None


def fmu_src() -> Path:
    """The FMU sources: the FMU scripts (plate3dof_*.py) and native/ (C sources)."""
    root = project_root()
    if root is not None:
        return root / "fmu_src"
    if PACKAGED_FMU_SRC.is_dir():
        return PACKAGED_FMU_SRC
    raise FileNotFoundError(f"no fmu_src: not a checkout ({PACKAGE.parents[1]} has no pyproject.toml "
                            f"and fmu_src/) and no package data {PACKAGED_FMU_SRC} (a wheel built "
                            "without setup.py's build_py?)")


def native_dir() -> Path:
    """The native FMUs' C sources (glue, and one folder per model)."""
    return fmu_src() / "native"


def build_dir() -> Path:
    """Where built FMUs go by default: build/ of the checkout; for an installed package
    $PLATE3DOF_BUILD, else the user's cache folder (one per version: built FMUs embed it)."""
    if os.environ.get("PLATE3DOF_BUILD"):
        return Path(os.environ["PLATE3DOF_BUILD"])
    root = project_root()
    if root is not None:
        return root / "build"
    from . import __version__

    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "plate3dof" / __version__
