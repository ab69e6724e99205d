"""What a newcomer meets first (issue 10): messages that print numbers, ill-conditioned plates
refused for the real reason, one validation for every value a user gives (CLI, sweep file,
source parameters, FMU start values), options that do not apply refused, sweeps that cannot
succeed refused, physical amplitudes and units in the paper-matrix tables."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from plate3dof import ParameterError, PlateParams, lab_plate, modes
from plate3dof.params import check_point, format_value, natural_frequencies
from plate3dof.profiles import SOURCES
from plate3dof.sweep import SweepError, sweep_from_dict
from support.messages import one_clear_line as refused

EXE = Path(sys.executable).with_name("plate3dof")
BASE = lab_plate("M0").as_dict()


def cli(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([str(EXE), *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


# --- messages print numbers ------------------------------------------------------------------------
def test_messages_print_numbers_in_the_native_core_format():
    with pytest.raises(ParameterError) as e:
        PlateParams(**{**BASE, "k1": np.float64(0.0), "k2": 0.0, "k3": 0.0, "k4": 1.0})
    assert str(e.value).startswith("parameter k1..k4 = (0.0, 0.0, 0.0, 1.0) breaks the rule: ")
    flat = {f"ly{j}": 1e-12 for j in range(1, 5)}
    with pytest.raises(ParameterError) as e:
        PlateParams(**{**BASE, **flat})
    assert ("parameter lx1..lx4, ly1..ly4 = ((0.45, 0.45, 0.45, 0.45), "
            "(1e-12, 1e-12, 1e-12, 1e-12)) breaks the rule") in str(e.value)
    assert "np." not in str(e.value)
    assert format_value(np.float32(0.5)) == "0.5" and format_value(np.int64(3)) == "3"
    assert format_value((math.nan, -math.inf)) == "(nan, -inf)" and format_value("M9") == "'M9'"


# --- ill-conditioned parameter sets ----------------------------------------------------------------
def test_natural_frequencies_are_the_lab_plates():
    # docs/model.md gives 6.47, 10.53, 11.41 Hz; modes() solves the damped state-space problem
    f = natural_frequencies(lab_plate("M0"))
    np.testing.assert_allclose(f, [6.47, 10.53, 11.41], atol=0.006)
    np.testing.assert_allclose(f, np.sort(modes(lab_plate("M0", damped=False)).natural_hz), rtol=1e-9)


@pytest.mark.parametrize("changes", [{"m": 1e-30}, {"m": 1e-300}, {"lx1": 1e9}, {"Jx": 1e-12},
                                     {"Dxy": math.sqrt(BASE["Jx"] * BASE["Jy"]) * (1 - 1e-15)}])
def test_ill_conditioned_plates_refused_for_the_real_reason(changes):
    with pytest.raises(ParameterError) as e:
        PlateParams(**{**BASE, **changes})
    msg = str(e.value)
    assert "natural frequencies [Hz] may span at most a factor 1e+06" in msg
    assert "one line" not in msg
    f = e.value.value
    assert not (all(map(math.isfinite, f)) and f[0] > 0 and f[2] <= 1e6 * f[0])


def test_long_or_heavy_plates_are_still_accepted():
    # a 100 m long plate, a 40 t wagon-like mass: frequency span ~ 1e2, well inside 1e6
    for changes in ({"lx1": 50.0, "lx4": 50.0}, {"m": 4e4, "Jx": 1e4, "Jy": 4e4}):
        p = PlateParams(**{**BASE, **changes})
        f = natural_frequencies(p)
        assert f[2] / f[0] < 1e3


def test_supports_on_one_line_still_named_so():
    err = pytest.raises(ParameterError, PlateParams, **{**BASE, "lx1": 1.0, "ly1": 1.5, "lx2": 0.25,
                                                         "ly2": 0.25, "lx3": 1.0, "ly3": 0.5,
                                                         "k4": 0.0})
    assert "may not all lie on one line" in str(err.value)


# --- one validation for every value a user gives --------------------------------------------------
@pytest.mark.parametrize("xA,rule", [(math.nan, "must be finite"), (math.inf, "must be finite"),
                                     ("0.1", "must be a real number"), (True, "must be a real number")])
def test_point_a_checked_like_the_plate(xA, rule):
    with pytest.raises(ParameterError, match=rule) as e:
        check_point(xA, 0.0)
    assert e.value.parameter == "xA"


@pytest.mark.parametrize("kind,name,value,rule", [
    ("iso8608", "seed", 1.5, "must be an integer"), ("rail", "seed", "3", "must be an integer"),
    ("harmonic", "v", math.nan, "must be finite"), ("heaviside", "amplitude", "x", "must be a real number"),
    ("iso8608", "road_class", 3, "must be text")])
def test_source_values_typed_by_their_table(kind, name, value, rule):
    with pytest.raises(ParameterError, match=rule) as e:
        SOURCES[kind].build({name: value})
    assert e.value.parameter == name
    SOURCES["iso8608"].build({"seed": 2.0})        # a whole number written as 2.0 is an integer


def test_cli_refuses_bad_values_with_the_librarys_message():
    # bad values exit 2 as bad options do (docs/cli.md: one exit-status rule)
    refused(cli("run", "--xA", "nan"), 2, "parameter xA = nan breaks the rule: must be finite")
    refused(cli("run", "--yA", "inf"), 2, "parameter yA = inf")
    refused(cli("run", "--source", "iso8608", "--source-set", "seed=1.5"), 2,
            "parameter seed = 1.5 breaks the rule: must be an integer")
    refused(cli("run", "--set", "m=abc"), 2, "parameter m = 'abc'", "must be a real number")
    refused(cli("run", "--set", "mm=1"), 2, "--set mm: not a plate parameter")
    refused(cli("run", "--set", "m=1e-30"), 2, "natural frequencies")
    refused(cli("run", "--set", "lx1=1e9"), 2, "natural frequencies")
    line = refused(cli("modes", "--set", "k1=0", "--set", "k2=0", "--set", "k3=0", "--set", "k4=1"),
                   2, "k1..k4 = (0.0, 0.0, 0.0, 1.0)")
    assert "np.float64" not in line


def test_cli_refuses_options_that_do_not_apply(tmp_path):
    ssp = tmp_path / "any.ssp"      # refused before the file is even looked at
    for opt in (["--method", "fmu"], ["--stop", "1"], ["--dt", "0.01"], ["--source", "rail"],
                ["--xA", "0.1"]):
        refused(cli("run", "--ssp", ssp, *opt), 2, opt[0], "does not apply with --ssp")
    refused(cli("run", "--stop-ssp", "1"), 2, "--stop-ssp does not apply without --ssp")


def test_cli_prints_figures_in_the_tables_units():
    r = cli("run", "--stop", "0.2")
    assert r.returncode == 0, r.stderr
    line = next(l for l in r.stdout.splitlines() if "max_unload" in l)
    assert not line.rstrip().endswith(" 1"), line
    assert next(l for l in r.stdout.splitlines() if "peak_w" in l).rstrip().endswith(" mm")


# --- sweeps ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("d,words", [
    ({}, "empty"), ({"base": {"plate": "M9"}}, "base.plate = 'M9'"),
    ({"vary": {"plate": ["M0", "M9"]}}, "'M9' is not a lab plate mass case"),
    ({"base": {"damped": "yes"}}, "base.damped")])
def test_sweep_refused_before_any_run(d, words):
    with pytest.raises(SweepError, match=words.replace(".", r"\.").replace("'", "'")):
        sweep_from_dict(d, "s.toml")


def test_sweep_in_which_no_run_succeeds_exits_non_zero(tmp_path):
    f = tmp_path / "fail.toml"
    f.write_text('[base]\nparams = { m = -1.0 }\n[vary]\nk1 = [1e4, 2e4]\n')
    r = cli("sweep", f, "--workers", "1", "--no-progress", "--out", tmp_path / "t.csv")
    refused(r, 1, "no run succeeded", "parameter m = -1.0 breaks the rule: m > 0")
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    refused(cli("sweep", empty), 2, "empty")


# --- FMU start values: the same rules and messages -----------------------------------------------
def test_plate_fmu_refuses_what_the_library_refuses(fmu_dir):
    from plate3dof.cosim.master import CosimError, run_plate_with_source
    from plate3dof.variables import by_name

    src = fmu_dir / f"{SOURCES['heaviside'].model_name}.fmu"
    for changes in ({"m": 1e-30}, {"xA": math.nan}):
        plate = {**BASE, **changes}
        with pytest.raises(CosimError) as e:
            run_plate_with_source(src, fmu_dir / "Plate3dofPlate.fmu", {}, plate, 0.01, 1e-3)
        try:
            if "xA" in changes:
                check_point(math.nan, 0.0)
            else:
                PlateParams(**{k: v for k, v in plate.items() if k not in ("xA", "yA")})
        except ParameterError as lib:
            assert str(lib) in str(e.value)
    assert by_name(SOURCES["iso8608"].variables)["seed"].type == "Integer"


# --- the paper matrix: a physical amplitude, units in every header --------------------------------
def test_paper_matrix_rows_physical_and_with_units():
    from plate3dof import simulate_closed_form, time_grid
    from plate3dof.report import key_figures, matrix_row
    from plate3dof.scenarios import PAPER_AMPLITUDE, Scenario, excitation_case

    sc = Scenario("M0", "E0", False)
    t = time_grid(2.0, 1e-3)
    row = matrix_row(sc, key_figures(simulate_closed_form(sc.params, sc.excitation, t)), 0.0)
    assert list(row)[4:] == ["peak_w [mm]", "peak_phi_x [mrad]", "peak_phi_y [mrad]", "min_Q [N]",
                             "max_Q [N]", "max_unload", "liftoff", "rms_ddw [m/s2]", "max_rel_dev",
                             "warnings"]
    # undamped bounce under a step A under all four: w swings between 0 and 2 A (closed form)
    assert PAPER_AMPLITUDE == 0.005
    assert math.isclose(row["peak_w [mm]"], 2e3 * PAPER_AMPLITUDE, rel_tol=1e-4)
    # wheel loads: Q0 = m g / 4 = 118.70 N (docs/model.md) plus k (w - h) between -k A and +k A
    q0, kA = 118.70, 20e3 * PAPER_AMPLITUDE
    assert math.isclose(row["max_Q [N]"], q0 + kA, rel_tol=1e-3)
    assert math.isclose(row["min_Q [N]"], q0 - kA, rel_tol=1e-3)
    assert row["liftoff"] is False and row["min_Q [N]"] > 0
    assert np.allclose(sc.excitation.h(t), excitation_case("E0", 0.005).h(t))
