"""The committed ssp/ folder: what plate3dof.cosim.ssp_packages writes, schema-valid, and with
the parameter values of the library (M0..M5 from the plate and its counterweights)."""
from __future__ import annotations

import zipfile

import pytest
from fmpy.ssp.ssd import read_ssv

from plate3dof.cosim.ssp_packages import WAGON_RUNS, sources
from plate3dof.paths import project_root
from plate3dof.scenarios import LAB_SUPPORTS, MASS_CASES, PLATE, WEIGHT_MASS

from test_ssp_writer import schemas_ok

ROOT = project_root()

SOURCES = sources()


def test_committed_ssp_folder_equals_the_generator():
    committed = {p.relative_to(ROOT / "ssp").as_posix(): p.read_bytes()
                 for p in (ROOT / "ssp").rglob("*") if p.is_file()}
    assert sorted(committed) == sorted(SOURCES), "regenerate: python -m plate3dof.cosim.ssp_packages"
    stale = [k for k in SOURCES if committed[k] != SOURCES[k]]
    assert not stale, f"stale files in ssp/ (regenerate with python -m plate3dof.cosim.ssp_packages): {stale}"


@pytest.mark.parametrize("path", sorted(SOURCES))
def test_every_ssd_and_ssv_validates(path):
    schemas_ok("ssd" if path.endswith(".ssd") else "ssv", SOURCES[path])


def test_sets_the_issue_asks_for_are_there():
    lab = {p.split("/")[-1] for p in SOURCES if p.startswith("paper_matrix/resources/")}
    assert lab == {f"lab_{m}_{d}.ssv" for m in MASS_CASES for d in ("damped", "undamped")} | \
        {f"E{i}.ssv" for i in range(6)}
    wagon = {p.split("/")[-1] for p in SOURCES if p.startswith("railway_wagon/resources/")}
    assert wagon == {f"{r.name}.ssv" for r in WAGON_RUNS}   # named as the run (ecos applies sets by name)


@pytest.mark.parametrize("mass_case", sorted(MASS_CASES))
def test_mass_case_sets_are_the_plate_with_its_two_counterweights(tmp_path, mass_case):
    """Read back and compared with mass properties summed here from the bodies of docs/model.md."""
    a, w, t, mp = PLATE["a"], PLATE["w"], PLATE["t"], PLATE["m"]
    (X1, Y1), (X2, Y2) = MASS_CASES[mass_case]
    m = mp + 2 * WEIGHT_MASS
    ex, ey = WEIGHT_MASS * (X1 + X2) / m, WEIGHT_MASS * (Y1 + Y2) / m
    Jx = mp * (w ** 2 + t ** 2) / 12 + mp * ey ** 2 + WEIGHT_MASS * ((Y1 - ey) ** 2 + (Y2 - ey) ** 2)
    Jy = mp * (a ** 2 + t ** 2) / 12 + mp * ex ** 2 + WEIGHT_MASS * ((X1 - ex) ** 2 + (X2 - ex) ** 2)
    Dxy = mp * ex * ey + WEIGHT_MASS * ((X1 - ex) * (Y1 - ey) + (X2 - ex) * (Y2 - ey))
    ssp = tmp_path / "x.ssp"
    for damped in (True, False):
        name = f"paper_matrix/resources/lab_{mass_case}_{'damped' if damped else 'undamped'}.ssv"
        with zipfile.ZipFile(ssp, "w") as zf:
            zf.writestr("s.ssv", SOURCES[name])
        vals = {p.name: float(p.value) for p in read_ssv(str(ssp), resource="s.ssv").parameters}
        assert vals["m"] == pytest.approx(m, rel=1e-14)
        for key, want in (("ex", ex), ("ey", ey), ("Jx", Jx), ("Jy", Jy), ("Dxy", Dxy)):
            assert vals[key] == pytest.approx(want, rel=1e-12, abs=1e-14), key
        for j in range(1, 5):
            assert vals[f"lx{j}"] == LAB_SUPPORTS["lx"] and vals[f"k{j}"] == LAB_SUPPORTS["k"]
            assert vals[f"b{j}"] == (LAB_SUPPORTS["b"] if damped else 0.0)
        if mass_case == "M0":   # docs/model.md's published symmetric case
            assert (round(vals["m"], 1), round(vals["Jx"], 3), round(vals["Jy"], 3)) == (48.4, 0.973, 3.701)
