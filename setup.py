"""The wheel carries the FMU sources: build_py copies the top-level fmu_src/ (FMU scripts, C
sources) into the package as plate3dof/_fmu_src/ (plate3dof.paths finds it there), so that
`plate3dof build` works from an installed wheel. The sources, not built FMUs: the wheel stays
pure Python and small, and the FMUs are built for the installed plate3dof (the pythonfmu FMUs
bundle the package itself) by the user's own ziglang. The copy is made at build time, never
kept in the repository; the sdist carries fmu_src/ (MANIFEST.in) for the wheel built from it.
Everything else is in pyproject.toml."""
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
PACKAGED = Path("plate3dof") / "_fmu_src"   # plate3dof.paths.PACKAGED_FMU_SRC


class build_py_with_fmu_src(build_py):
    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):   # an editable install reads the checkout
            return
        dest = Path(self.build_lib) / PACKAGED
        if dest.exists():
            shutil.rmtree(dest)
        shutil.copytree(HERE / "fmu_src", dest,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.o", "*.so"))

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        dest = Path(self.build_lib) / PACKAGED
        return super().get_outputs(include_bytecode) + [str(p) for p in dest.rglob("*") if p.is_file()]


setup(cmdclass={"build_py": build_py_with_fmu_src})
