"""Results a user can trust (issue 20): every run outside the model's validity is refused (exit
2, one line naming what the user set, its value and the rule) or flagged (a warning line on
stderr and the flag in the results table itself), and none of the project's own valid runs
(the paper matrix, the wagon and road examples, the ride example) gains a flag.

Each expected number comes from another route than the code under test: statics of a rigid
plate on equal springs by hand, natural frequencies from modes() (the damped state-space
eigenproblem, not validity's Cholesky route), peaks against a fine step, the ride RMS with the
band extended as the flag asks."""
from __future__ import annotations

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from plate3dof import ParameterError, lab_plate, modes
from plate3dof.cli import main
from support.messages import one_clear_line

ROOT = Path(__file__).resolve().parents[1]
EXE = Path(sys.executable).with_name("plate3dof")


def cli(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([str(EXE), *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def refused(r, *words: str) -> str:
    """Exit 2, one line on stderr with the words, no traceback, no RuntimeWarning."""
    return one_clear_line(r, 2, *words)


def warnings_of(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if ": warning: " in line]


def csv_rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def example(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# --- refused -------------------------------------------------------------------------------------
def test_a_step_larger_than_the_run_is_refused_naming_dt():
    line = refused(cli("run", "--stop", 0.5, "--dt", 1), "parameter --dt = 1.0",
                   "--dt <= --stop = 0.5")
    assert "--stop 0.5" not in line      # only the value at fault is named


def test_dt_zero_names_only_dt():
    line = refused(cli("run", "--dt", 0), "parameter --dt = 0.0", "finite and > 0")
    assert "--stop" not in line


def test_a_run_that_would_end_short_of_stop_is_refused():
    # 1 / 0.3 = 3.33 steps: the grid would end at 0.9 s (the run never reached t = 1)
    line = refused(cli("run", "--stop", 1, "--dt", 0.3), "--dt = 0.3", "whole number of steps",
                   "end at 0.9 s")
    assert "--stop = 0.9" in line


def test_a_run_that_would_not_fit_in_memory_is_refused_before_allocating():
    # 1e9 s at 1 ms: 1e12 + 1 points; the estimate is RUN_BYTES_PER_POINT a point
    from plate3dof.validity import RUN_BYTES_PER_POINT

    line = refused(cli("run", "--stop", 1e9), "parameter --stop = 1000000000.0",
                   "1,000,000,000,001 points", "half the physical memory", "use --stop <=")
    need = (10 ** 12 + 1) * RUN_BYTES_PER_POINT / 2 ** 40
    assert f"{need:.3g} TiB" in line
    assert "MemoryError" not in line


def test_memory_rule_in_the_library_says_what_to_change():
    from plate3dof.validity import check_memory

    check_memory(1000, 100.0, stop=1.0, dt=1e-3, limit=1e6)        # 1e5 bytes: fits
    with pytest.raises(ParameterError) as e:
        check_memory(10 ** 6 + 1, 100.0, stop=1000.0, dt=1e-3, limit=1e6)
    assert e.value.parameter == "stop"
    # the largest run that fits: 1e6 / 100 = 10000 points, 9999 steps of 1 ms
    assert "use stop <= 9.999 at this dt" in str(e.value)


def test_a_speed_past_any_vehicle_is_refused_naming_speed():
    line = refused(cli("ride", "--speed", "1e6"), "parameter --speed = 1000000.0", "<= 170 m/s")
    assert "n_harmonics" not in line                    # not a parameter the user never set
    refused(cli("ride", "--plate", "M5", "--speed", 1000), "--speed = 1000.0")
    refused(cli("ride", "--kmh", "--speed", 700), "--speed = 700.0", "<= 612 km/h")


def test_a_resolution_past_the_limit_is_refused_naming_speed():
    """A lightly damped plate at 100 m/s: 8 bands across the narrowest half-power width
    2 zeta f need more than the sources' 100 000 harmonics."""
    sets = [f"b{j}=0.5" for j in range(1, 5)]
    p = lab_plate("M5").replace(b1=0.5, b2=0.5, b3=0.5, b4=0.5)
    m = modes(p)
    width = float(np.min(2 * m.damping_ratio * m.natural_hz))
    need = 8 * 100.0 * (2.83 - 0.011) / width
    assert need > 100_000
    args = ["ride", "--plate", "M5", "--speed", 100] + [a for s in sets for a in ("--set", s)]
    refused(cli(*args), "parameter --speed = 100.0", "100,000", "lower the speed")


def test_ride_options_are_named_as_given():
    """(Not listed in the issue.) --limit and --duration refused under their own names, not
    the library's `level` and `duration` arguments."""
    line = refused(cli("ride", "--limit", "nan"), "parameter --limit = nan")
    assert "level" not in line
    refused(cli("ride", "--duration", "0"), "parameter --duration = 0.0")
    refused(cli("ride", "--speed", "1:5:0"), "--speed '1:5:0'")


def test_unilateral_contact_refuses_a_hanging_plate():
    from plate3dof.validity import static_load_flags

    p = lab_plate("M0").replace(ex=0.9)
    assert [f.code for f in static_load_flags(p)] == ["static_load"]
    with pytest.raises(ParameterError, match="unilateral contact cannot pull"):
        static_load_flags(p, unilateral=True)
    assert static_load_flags(lab_plate("M0"), unilateral=True) == []


def test_unknown_plate_and_unknown_source_case_answer_alike():
    a = refused(cli("run", "--plate", "NOPE"), "NOPE")
    b = refused(cli("run", "--source-set", "case=NOPE"), "NOPE")
    assert a.endswith("(see plate3dof run --help)") and b.endswith("(see plate3dof run --help)")


# --- flagged ---------------------------------------------------------------------------------------
def test_coarse_sampling_is_flagged_and_the_peak_is_indeed_missed(tmp_path):
    r = cli("run", "--stop", 1, "--dt", 0.05, "--source-set", "amplitude=0.005", "--out",
            tmp_path / "r.csv")
    assert r.returncode == 0, r.stderr
    (line,) = warnings_of(r.stderr)
    f3 = float(np.max(modes(lab_plate("M0")).natural_hz))          # 11.41 Hz (docs/model.md)
    assert "coarse_sampling" in line and f"{f3:.4g} Hz" in line
    assert f"dt <= {1 / f3 / 10:.3g} s" in line
    rows = csv_rows(tmp_path / "r.csv")
    assert "coarse_sampling" in rows[0]["warnings"] and all(r["warnings"] == "" for r in rows[1:])
    # the flag is right: the peak at 0.05 s is well below the peak at the step it advises
    fine = cli("run", "--stop", 1, "--dt", 0.005, "--source-set", "amplitude=0.005")
    assert warnings_of(fine.stderr) == []
    peak = lambda out: float(next(l for l in out.splitlines() if "peak_w" in l).split()[2])  # noqa: E731
    assert peak(r.stdout) < 0.9 * peak(fine.stdout)


def test_a_static_load_below_zero_is_flagged_with_the_hand_statics():
    """T 0.9 m ahead on the symmetric M0 (four equal springs at x = +-0.45 m): Q0 = m g / 4 +
    m g ex X_j / sum X^2 = 118.7 + 237.4 (front) and 118.7 - 237.4 (rear)."""
    r = cli("modes", "--set", "ex=0.9")
    assert r.returncode == 0, r.stderr
    (line,) = warnings_of(r.stderr)
    mg = 48.4 * 9.81
    rear = mg / 4 - mg * 0.9 * 0.45 / (4 * 0.45 ** 2)
    assert "static_load" in line and f"Q0_2 = {rear:.4g} N" in line and f"Q0_3 = {rear:.4g} N" in line
    assert "Q0_1" not in line                               # the front carries 356.1 N


def test_an_amplitude_in_the_wrong_unit_is_flagged():
    # 5 cm: above the static deflection, below a kerb (5, mm typed as m, is refused: sources.md)
    r = cli("run", "--stop", 0.5, "--source-set", "amplitude=0.05")
    assert r.returncode == 0, r.stderr
    line, tension = warnings_of(r.stderr)     # and what it did: every wheel load below 0
    assert ": warning: contact_tension: Q1 at t = " in tension
    # the largest static spring deflection of M0: m g / 4 / k = 5.94 mm
    assert "amplitude" in line and f"{48.4 * 9.81 / 4 / 20000 * 1e3:.3g} mm" in line
    assert "metres" in line
    ok = cli("run", "--stop", 0.5, "--source-set", "amplitude=0.005")
    assert warnings_of(ok.stderr) == []
    mm = cli("run", "--stop", 0.5, "--source-set", "amplitude=5")
    assert mm.returncode == 2 and "|amplitude mask1| <= 0.2 m" in mm.stderr


def test_a_run_shorter_than_one_period_is_flagged():
    """(Not listed in the issue.) 0.1 s is less than a period of M0's bounce, 6.47 Hz."""
    r = cli("run", "--stop", 0.1, "--source-set", "amplitude=0.005")
    (line,) = warnings_of(r.stderr)
    f1 = float(np.min(modes(lab_plate("M0")).natural_hz))
    assert "short_run" in line and f"({1 / f1:.4g} s)" in line


def test_a_track_band_below_the_modes_is_flagged_and_extending_it_as_told_clears_it():
    from plate3dof.ride import ride_table

    p = lab_plate("M5")
    r = cli("ride", "--plate", "M5", "--speed", 2)
    (line,) = warnings_of(r.stderr)
    assert "track_band" in line and "5.66 Hz" in line     # 2 m/s x 2.83 cycles/m
    n_max = float(line.split("n_max >= ")[1].split()[0])
    # the advice: the top mode and two half-power half-widths above it, met at 2 m/s
    m = modes(p)
    i = int(np.argmax(m.natural_hz))
    assert n_max == pytest.approx(m.natural_hz[i] * (1 + 2 * m.damping_ratio[i]) / 2, rel=2e-3)
    short = ride_table(p, "iso8608", [2.0], {"T": (0.0, 0.0)})[0]
    full = ride_table(p, "iso8608", [2.0], {"T": (0.0, 0.0)}, {"n_max": n_max * 1.001})[0]
    assert short["warnings"].startswith("track_band") and "track_band" not in full["warnings"]
    assert full["rms_ddwA"] > 2 * short["rms_ddwA"]       # the resonance the cut band missed
    # and with it the unloading the cut band hid: class C at 2 m/s lifts the wheels
    assert "expected_max_unload" in full["warnings"] and full["expected_max_unload"] > 1


def test_an_expected_unloading_past_one_is_flagged_in_the_ride_table(tmp_path):
    r = cli("ride", "--plate", "M5", "--speed", 10, "--track-set", "road_class=C",
            "--csv", tmp_path / "ride.csv")
    (line,) = warnings_of(r.stderr)
    assert "amplitude" in line and "expected_max_unload" in line
    (row,) = csv_rows(tmp_path / "ride.csv")
    assert float(row["expected_max_unload"]) > 1 and "expected_max_unload" in row["warnings"]


def test_a_long_run_shows_a_progress_bar(monkeypatch, capsys):
    import plate3dof.validity as validity

    monkeypatch.setattr(validity, "PROGRESS_POINTS", 100)
    assert main(["run", "--stop", "0.5", "--source-set", "amplitude=0.005"]) == 0
    assert "501/501" in capsys.readouterr().err           # every point counted
    monkeypatch.setattr(validity, "PROGRESS_POINTS", 10 ** 6)
    assert main(["run", "--stop", "0.5", "--source-set", "amplitude=0.005"]) == 0
    assert "501/501" not in capsys.readouterr().err


def test_a_sweep_table_shows_its_flagged_run(tmp_path):
    from plate3dof.sweep import read_table, run_local, sweep_from_dict, write_table

    sw = sweep_from_dict({"stop_time": 0.5, "base": {"plate": "M0"},
                          "vary": {"source.amplitude": [0.005, 0.05]}}, "s.toml")
    files = write_table(run_local(sw), tmp_path / "t.csv")
    rows = read_table(files[0])
    assert rows[0]["warnings"] == "" and rows[1]["warnings"].startswith("amplitude")
    assert rows[1]["liftoff"] is True         # the flag beside what the run computed


# --- none of the project's own valid runs is flagged ----------------------------------------------
# the paper's own cases whose 5 mm step unloads a support below 0 (docs/model.md lists them):
# published as they are, flagged contact_tension in the tables; no other run may be flagged
PAPER_LIFTOFF_RUNS = {f"{r}_undamped" for r in (
    "M0_E4", "M1_E0", "M1_E1", "M1_E2", "M1_E4", "M1_E5", "M2_E0", "M2_E2", "M2_E4", "M2_E5",
    "M3_E0", "M3_E2", "M4_E4", "M5_E0", "M5_E2", "M5_E5")}


def test_only_the_paper_runs_docs_list_lift_off_and_they_are_flagged():
    """The paper matrix as examples/paper_matrix.py tables it (the input flags and, after the
    run, validity.liftoff_flags): exactly the 16 runs docs/model.md names carry a flag, each
    contact_tension alone, and exactly those have a wheel load below 0 in the closed form of
    eq. 11 (the reference: modal, not the stepper the flags read)."""
    from plate3dof import simulate_closed_form, time_grid
    from plate3dof.batch import simulate_batch
    from plate3dof.report import scenario_flags
    from plate3dof.scenarios import paper_matrix
    from plate3dof.validity import liftoff_flags, warnings_cell

    t = time_grid(2.0, 1e-3)                 # examples/paper_matrix.py's grid, the SSP's too
    runs = paper_matrix()
    res = simulate_batch([sc.params for sc in runs], np.stack([sc.excitation.h(t) for sc in runs]),
                         np.stack([sc.excitation.dh(t) for sc in runs]), 1e-3,
                         outputs=["Q1", "Q2", "Q3", "Q4"], keep_states=False)
    cells, below = {}, set()
    for i, sc in enumerate(runs):
        cells[sc.name] = " | ".join(filter(None, (scenario_flags(sc, t), warnings_cell(
            liftoff_flags({f"Q{j}": res[f"Q{j}"][i] for j in range(1, 5)}, t)))))
        ref = simulate_closed_form(sc.params, sc.excitation, t)
        if min(ref[f"Q{j}"].min() for j in range(1, 5)) < 0:
            below.add(sc.name)
    flagged = {n for n, c in cells.items() if c}
    assert flagged == PAPER_LIFTOFF_RUNS == below
    assert all(c.startswith("contact_tension: Q") and " | " not in c for c in cells.values() if c)
    docs = (ROOT / "docs" / "model.md").read_text()
    assert all(n.removesuffix("_undamped") in docs for n in PAPER_LIFTOFF_RUNS)
    assert "16 of the 72 runs" in docs


def _first_tension(ref) -> tuple[int, float, dict[int, float]]:
    """From a reference run: the support whose Q_j is below 0 first, that time, and the least
    Q_j of every support that went below 0."""
    Q = np.column_stack([ref[f"Q{j}"] for j in range(1, 5)])
    k = int(np.argmax((Q < 0).any(axis=1)))
    j = int(np.argmax(Q[k] < 0)) + 1
    return j, float(ref.t[k]), {i + 1: float(Q[:, i].min()) for i in range(4) if Q[:, i].min() < 0}


def test_a_linear_run_that_lifts_off_is_flagged_everywhere_with_the_closed_forms_numbers(tmp_path):
    """M5, undamped, E2 at the paper's 5 mm: the closed form (eq. 11) has Q3 below 0 first at
    0.043 s, least -38.0 N. The CLI's warning line, its CSV warnings cell, Result.liftoff_flags()
    and a sweep's warnings column all say contact_tension with that support, time and least
    load; the damped plate keeps every wheel on the ground (closed form) and is not flagged."""
    from plate3dof import simulate_closed_form, simulate_exact, time_grid
    from plate3dof.scenarios import excitation_case
    from plate3dof.sweep import run_local, sweep_from_dict

    p, ex = lab_plate("M5", damped=False), excitation_case("E2", 0.005)
    t = time_grid(1.0, 1e-3)
    j, t0, least = _first_tension(simulate_closed_form(p, ex, t))
    assert (j, least[j] < -30) == (3, True)
    expect = (f"contact_tension: Q{j} at t = {t0:.6g} s (for ",
              "".join(f", min Q{i} = {q:.4g} N" for i, q in sorted(least.items())) + "): ")
    r = cli("run", "--plate", "M5", "--undamped", "--source-set", "case=E2", "--source-set",
            "amplitude=0.005", "--stop", 1, "--out", tmp_path / "r.csv")
    assert r.returncode == 0, r.stderr
    (line,) = warnings_of(r.stderr)
    text = line.partition(": warning: ")[2]
    assert text.startswith(expect[0]) and expect[1] in text, (text, expect)
    assert csv_rows(tmp_path / "r.csv")[0]["warnings"] == text
    assert "liftoff = True" in r.stdout
    (flag,) = simulate_exact(p, ex.h(t), ex.dh(t), 1e-3).liftoff_flags()
    assert str(flag) == text
    rows = run_local(sweep_from_dict({"stop_time": 1.0, "base": {"plate": "M5", "source": {
        "kind": "heaviside", "case": "E2", "amplitude": 0.005}}, "vary": {"damped": [False, True]}},
        "s.toml"))
    assert rows[0]["warnings"] == text
    assert rows[1]["warnings"] == "" and rows[1]["min_Q"] > 0
    damped = simulate_closed_form(lab_plate("M5"), ex, t)
    assert min(damped[f"Q{i}"].min() for i in range(1, 5)) > 0


def test_the_defaults_run_clean(tmp_path):
    """Bare `plate3dof run` (E0, now the paper's 5 mm), bare `run --source iso8608` and bare
    `ride` (the lab plate's road, ISO 8608 class A) print no warning and leave the CSV's warnings
    empty; the bare run keeps contact in the closed form too (the default 1 cm lifted every
    wheel: min Q -16.7 N), and excitation_case's default step is the paper's 5 mm, not 1 m."""
    from plate3dof import simulate_closed_form, time_grid
    from plate3dof.scenarios import EXCITATION_CASES, excitation_case

    r = cli("run", "--out", tmp_path / "r.csv")
    assert r.returncode == 0 and warnings_of(r.stderr) == [], r.stderr
    rows = csv_rows(tmp_path / "r.csv")
    assert all(row["warnings"] == "" for row in rows)
    assert float(rows[-1]["h1"]) == 0.005
    ref = simulate_closed_form(lab_plate("M0"), excitation_case("E0", 0.005), time_grid(2.0, 1e-3))
    assert min(ref[f"Q{j}"].min() for j in range(1, 5)) > 0
    for args in (("run", "--source", "iso8608"), ("ride",)):
        r = cli(*args)
        assert r.returncode == 0 and warnings_of(r.stderr) == [], (args, r.stderr)
    assert "class A" in cli("ride").stdout
    assert np.array_equal(excitation_case("E3").h(1.0), 0.005 * np.array(EXCITATION_CASES["E3"]))


SHIPPED_SWEEPS = ("sweep_lab_supports", "sweep_road_speed", "sweep_random_load", "sweep_supports_fmu")


@pytest.mark.parametrize("name", SHIPPED_SWEEPS)
def test_the_shipped_sweep_examples_run_clean(name):
    """Each shipped sweep with its own parameters, by the batch solver (sweep_supports_fmu's
    FMUs give the library's numbers to 1e-12, tests/test_sweep.py; sweep_random_load every
    fifth of its 200 drawn plates): every run succeeds with an empty warnings column. Where the
    closed form applies (the Heaviside sweeps) it confirms every wheel load stays above 0."""
    from plate3dof import simulate_closed_form, time_grid
    from plate3dof.scenarios import excitation_case
    from plate3dof.sweep import load_sweep, plate_params, run_batch_chunk

    sweep = load_sweep(ROOT / "examples" / f"{name}.toml")
    items = list(enumerate(sweep.runs()))
    if name == "sweep_random_load":
        items = items[::5]
    rows = run_batch_chunk(sweep, items)
    assert [r["status"] for r in rows] == ["ok"] * len(items)
    assert [(r["run"], r["warnings"]) for r in rows if r["warnings"]] == []
    assert all(r["min_Q"] > 0 for r in rows)
    if name in ("sweep_lab_supports", "sweep_supports_fmu"):
        t = time_grid(sweep.stop_time, sweep.step_size)
        for _, varied in items:
            sc = sweep.scenario(varied)
            ex = excitation_case(sc["source"]["case"], sc["source"]["amplitude"])
            ref = simulate_closed_form(plate_params(sc), ex, t)
            assert min(ref[f"Q{j}"].min() for j in range(1, 5)) > 0, varied


def test_the_wagon_and_road_examples_have_no_flag():
    from plate3dof.cosim.ssp_packages import WAGON_RUNS, WAGON_STEP, wagon_set
    from plate3dof.profiles import SOURCES
    from plate3dof.simulate import time_grid
    from plate3dof.validity import run_flags
    from plate3dof.vehicles import wagon

    p = wagon()
    for run in WAGON_RUNS:                   # examples/railway_wagon.py's runs, on their grid
        t = time_grid(run.stop_time, WAGON_STEP)
        h = SOURCES[run.source].build({k: v for k, v in wagon_set(run).values.items()
                                       if k in {x.name for x in SOURCES[run.source].parameters}}).h(t)
        assert run_flags(p, WAGON_STEP, run.stop_time, run.source, h, True) == [], run.name
    road = example("road_and_wedge")
    for name, (spec, params, stop, on_inputs) in road.RUNS.items():
        t = time_grid(stop, 1e-3)
        prof = spec.build(params)
        h = prof.h(t)
        kind = next(k for k, v in SOURCES.items() if v is spec)
        assert run_flags(lab_plate("M5"), 1e-3, stop, kind, h, on_inputs) == [], name
        # and what the run does, the example's library reference: every wheel load above 0
        from plate3dof import ExactStepper, simulate_exact

        state = ExactStepper(lab_plate("M5")).on_inputs(h[0]) if on_inputs else None
        res = simulate_exact(lab_plate("M5"), h, prof.dh(t), 1e-3, state=state)
        assert res.liftoff_flags() == [] and min(res[f"Q{j}"].min() for j in range(1, 5)) > 0, name


def test_the_ride_example_has_no_flag():
    from plate3dof.ride import ride_table
    from plate3dof.vehicles import KMH, wagon

    ex = example("ride_wagon")
    p = wagon()
    for spectrum in ("FRA4", "GERMAN_LOW"):
        rows = ride_table(p, "rail", ex.SPEEDS_KMH * KMH, ex.wagon_points(p), {"spectrum": spectrum})
        assert [r["warnings"] for r in rows if r["warnings"]] == [], spectrum
    rows = ride_table(lab_plate("M5"), "iso8608", ex.LAB_SPEEDS, {"T": (0.0, 0.0)},
                      {"road_class": "A"})
    assert [r["warnings"] for r in rows if r["warnings"]] == []


def test_contact_flags_read_the_recorded_contact_outputs():
    """validity.contact_flags on hand-made recordings (1 ms grid): a linear wheelset whose N_R
    dips below 0 at 0.005 s for 2 ms is flagged contact_tension at that time, even where its
    contact_lost was not recorded; a linear plate whose liftoff stays false is not; a
    unilateral wheelset is judged by its contact flags (open from 0.004 s, 2.5 ms of flight),
    not by its linear N (below 0 while it flies); another component's columns say nothing."""
    from plate3dof.validity import contact_flags, contact_outputs

    t = 1e-3 * np.arange(11)
    N = np.full(11, 5e4)
    N[5:7] = -2e3
    closed = np.ones(11)
    closed[4:7] = 0
    cols = {"front.N_L": np.full(11, 6e4), "front.N_R": N, "plate.liftoff": np.zeros(11),
            "plate.contact1": np.ones(11), "rear.N_L": N, "rear.contact_L": closed,
            "rear.contact_lost": (N < 0).astype(float), "rear.t_flight_L": np.where(t > 4e-3, 2.5e-3, 0.0),
            "track.h1": -np.ones(11)}
    flags = contact_flags(cols, t, {"rear": True, "plate": False})
    assert [f.code for f in flags] == ["contact_tension", "liftoff"]
    assert flags[0].message.startswith("front.N_R at t = 0.005 s (for 2 ms of the recorded samples, "
                                       "min N_R = -2000 N)")
    assert flags[1].message.startswith("rear.contact_L at t = 0.004 s: a unilateral contact lifted "
                                       "off (2.5 ms off in all)")
    assert contact_flags({k: v for k, v in cols.items() if k.startswith(("plate", "track"))}, t) == []
    assert contact_outputs(["w", "liftoff", "N_L", "contact_R", "t_flight3", "n_liftoff_L", "Q1", "F1"]) == [
        "liftoff", "N_L", "contact_R", "t_flight3", "n_liftoff_L", "Q1"]
