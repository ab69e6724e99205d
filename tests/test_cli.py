"""The `plate3dof` console script end to end, as a user runs it (subprocesses)."""
import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from plate3dof import lab_plate, simulate_closed_form, time_grid
from plate3dof.report import key_figures
from plate3dof.scenarios import excitation_case
from support.messages import one_clear_line

EXE = Path(sys.executable).with_name("plate3dof")   # the console script of pyproject.toml
PNG = b"\x89PNG\r\n\x1a\n"


def cli(*args, cwd=None, ok=True) -> subprocess.CompletedProcess:
    r = subprocess.run([str(EXE), *map(str, args)], capture_output=True, text=True, cwd=cwd,
                       timeout=300)
    if ok:
        assert r.returncode == 0, r.stderr
    return r


def _read(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    return {h: np.array([float(r[i]) for r in rows[1:]]) for i, h in enumerate(rows[0])
            if h != "warnings"}


def test_help_on_every_command():
    top = cli("--help").stdout
    for cmd in ("build", "run", "sweep", "modes", "plot"):
        assert cmd in top
    assert "--scheduler" in cli("sweep", "--help").stdout
    assert "--ssp" in cli("run", "--help").stdout
    assert "--plate" in cli("modes", "--help").stdout
    assert "--x" in cli("plot", "--help").stdout
    assert "--no-ssp" in cli("build", "--help").stdout


def test_modes_prints_the_published_lab_plate_numbers():
    """docs/model.md: 6.47 Hz bounce, 10.53 Hz pitch, 11.41 Hz roll; zeta 0.152, 0.248, 0.269;
    118.70 N static load a support."""
    out = cli("modes", "--plate", "M0").stdout
    rows = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 8 and parts[0] in "123":
            rows[parts[7]] = (float(parts[1]), float(parts[3]))
    assert rows.keys() == {"bounce", "pitch", "roll"}
    for dof, (f, z) in (("bounce", (6.47, 0.152)), ("pitch", (10.53, 0.248)), ("roll", (11.41, 0.269))):
        assert abs(rows[dof][0] - f) <= 0.005 and abs(rows[dof][1] - z) <= 0.0005, (dof, rows[dof])
    assert "118.70, 118.70, 118.70, 118.70" in out
    # and an undamped plate has zero damping ratios
    und = cli("modes", "--plate", "M3", "--undamped").stdout
    zetas = [float(l.split()[3]) for l in und.splitlines() if l.split()[:1] in (["1"], ["2"], ["3"])]
    assert zetas == [0.0, 0.0, 0.0]


def test_run_writes_the_closed_form_solution_and_figures(tmp_path):
    r = cli("run", "--plate", "M5", "--source-set", "case=E3", "--source-set", "amplitude=0.02",
            "--stop", 0.4, "--dt", 1e-3, "--out", tmp_path / "r.csv", "--plot", tmp_path / "r.png")
    cols = _read(tmp_path / "r.csv")
    t = time_grid(0.4, 1e-3)
    np.testing.assert_allclose(cols["time"], t, rtol=0, atol=1e-15)
    ref = simulate_closed_form(lab_plate("M5"), excitation_case("E3", 0.02), t)  # paper eq. 11
    for n in ("w", "phi_x", "phi_y", "w1", "Q3"):
        scale = np.abs(ref[n]).max()
        assert np.abs(cols[n] - ref[n]).max() <= 1e-9 * scale, n
    printed = {k.strip(): v.strip() for k, v in
               (l.split(" = ") for l in r.stdout.splitlines() if " = " in l)}
    figs = key_figures(cols)
    # printed in the tables' unit (mm), from the closed form's figures in m
    assert printed["peak_w"].split()[1] == "mm"
    assert math.isclose(float(printed["peak_w"].split()[0]), 1e3 * figs["peak_w"], rel_tol=1e-5)
    assert printed["liftoff"] == str(figs["liftoff"])
    for f in (tmp_path / "r.png", tmp_path / "r_loads.png"):
        assert f.read_bytes()[:8] == PNG
        assert f"wrote {f}" in r.stdout          # every file written is named
    cli("plot", tmp_path / "r.csv", "--out", tmp_path / "again.png")
    assert (tmp_path / "again.png").read_bytes()[:8] == PNG


def test_run_errors_are_one_clear_line(tmp_path):
    # one rule (docs/cli.md): whatever the user gave that is refused exits 2
    one_clear_line(cli("run", "--set", "Jx=-1", ok=False), 2, "plate3dof run: error:",
                   "parameter Jx = -1.0 breaks the rule")
    one_clear_line(cli("run", "--plate", "M9", ok=False), 2, "M9", "M0, M1")
    one_clear_line(cli("run", "--source", "sine", ok=False), 2, "'sine' unknown")
    one_clear_line(cli("run", "--frobnicate", ok=False), 2, "unrecognized arguments: --frobnicate",
                   "plate3dof run --help")
    one_clear_line(cli("run", "--set", "k1", ok=False), 2, "NAME=VALUE")
    one_clear_line(cli("run", "--ssp", tmp_path / "none.ssp", ok=False), 2, "not found")
    one_clear_line(cli("plot", tmp_path / "none.csv", ok=False), 2, "not found")
    one_clear_line(cli(ok=False), 2, "plate3dof: error:")


def test_wrong_units_refused_and_a_short_track_flagged(tmp_path):
    """Issue 34 item 3: a CSV in mm ran (rms acceleration 642 m/s^2, exit 0), v = 1e6 m/s ran
    (ride refuses it), a 10 m table driven 50 m was held flat without a word."""
    from plate3dof.profiles import example_csv_path, read_table

    d = read_table(example_csv_path()).tolist()
    mm, short = tmp_path / "mm.csv", tmp_path / "short.csv"
    mm.write_text("distance,left,right\n" + "\n".join(f"{x!r},{l * 1e3!r},{r * 1e3!r}" for x, l, r in d))
    short.write_text("\n".join(f"{x!r},{l!r},{r!r}" for x, l, r in d if x <= 10.0))
    one_clear_line(cli("run", "--source", "csv", "--source-set", f"file={mm}", ok=False), 2,
                   "plate3dof run: error: parameter file = 'left = 2.522 at distance 0.0' breaks the "
                   "rule: |left| <= 0.2 m", "most likely in mm")
    one_clear_line(cli("run", "--source", "iso8608", "--source-set", "v=1e6", ok=False), 2,
                   "parameter v = 1000000.0 breaks the rule: v <= 170 m/s", "3.6e+06 km/h")
    one_clear_line(cli("run", "--source", "harmonic", "--source-set", "amplitude_left=5", ok=False),
                   2, "parameter amplitude_left = 5.0 breaks the rule: |amplitude_left| <= 0.2 m")
    out = tmp_path / "short_run.csv"
    r = cli("run", "--source", "csv", "--source-set", f"file={short}", "--source-set", "v=10",
            "--stop", "5", "--out", out)
    assert "warning: track_length: the track table ends at 10 m, the run drives to 50.45 m" in r.stderr
    with out.open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert "track_length" in rows[0]["warnings"]
    # past the table the heights are held at its end values: what the flag says
    t = np.array([float(row["time"]) for row in rows])
    h1 = np.array([float(row["h1"]) for row in rows])
    end = [row for row in d if row[0] <= 10.0][-1]
    assert end[0] == 10.0 and np.all(h1[t >= (10.0 - 0.45) / 10.0] == end[1])   # support 1: left
    assert "track_length" not in cli("run", "--source", "csv").stderr   # the 200 m table, 10 m


SWEEP = """\
name = "cli_test"
method = "batch"
stop_time = 0.3
step_size = 0.001

[base]
plate = "M2"
source = { kind = "heaviside", case = "E1", amplitude = 0.006 }

[vary]
k3 = [15000.0, 25000.0, -1.0]
"source.case" = ["E1", "E2"]
"""


def test_sweep_writes_the_table_and_plots_it(tmp_path):
    (tmp_path / "s.toml").write_text(SWEEP)
    r = cli("sweep", tmp_path / "s.toml", "--workers", 2, "--out", tmp_path / "t.csv", "--no-progress")
    assert "6 runs, 4 ok, 2 failed" in r.stdout
    with (tmp_path / "t.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["ok"] * 4 + ["failed"] * 2
    assert all(r["error"] == "parameter k3 = -1.0 breaks the rule: k3 >= 0" for r in rows[4:])
    t = time_grid(0.3, 1e-3)
    for row in rows[:4]:   # each against the closed form of its own scenario
        p = lab_plate("M2").replace(k3=float(row["k3"]))
        ref = key_figures(simulate_closed_form(p, excitation_case(row["source.case"], 0.006), t))
        for k, unit, scale in (("peak_w", "mm", 1e3), ("min_Q", "N", 1.0), ("max_Q", "N", 1.0),
                               ("rms_ddw", "m/s2", 1.0)):   # the tables' units (mm, as plotted)
            assert math.isclose(float(row[f"{k} [{unit}]"]), scale * ref[k], rel_tol=1e-9), k
    assert (tmp_path / "t.parquet").is_file()
    cli("plot", tmp_path / "t.csv")
    assert (tmp_path / "t.png").read_bytes()[:8] == PNG


def test_bad_sweep_file_is_one_clear_line_and_non_zero(tmp_path):
    (tmp_path / "bad.toml").write_text(SWEEP.replace('k3 = [', 'k33 = ['))
    line = one_clear_line(cli("sweep", tmp_path / "bad.toml", ok=False), 2, "vary.k33")
    assert line.startswith("plate3dof sweep: error: ")
    (tmp_path / "broken.toml").write_text("method = \n")
    one_clear_line(cli("sweep", tmp_path / "broken.toml", ok=False), 2, "not valid TOML")
    one_clear_line(cli("sweep", tmp_path / "missing.toml", ok=False), 2, "not found")


def test_build_then_run_through_the_fmus_and_the_ssp(tmp_path):
    """`build` writes the FMUs and SSPs; `run --method fmu` (plate + source FMUs) and
    `run --ssp` give what the library's exact stepper gives for the same scenario."""
    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd

    from plate3dof import PlateParams, simulate_exact
    from plate3dof.cosim.ssp import resolve
    from plate3dof.outputs import OUTPUT_NAMES, peak_relative_errors
    from plate3dof.params import PARAMETER_NAMES
    from plate3dof.profiles import SOURCES
    from plate3dof.variables import PLATE_VARIABLES

    from plate3dof.fmu_build.toolchain import host_platform

    # --native takes a platform list as build_native does (here the host's name)
    out = cli("build", "--out", tmp_path / "b", "--native", host_platform()).stdout
    fmus = sorted((tmp_path / "b" / "fmu").glob("*.fmu"))
    ssps = sorted((tmp_path / "b" / "ssp").glob("*.ssp"))
    # the plate and each source: one pythonfmu FMU, one native FMI 2.0 and one FMI 3.0 FMU;
    # the two wheelsets (force- and motion-coupled): native FMI 2.0 and 3.0 only
    assert len(fmus) == 3 * (1 + len(SOURCES)) + 4 and ssps
    assert {s.stem for s in ssps} == {"paper_matrix", "railway_wagon", "paper_matrix_native",
                                      "railway_wagon_native", "vehicle_system_native",
                                      "vehicle_system_motion_native"}
    assert all(f"FMU  {f.stem}" in out for f in fmus) and all(f"SSP  {s.stem}" in out for s in ssps)
    names = {v.name for v in read_model_description(str(tmp_path / "b" / "fmu" / "Plate3dofPlate.fmu")).modelVariables}
    assert {v.name for v in PLATE_VARIABLES} <= names
    for s in ssps:
        read_ssd(str(s))   # fmpy reads (and validates) every package

    # the FMUs in co-simulation against the library, harmonic track at 12 m/s
    args = ["--plate", "M4", "--source", "harmonic", "--source-set", "v=12", "--source-set",
            "amplitude_left=0.004", "--stop", 0.3]
    cli("run", *args, "--method", "fmu", "--fmu-dir", tmp_path / "b" / "fmu", "--out", tmp_path / "f.csv")
    cli("run", *args, "--out", tmp_path / "l.csv")
    f, l = _read(tmp_path / "f.csv"), _read(tmp_path / "l.csv")
    y = lambda c: np.column_stack([c[n] for n in OUTPUT_NAMES])   # noqa: E731
    assert max(peak_relative_errors(y(f), y(l), 0.5).values()) <= 1e-12

    # an .ssp: its bound parameters and source, against the exact stepper on the same profile
    ssp = next(s for s in ssps if s.stem == "paper_matrix")
    cli("run", "--ssp", ssp, "--out", tmp_path / "s.csv", "--plot", tmp_path / "s.png")
    s = _read(tmp_path / "s.csv")
    r = resolve(ssp)
    plate = next(k for k, (path, _) in r.components.items() if path.endswith("Plate3dofPlate.fmu"))
    p = PlateParams.from_dict({k: v for k, v in r.components[plate][1].items() if k in PARAMETER_NAMES})
    (path, vals), = [c for k, c in r.components.items() if k != plate]
    spec = next(sp for sp in SOURCES.values() if path.endswith(f"{sp.model_name}.fmu"))
    prof = spec.build(vals)
    ref = simulate_exact(p, prof.h(s["time"]), prof.dh(s["time"]), r.step_size)
    ys = np.column_stack([s[f"{plate}.{n}"] for n in OUTPUT_NAMES])
    assert max(peak_relative_errors(ys, ref.y, 0.5).values()) <= 1e-12
    assert (tmp_path / "s.png").read_bytes()[:8] == PNG

    # the SSP's plate set by name and overridden (--plate, --set): the library on that plate
    cli("run", "--ssp", ssp, "--plate", "M5", "--set", "k1=25000", "--out", tmp_path / "s5.csv")
    s5 = _read(tmp_path / "s5.csv")
    ref5 = simulate_exact(lab_plate("M5").replace(k1=25000.0), prof.h(s5["time"]),
                          prof.dh(s5["time"]), r.step_size)
    ys5 = np.column_stack([s5[f"{plate}.{n}"] for n in OUTPUT_NAMES])
    assert max(peak_relative_errors(ys5, ref5.y, 0.5).values()) <= 1e-12
    one_clear_line(cli("run", "--ssp", ssp, "--set", "k1=-1", ok=False), 2, "k1 = -1.0")


def test_run_ssp_flags_a_wheel_that_lifts_and_not_one_that_stays(tmp_path, fmu_dir):
    """`run --ssp` reports the SSP runner's contact flags as it reports the library's flags
    (docs/cli.md "Results you can trust"): one warning line on stderr naming the component,
    the output and its first time, the flag in the CSV's warnings column, exit status 0. The
    wagon over the 10 mrad dipped joint with unilateral wheelsets lifts both wheelsets (the
    front one first, at the joint's first kink 2 m ahead: 0.072 s at 100 km/h, the rear one
    9 m later); with the linear contacts they pull; over the shipped 2 mrad joint nothing."""
    from support.lifting import lifting_ssp

    ssp = lifting_ssp(tmp_path / "lifting.ssp", {p.name: p for p in fmu_dir.glob("*.fmu")})
    lines = {}
    for variant in ("joint_unilateral", "joint_linear", "dipped_joint_100kmh"):
        out = tmp_path / f"{variant}.csv"
        r = cli("run", "--ssp", ssp, "--variant", variant, "--out", out)
        lines[variant] = [ln for ln in r.stderr.splitlines() if ln.startswith("plate3dof run: warning:")]
        with out.open(newline="") as f:
            rows = list(csv.reader(f))
        assert rows[1][rows[0].index("warnings")] == " | ".join(
            ln.partition("warning: ")[2] for ln in lines[variant])
    lifted, pulled = lines["joint_unilateral"], lines["joint_linear"]
    assert len(lifted) == 2 and all(": warning: liftoff: " in ln for ln in lifted)
    assert lifted[0].startswith("plate3dof run: warning: liftoff: front.contact_")
    assert lifted[1].startswith("plate3dof run: warning: liftoff: rear.contact_")
    t_front = float(lifted[0].split(" at t = ")[1].split(" s")[0])
    assert 2.0 / (100 / 3.6) <= t_front <= 2.0 / (100 / 3.6) + 2e-3
    assert len(pulled) == 2 and pulled[0].startswith(
        "plate3dof run: warning: contact_tension: front.contact_lost at t = ")
    assert lines["dipped_joint_100kmh"] == []


def test_wagon_on_run_and_modes():
    """--wagon as on `ride`: the modes are the wagon's, the run is the wagon's closed form."""
    from plate3dof import modes
    from plate3dof.vehicles import wagon

    out = cli("modes", "--wagon").stdout
    for f in modes(wagon()).natural_hz:
        assert f"{f:.3f}" in out or f"{f:.2f}" in out, (f, out)
    r = cli("run", "--wagon", "--source-set", "amplitude=0.01", "--stop", 1)
    t = time_grid(1.0, 1e-3)
    ref = key_figures(simulate_closed_form(wagon(), excitation_case("E0", 0.01), t))
    printed = float(next(l for l in r.stdout.splitlines() if "peak_w" in l).split()[2])
    assert math.isclose(printed, 1e3 * ref["peak_w"], rel_tol=1e-5)
    one_clear_line(cli("run", "--wagon", "--plate", "M5", ok=False), 2, "--wagon")


def test_build_refuses_an_unknown_platform():
    one_clear_line(cli("build", "--native", "x86_64-linux,vax-vms", ok=False), 2,
                   "--native 'x86_64-linux,vax-vms'", "aarch64-darwin")


def test_plot_takes_the_main_jobs_own_tables(tmp_path):
    """The paper matrix's results.csv and a ride table (headers with units) plot as they are."""
    from plate3dof.report import matrix_row, write_table
    from plate3dof.scenarios import paper_matrix

    t = time_grid(0.5, 1e-3)
    rows = [matrix_row(sc, key_figures(simulate_closed_form(sc.params, sc.excitation, t)), 0.0)
            for sc in paper_matrix()[:6]]
    write_table(rows, tmp_path / "results.csv")
    cli("plot", tmp_path / "results.csv")
    assert (tmp_path / "results.png").read_bytes()[:8] == PNG
    cli("ride", "--plate", "M5", "--speed", "6:12:3", "--track-set", "road_class=A",
        "--csv", tmp_path / "ride.csv")
    r = cli("plot", tmp_path / "ride.csv")
    assert f"wrote {tmp_path / 'ride.png'}" in r.stdout
    assert (tmp_path / "ride.png").read_bytes()[:8] == PNG


def test_run_unilateral_reports_what_the_contacts_transmit(tmp_path, fmu_dir):
    """docs/liftoff.md's run (support 1 of M3 drops 10 mm, --unilateral): the key figures are of
    what the contacts transmit, checked against the printed events (each opening and its
    landing): n_liftoff the number of openings, t_flight the longest flight of one support
    (the sum of its landing minus opening times), min_F 0 (a support flew), max_F the CSV's
    largest F_j; the linear indicator's min_Q is not shown. One warning, liftoff (no amplitude
    line saying the model does not lift); the plot title says unilateral; the library and the
    FMUs write the same columns in the same order."""
    from plate3dof.cli import build_parser
    from plate3dof.cli.run import _run_title

    args = ["run", "--plate", "M3", "--source-set", "case=E3", "--source-set", "amplitude=-0.01",
            "--stop", 0.3, "--unilateral"]
    r = cli(*args, "--out", tmp_path / "l.csv", "--plot", tmp_path / "l.png")
    events = [(float(ln.split(" = ")[1].split(" s")[0]), int(ln.split("element ")[1].split()[0]),
               ln.endswith("opens")) for ln in r.stdout.splitlines() if ln.startswith("event:")]
    flight, opened = {}, {}
    for t, j, opens in events:
        if opens:
            opened[j] = t
        else:
            flight[j] = flight.get(j, 0.0) + t - opened.pop(j)
    for j, t in opened.items():   # still in the air at the end
        flight[j] = flight.get(j, 0.0) + 0.3 - t
    printed = {k.strip(): v.split()[0] for k, v in
               (ln.split(" = ") for ln in r.stdout.splitlines() if " = " in ln and "event" not in ln)}
    assert "min_Q" not in printed and "liftoff" not in printed
    assert int(float(printed["n_liftoff"])) == sum(o for *_, o in events) == 2
    assert float(printed["t_flight"]) == pytest.approx(1e3 * max(flight.values()), abs=2e-3)
    cols = _read(tmp_path / "l.csv")
    assert float(printed["min_F"]) == 0.0
    assert float(printed["max_F"]) == pytest.approx(max(cols[f"F{j}"].max() for j in range(1, 5)),
                                                    rel=1e-5)
    warned = [ln for ln in r.stderr.splitlines() if ": warning: " in ln]
    assert len(warned) == 1 and ": warning: liftoff: contact1 at t = 0 s" in warned[0]
    assert "the model does not" not in r.stderr
    assert "unilateral" in _run_title(build_parser().parse_args(list(map(str, args))))
    assert (tmp_path / "l_loads.png").read_bytes()[:8] == PNG
    cli(*args, "--method", "fmu", "--fmu-dir", fmu_dir, "--out", tmp_path / "f.csv")
    with (tmp_path / "l.csv").open() as a, (tmp_path / "f.csv").open() as b:
        head_l, head_f = a.readline().strip().split(","), b.readline().strip().split(",")
    assert head_l == head_f
    names = [n for n in head_l if n[:-1] in ("contact", "F", "n_liftoff", "t_flight")]
    assert names == [f"{s}{j}" for s in ("contact", "F", "n_liftoff", "t_flight") for j in range(1, 5)]
