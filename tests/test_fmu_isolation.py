"""The pythonfmu FMUs never touch the importing process's modules (issue 34 item 4).

Each pythonfmu FMU ships its copy of plate3dof (and of pythonfmu's Python part) under a private
package name (plate3dof.fmu_build.build). Run with fmpy in a process that also uses plate3dof
from the checkout, before or after, the FMUs leave sys.path as it was, leave `plate3dof` (and
every other module that was there) the checkout's, and add only their script module and their
private package; `from plate3dof.cosim.ssp import run_ssp` works afterwards (it did not: the
plate FMU's extracted, already deleted resources/plate3dof had replaced sys.modules["plate3dof"]).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import plate3dof

CHECKOUT = Path(plate3dof.__file__).resolve()

# the child: PLATE, SOURCE, ORDER ("library-first" or "fmu-first"); prints one JSON line
CHILD = r'''
import json, os, sys
plate, source, order = sys.argv[1:4]
if order == "library-first":
    import plate3dof
    import plate3dof.cosim.affine
path0, modules0 = list(sys.path), {n: m for n, m in sys.modules.items()}
import fmpy
after_fmpy = set(sys.modules)
fmus = [plate, source] if order == "library-first" else [source, plate]
peaks = {}
for fmu in fmus:
    name = "w" if fmu == plate else "h1"
    r = fmpy.simulate_fmu(fmu, stop_time=0.01, output_interval=1e-3, output=[name],
                          start_values={"h1": 0.01} if fmu == plate else {"amplitude": 0.01})
    peaks[name] = float(abs(r[name]).max())
path1 = list(sys.path)
added = sorted(set(sys.modules) - after_fmpy - set(modules0))
replaced = sorted(n for n, m in modules0.items() if sys.modules.get(n) is not m)
from plate3dof.cosim.ssp import run_ssp
import plate3dof
own = lambda n: n.startswith("_plate3dof_") or n in ("plate3dof_plate", "plate3dof_src_heaviside")
gone = sorted(n for n, m in list(sys.modules.items()) if not own(n)
              and getattr(m, "__file__", None) and not os.path.exists(m.__file__))
print(json.dumps({"file": plate3dof.__file__, "path_same": path0 == path1, "path": path1[:3],
                  "added": added, "replaced": replaced, "gone": gone, "peaks": peaks}))
'''


@pytest.fixture(scope="module")
def fmus(pythonfmu_plate_and_source) -> tuple[str, str]:
    return pythonfmu_plate_and_source


def _child(plate: str, source: str, order: str, cwd: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(CHECKOUT.parents[1])}
    r = subprocess.run([sys.executable, "-c", CHILD, plate, source, order], capture_output=True,
                       text=True, timeout=300, cwd=cwd, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("order", ["library-first", "fmu-first"])
def test_pythonfmu_fmus_leave_the_callers_modules_alone(fmus, order, tmp_path):
    out = _child(*fmus, order, tmp_path)
    assert Path(out["file"]).resolve() == CHECKOUT            # the checkout's plate3dof
    assert out["path_same"], out["path"]                       # sys.path as it was
    assert out["replaced"] == []                               # no module replaced
    assert out["gone"] == []      # none but the FMUs' own from their deleted folders
    private = [n for n in out["added"] if n.startswith("_plate3dof_")]
    scripts = {"plate3dof_plate", "plate3dof_src_heaviside"}
    foreign = [n for n in out["added"] if not n.startswith("_plate3dof_") and n not in scripts
               and n.partition(".")[0] in ("plate3dof", "pythonfmu")]
    assert foreign == [], foreign                              # no plate3dof/pythonfmu name
    tops = {n.partition(".")[0] for n in private}
    assert len(tops) == 2, tops                                # one private package each FMU
    # both FMUs ran: the source's step and the plate's response to h1 = 0.01 m
    assert out["peaks"]["h1"] == pytest.approx(0.01)
    assert 1e-4 < out["peaks"]["w"] < 0.02


def test_fmu_ships_its_package_under_the_private_name_only(fmus):
    with zipfile.ZipFile(fmus[0]) as zf:
        names = zf.namelist()
        script = zf.read("resources/plate3dof_plate.py").decode()
    tops = {n.split("/")[1] for n in names if n.startswith("resources/") and n.count("/") > 1}
    (package,) = tops
    assert package.startswith("_plate3dof_Plate3dofPlate_")
    assert f"resources/{package}/stepper.py" in names
    assert f"resources/{package}/pythonfmu/fmi2slave.py" in names
    assert f"from {package}.cosim.affine import AffinePlate" in script
    imports = [ln.split()[1] for ln in script.splitlines() if ln.startswith(("from ", "import "))]
    assert imports and not [m for m in imports if m.partition(".")[0] in ("plate3dof", "pythonfmu")]
