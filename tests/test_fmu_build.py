"""The built plate FMU: fmpy validation, units and descriptions, dependencies, determinism."""
from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import plate3dof
from fmu_support import PLATE, Slave, plate_fmu
from plate3dof.fmu_build.build import build_all
from plate3dof.fmu_build.model_description import base_units
from plate3dof.outputs import OUTPUT_NAMES
from plate3dof.scenarios import lab_plate
from plate3dof.variables import DEFAULT_PARAMS, INPUT_NAMES, PLATE_VARIABLES, by_name


def test_fmpy_validate_reports_no_problem(fmu_dir):
    assert validate_fmu(plate_fmu(fmu_dir)) == []


def test_every_variable_has_description_and_every_real_a_defined_unit(fmu_dir):
    md = read_model_description(plate_fmu(fmu_dir))
    table = by_name(PLATE_VARIABLES)
    units = {u.name: u for u in md.unitDefinitions}
    assert [v.name for v in md.modelVariables] == [v.name for v in PLATE_VARIABLES]
    for v in md.modelVariables:
        assert v.description and v.description == table[v.name].description
        if v.type == "Real":
            assert v.unit == table[v.name].unit and v.unit in units, v.name
        else:   # FMI 2 has no unit attribute on Boolean: dimensionless by type
            assert v.type == "Boolean" and table[v.name].unit == "1"
    # SI base exponents, written out by hand (not by the code under test)
    expected = {"N": dict(kg=1, m=1, s=-2), "N.s/m": dict(kg=1, s=-1), "N/m": dict(kg=1, s=-2),
                "kg.m2": dict(kg=1, m=2), "m/s2": dict(m=1, s=-2), "rad/s": dict(rad=1, s=-1),
                "1": {}}
    for name, exps in expected.items():
        bu = units[name].baseUnit
        got = {k: getattr(bu, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
               if getattr(bu, k, 0)} if bu is not None else {}
        assert got == exps, name
    with pytest.raises(ValueError, match="furlong"):
        base_units("furlong/s")


def test_start_values_are_the_library_defaults_exactly(fmu_dir):
    md = read_model_description(plate_fmu(fmu_dir))
    for v in md.modelVariables:
        if v.causality == "parameter" and v.type == "Real" and v.name in DEFAULT_PARAMS.as_dict():
            assert float(v.start) == getattr(DEFAULT_PARAMS, v.name), v.name
    de = md.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 2.0, 1e-3)


def test_declared_output_dependencies_are_the_observed_ones(fmu_dir):
    """Perturb each input at a communication point (no step in between): exactly the outputs
    the modelDescription says depend on it change, the state outputs none."""
    md = read_model_description(plate_fmu(fmu_dir))
    declared = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    s = Slave(plate_fmu(fmu_dir))
    p = lab_plate("M5").replace(k3=17e3, b2=120.0, ly4=0.27)
    s.init({**p.as_dict(), "xA": 0.13, "yA": -0.07})
    h, dh = np.array([0.01, -0.004, 0.006, 0.002]), np.array([0.1, -0.2, 0.05, 0.3])
    s.run(np.tile(h, (20, 1)), np.tile(dh, (20, 1)), 1e-3)   # a state away from rest
    base = s.y()
    observed = {n: set() for n in OUTPUT_NAMES}
    for i, name in enumerate(INPUT_NAMES):
        u = np.concatenate([h, dh])
        u[i] += 1e-3
        s.set_inputs(u[:4], u[4:])
        changed = np.abs(s.y() - base) > 1e-12 * (1 + np.abs(base))
        for n in np.array(OUTPUT_NAMES)[changed]:
            observed[n].add(name)
        s.set_inputs(h, dh)
    s.close()
    for n in OUTPUT_NAMES:
        assert observed[n] == declared[n], n
    assert declared["w"] == declared["phi_x"] == declared["w1"] == set()   # state outputs
    assert declared["liftoff"] == set(INPUT_NAMES)
    initial = {u.variable.name for u in md.initialUnknowns}
    lift_off = {f"{n}{j}" for n in ("contact", "F", "n_liftoff", "t_flight") for j in range(1, 5)}
    assert initial == set(OUTPUT_NAMES) | {"liftoff", "Q0_1", "Q0_2", "Q0_3", "Q0_4"} | lift_off


def test_build_is_deterministic(fmu_dir, tmp_path):
    again = build_all(tmp_path, native=None)   # the pythonfmu plate; the native build has its own test
    assert set(again) >= {PLATE}
    assert again[PLATE].read_bytes() == Path(plate_fmu(fmu_dir)).read_bytes()


def test_fmu_bundles_and_uses_its_own_plate3dof(fmu_dir, tmp_path):
    """In a fresh interpreter the FMU runs its own copy of plate3dof (under its private package
    name, in its resources folder), not the source tree this project is installed from; and
    `import plate3dof` afterwards is that source tree's (issue 34: it was the FMU's copy)."""
    with zipfile.ZipFile(plate_fmu(fmu_dir)) as zf:
        names = set(zf.namelist())
    (package,) = {n.split("/")[1] for n in names if n.startswith("resources/_plate3dof_")}
    assert {f"resources/{package}/stepper.py", f"resources/{package}/cosim/affine.py",
            "resources/plate3dof_plate.py", f"resources/{package}/pythonfmu/fmi2slave.py"} <= names
    code = (
        "import sys, fmpy\n"
        f"r = fmpy.simulate_fmu({plate_fmu(fmu_dir)!r}, stop_time=0.01, output=['w'])\n"
        f"print(sys.modules[{package!r}].__file__)\n"
        "import plate3dof\n"
        "print(plate3dof.__file__)\n"
        "print(len(r))\n")
    env = {**os.environ, "PYTHONPATH": str(Path(plate3dof.__file__).resolve().parents[1])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr
    own, where, n = out.stdout.split()[-3:]
    assert Path(own).parts[-3:] == ("resources", package, "__init__.py")
    assert Path(where).resolve() == Path(plate3dof.__file__).resolve()
    assert int(n) == 11


def test_build_after_running_a_pythonfmu_fmu_in_the_process_keeps_the_binaries(fmu_dir, tmp_path):
    """A pythonfmu FMU instantiated in a process imports pythonfmu from its own resources (the
    .py files only); a build in that process afterwards must still ship pythonfmu's binaries
    (it did not: the xdist run's build of the plate had no binaries/, issue 16)."""
    code = (
        "import sys, zipfile\n"
        "from pathlib import Path\n"
        "sys.path.insert(0, sys.argv[3])\n"
        "from fmu_support import Slave\n"
        "s = Slave(sys.argv[1])\n"
        "copy = any('resources' in Path(m.__file__).parts or not (Path(m.__file__).parent / "
        "'resources' / 'binaries').is_dir() for n, m in sys.modules.items() "
        "if n.endswith('pythonfmu') and getattr(m, '__file__', None))\n"
        "from plate3dof.fmu_build.build import build_fmu\n"
        "fmu = build_fmu(Path(sys.argv[4]), Path(sys.argv[2]))\n"
        "names = zipfile.ZipFile(fmu).namelist()\n"
        "print(copy, sorted(n for n in names if n.startswith('binaries/')))\n")
    from plate3dof.paths import fmu_src

    r = subprocess.run([sys.executable, "-c", code, plate_fmu(fmu_dir), str(tmp_path),
                        str(Path(__file__).parent), str(fmu_src() / "plate3dof_plate.py")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    last = r.stdout.strip().splitlines()[-1]
    assert last.startswith("True"), last   # the FMU's (private) copy of pythonfmu was imported
    assert "binaries/linux64/Plate3dofPlate.so" in last and "binaries/win64/Plate3dofPlate.dll" in last


def test_source_scripts_come_from_one_definition_with_distinct_module_names(tmp_path):
    """The six source shells are generated (build.SOURCE_SCRIPT), none kept in fmu_src/: one
    script per profiles.SOURCES entry, each file (= the FMU's Python module) named apart
    (pythonfmu issue 228: two FMUs whose modules share a name cannot live in one process), each
    defining the one class the build takes, named after its SourceSpec and carrying it."""
    from plate3dof.fmu_build.build import _slave_class, script_models, write_source_scripts
    from plate3dof.paths import fmu_src
    from plate3dof.profiles.tables import SOURCES

    assert sorted(p.name for p in fmu_src().glob("plate3dof_*.py")) == ["plate3dof_plate.py"]
    scripts = write_source_scripts(tmp_path)
    assert sorted(scripts) == sorted(s.model_name for s in SOURCES.values())
    assert sorted(p.name for p in scripts.values()) == sorted(f"plate3dof_src_{k}.py" for k in SOURCES)
    for kind, spec in SOURCES.items():
        cls = _slave_class(scripts[spec.model_name])
        assert cls.__name__ == spec.model_name and cls.SPEC is spec
        assert cls.VARIABLES == spec.variables and cls.description == spec.description
    assert script_models() == ["Plate3dofPlate", *(s.model_name for s in SOURCES.values())]


def test_every_source_fmu_is_built_from_its_generated_script(fmu_dir):
    """The built source FMUs carry the generated script as their module (resources/ and
    pythonfmu's slavemodule.txt) under the class of their spec."""
    from plate3dof.profiles.tables import SOURCES

    for kind, spec in SOURCES.items():
        fmu = fmu_dir / f"{spec.model_name}.fmu"
        with zipfile.ZipFile(fmu) as z:
            script = z.read(f"resources/plate3dof_src_{kind}.py").decode()
            module = z.read("resources/slavemodule.txt").decode().split()
        assert f"class {spec.model_name}(SourceSlave):" in script
        assert f"SPEC = SOURCES[{kind!r}]" in script
        assert module[0] == f"plate3dof_src_{kind}"
        assert read_model_description(str(fmu)).modelName == spec.model_name
