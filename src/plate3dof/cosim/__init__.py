"""Running FMUs: the co-simulation master, FMI status handling, SSP files and their runners, the
scenario packages, and the two modules the Python FMU shells stand on (affine, source_slave).

Making FMUs (the pythonfmu build, the modelDescription writers, the native C build and its
compiler toolchain) is plate3dof.fmu_build. Both stay apart from the physics modules
(plate3dof.*), which import nothing of FMI.

The build modules lived here until the split; their old paths still import, as the new modules
themselves, with a DeprecationWarning naming the new path (MOVED below). An import hook, not a
file per old path: the old paths stay free, so git follows each module to its new home.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from types import ModuleType

#: old path -> new path of every module the split moved to plate3dof.fmu_build
MOVED: dict[str, str] = {f"{__name__}.{m}": f"{__name__.rpartition('.')[0]}.fmu_build.{m}"
                         for m in ("build", "model_description", "native", "native_config",
                                   "native_sources")}


def _moved_message(old: str) -> str:
    return f"{old} moved to {MOVED[old]}: import {MOVED[old]} (the old path will be removed)"


class _MovedLoader(importlib.abc.Loader):
    """Loads an old path as the new module itself (one module object: attributes set or
    monkeypatched through either name are the same)."""

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> None:
        return None   # the default placeholder, replaced in exec_module

    def exec_module(self, module: ModuleType) -> None:
        old = module.__name__
        warnings.warn(_moved_message(old), DeprecationWarning, stacklevel=2)
        # the import system hands out what sys.modules holds after exec_module
        sys.modules[old] = importlib.import_module(MOVED[old])

    def get_code(self, fullname: str):
        """`python -m <old path>` runs the new module as __main__ (runpy asks for code)."""
        return compile(f"import runpy, warnings\nwarnings.warn({_moved_message(fullname)!r}, "
                       f"DeprecationWarning)\nrunpy.run_module({MOVED[fullname]!r}, "
                       "run_name='__main__', alter_sys=True)\n", f"<{fullname}>", "exec")


class _MovedFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname: str, path=None, target=None):
        if fullname in MOVED:
            return importlib.machinery.ModuleSpec(fullname, _MovedLoader())
        return None


# one finder per process, and only for plate3dof itself: an FMU's bundled copy runs under a
# private name (plate3dof.fmu_build.build) and leaves the importing process's import system alone
if __name__ == "plate3dof.cosim" and not any(type(f).__name__ == "_MovedFinder"
                                             for f in sys.meta_path):
    sys.meta_path.insert(0, _MovedFinder())


def __getattr__(name: str) -> ModuleType:
    """plate3dof.cosim.native as an attribute (after `import plate3dof.cosim`) too."""
    old = f"{__name__}.{name}"
    if old in MOVED:
        if old not in sys.modules:   # warned here: stacklevel 2 is the caller's line
            warnings.warn(_moved_message(old), DeprecationWarning, stacklevel=2)
            sys.modules[old] = importlib.import_module(MOVED[old])
        return sys.modules[old]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
