"""The package as users install it (issue 16 item 2): `python -m build` gives an sdist and a wheel
that carry the FMU sources (the checkout's fmu_src/, file for file); the wheel installed (not
editable) into a fresh venv builds a native FMU from an unrelated folder through plate3dof.fmus,
and that FMU, run with fmpy, gives the library's exact stepper's numbers."""
from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import tarfile
import textwrap
import venv
import zipfile
from pathlib import Path

import pytest

from plate3dof.paths import project_root

ROOT = project_root()


def fmu_src_files() -> set[str]:
    """The checkout's fmu_src/ files (the reference the packaged copy must equal)."""
    src = ROOT / "fmu_src"
    return {p.relative_to(src).as_posix() for p in src.rglob("*")
            if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".pyc", ".so")}


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    r = subprocess.run([sys.executable, "-m", "build", "--outdir", str(out), str(ROOT)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def installed(dist, tmp_path_factory) -> Path:
    """A fresh venv with the wheel installed (no deps: this interpreter's site-packages, listed
    in a .pth after the venv's own, provide numpy, fmpy, ziglang...; their .pth files, such as
    an editable plate3dof, are not read from there). Returns the venv's python."""
    env_dir = tmp_path_factory.mktemp("venv") / "v"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    wheel = next(dist.glob("plate3dof-*.whl"))
    r = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q",
                        "--no-deps", "--no-index", "--disable-pip-version-check", str(wheel)],
                       capture_output=True, text=True, timeout=600, env=clean_env())
    assert r.returncode == 0, r.stderr[-3000:]
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                               capture_output=True, text=True, check=True).stdout.strip())
    outer = {sysconfig.get_path("purelib"), sysconfig.get_path("platlib")}
    (site / "_outer_site.pth").write_text("\n".join(sorted(outer)) + "\n")
    return py


def clean_env() -> dict[str, str]:
    """No PYTHONPATH (it may hold the checkout's src/, whose metadata pip would take for an
    installed plate3dof)."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PLATE3DOF_BUILD")}


def run_in(py: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(py), *args], cwd=cwd, capture_output=True, text=True,
                          env=clean_env(), timeout=900)


def test_sdist_and_wheel_carry_every_fmu_source(dist):
    want = fmu_src_files()
    assert {"plate3dof_plate.py", "native/plate/model.c", "native/instance.c"} <= want
    with zipfile.ZipFile(next(dist.glob("plate3dof-*.whl"))) as z:
        wheel = {n[len("plate3dof/_fmu_src/"):] for n in z.namelist()
                 if n.startswith("plate3dof/_fmu_src/")}
        for name in want:   # byte for byte the checkout's
            assert z.read(f"plate3dof/_fmu_src/{name}") == (ROOT / "fmu_src" / name).read_bytes(), name
        # the master's stepping core is compiled from its source on first use (plate3dof.cosim.core)
        core_c = "plate3dof/cosim/core/stepping.c"
        assert z.read(core_c) == (ROOT / "src" / core_c).read_bytes()
    assert wheel == want
    with tarfile.open(next(dist.glob("plate3dof-*.tar.gz"))) as t:
        top = t.getnames()[0].split("/")[0]
        sdist = {n[len(top) + len("/fmu_src/"):] for n in t.getnames()
                 if n.startswith(f"{top}/fmu_src/") and t.getmember(n).isfile()}
    assert sdist == want


def test_installed_wheel_builds_and_runs_a_native_fmu_from_another_folder(dist, installed,
                                                                         tmp_path):
    work = tmp_path / "elsewhere"
    work.mkdir()
    version = next(dist.glob("plate3dof-*.whl")).name.split("-")[1]   # the wheel's own name
    r = run_in(installed.parent / "plate3dof", work, "--version")      # the console script
    assert r.returncode == 0 and r.stdout.strip() == f"plate3dof {version}", r.stdout + r.stderr
    script = textwrap.dedent("""
        import json, sys
        import numpy as np
        import plate3dof
        from plate3dof import fmus, lab_plate, paths, simulate_exact
        from fmpy import simulate_fmu
        fmu = fmus.path("Plate3dofNative2", "fmu")     # relative: built in this folder
        res = simulate_fmu(str(fmu), stop_time=0.5, output_interval=1e-3, start_values={"h1": 0.005},
                           output=["w", "phi_x", "phi_y"])
        n = len(res)
        h = np.zeros((n, 4)); h[:, 0] = 0.005
        ref = simulate_exact(lab_plate("M0"), h, np.zeros((n, 4)), dt=1e-3)
        err = max(float(np.max(np.abs(res[k] - ref[k])) / np.max(np.abs(ref[k])))
                  for k in ("w", "phi_x", "phi_y"))
        print(json.dumps({"package": plate3dof.__file__, "fmu_src": str(paths.fmu_src()),
                          "root": str(paths.project_root()), "fmu": str(fmu.resolve()),
                          "err": err, "peak": float(np.max(np.abs(ref["w"])))}))
    """)
    r = run_in(installed, work, "-c", script)
    assert r.returncode == 0, r.stderr[-3000:]
    import json

    out = json.loads(r.stdout.strip().splitlines()[-1])
    venv_dir = installed.parents[1]
    assert Path(out["package"]).is_relative_to(venv_dir)          # the wheel's copy, not src/
    assert Path(out["fmu_src"]).is_relative_to(venv_dir) and out["root"] == "None"
    assert Path(out["fmu"]) == (work / "fmu" / "Plate3dofNative2.fmu").resolve()
    assert out["peak"] > 1e-3 and out["err"] <= 1e-12


def test_an_unknown_fmu_name_is_refused_with_the_known_ones(tmp_path):
    from plate3dof import fmus

    with pytest.raises(ValueError, match=r"name = 'Plate3dofNative4' breaks the rule: one of .*Plate3dofNative3"):
        fmus.path("Plate3dofNative4", tmp_path)
    assert not any(tmp_path.iterdir())
