"""The .ssp archives run: by plate3dof's SSP runner, by the master directly, by
fmpy.ssp.simulate_ssp and by libcosim (libcosimpy), all giving the same numbers; and the
railway wagon's statics and unloading through its SSP."""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from plate3dof import PlateModel, simulate_exact, time_grid
from plate3dof.cosim.master import cosimulate
from plate3dof.cosim.ssp import (Component, ParameterSet, SSPError, SSPRunner, System,
                                 connect_by_name, fmpy_parameter_set, list_variants, pack_ssp,
                                 resolve, run_ssp, run_ssp_libcosim)
from plate3dof.cosim.ssp_packages import (WAGON_RUNS, WEDGE, build_ssps, plate_fmu_name, scenario,
                                          wagon_run)
from plate3dof.profiles.tables import HEAVISIDE
from plate3dof.scenarios import lab_plate
from plate3dof.variables import DEFAULT_PARAMS, INPUT_NAMES, PLATE_VARIABLES
from plate3dof.vehicles import TWIST_UNLOADING_LIMIT, static_wheel_loads, unloading_report, wagon

from test_ssp_writer import schemas_ok

COLS = ("w", "phi_x", "phi_y", "dw", "ddw", "w1", "Q1", "Q3", "unload2")
OUTPUTS = [f"plate.{c}" for c in COLS]


@pytest.fixture(scope="session")
def ssp_dir(fmu_dir: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ssp")
    build_ssps(fmu_dir, out)
    return out


@pytest.fixture(scope="session")
def runner(ssp_dir: Path):
    """One SSPRunner per archive for the session: FMU instances reused across the tests."""
    runners = {p.stem: SSPRunner(p) for p in ssp_dir.glob("*.ssp")}
    yield runners
    for r in runners.values():
        r.close()


def library_run(name: str, t: np.ndarray):
    sc = scenario(name)
    return simulate_exact(sc.params, sc.excitation.h(t), sc.excitation.dh(t), t[1] - t[0])


def assert_close(a: np.ndarray, b: np.ndarray, rel: float, what: str) -> None:
    scale = max(np.abs(b).max(), 1e-300)
    err = np.abs(np.asarray(a, float) - np.asarray(b, float)).max() / scale
    assert err <= rel, f"{what}: relative deviation {err:.2e} > {rel:.0e}"


def test_archives_hold_the_ssd_the_variants_fmus_and_sets_under_resources(ssp_dir):
    with zipfile.ZipFile(ssp_dir / "paper_matrix.ssp") as zf:
        names = zf.namelist()
    assert "SystemStructure.ssd" in names
    assert all(n.count("/") == 0 and n.endswith(".ssd") or n.startswith("resources/") for n in names)
    assert {f"resources/{plate_fmu_name()}", "resources/SourceHeaviside.fmu",
            "resources/lab_M3_undamped.ssv", "resources/E5.ssv"} <= set(names)
    assert len(list_variants(ssp_dir / "paper_matrix.ssp")) == 72
    assert list_variants(ssp_dir / "railway_wagon.ssp") == sorted(r.name for r in WAGON_RUNS)


def test_every_ssd_and_ssv_in_the_archives_validates(ssp_dir):
    """The variant SSDs too (fmpy's read_system validates them on reading as well)."""
    n = 0
    for ssp in sorted(ssp_dir.glob("*.ssp")):
        with zipfile.ZipFile(ssp) as zf:
            for name in zf.namelist():
                if name.endswith((".ssd", ".ssv")):
                    schemas_ok(name[-3:], zf.read(name))
                    n += 1
    # pythonfmu and native flavours; the native vehicle systems (force- and motion-coupled):
    # 5 variants, their sets inline in the SSDs
    assert n == 2 * ((1 + 72 + 18) + (1 + 5 + 5)) + 2 * (1 + 5)


@pytest.mark.parametrize("variant", ["M5_E4_damped", "M1_E0_undamped"])
def test_runner_equals_the_master_run_directly_and_the_library(runner, fmu_dir, variant):
    res = runner["paper_matrix"].run(variant, outputs=OUTPUTS)
    sc = scenario(variant)
    # the same FMUs and values, given to the master by hand (not read from the SSP)
    from plate3dof.scenarios import EXCITATION_CASES, PAPER_AMPLITUDE
    comps = {"source": (fmu_dir / "SourceHeaviside.fmu",
                        {"case": list(EXCITATION_CASES).index(sc.excitation_case),
                         "amplitude": PAPER_AMPLITUDE, "t_step": 0.0}),
             "plate": (fmu_dir / plate_fmu_name(), lab_plate(sc.mass_case, sc.damped).as_dict())}
    cons = [("source", n, "plate", n) for n in INPUT_NAMES]
    direct = cosimulate(comps, cons, stop_time=2.0, step_size=1e-3, outputs=OUTPUTS)
    np.testing.assert_array_equal(res["time"], direct["time"])
    lib = library_run(variant, res["time"])
    for c in COLS:
        assert_close(res[f"plate.{c}"], direct[f"plate.{c}"], 1e-12, f"{c} runner vs master")
        assert_close(res[f"plate.{c}"], lib[c], 1e-12, f"{c} runner vs library")


def test_inline_bindings_and_start_value_overrides(ssp_dir, fmu_dir, tmp_path):
    """An SSP whose source set is written inline in the SSD runs like its .ssv twin."""
    src = Component("source", "SourceHeaviside.fmu", HEAVISIDE.variables,
                    ParameterSet("E5", {"case": 5, "amplitude": 0.02, "t_step": 0.25}), inline=True)
    plate = Component("plate", plate_fmu_name(), PLATE_VARIABLES,
                      ParameterSet("p", lab_plate("M3").as_dict()))
    sy = System("inline", (src, plate), connect_by_name(src, plate, INPUT_NAMES), 1.0, 2e-3)
    fmus = {p.name: p for p in fmu_dir.glob("*.fmu")}
    ssp = pack_ssp(tmp_path / "inline.ssp", sy, fmus)
    assert resolve(ssp).components["source"][1] == {"case": 5, "amplitude": 0.02, "t_step": 0.25}
    res = run_ssp(ssp, outputs=OUTPUTS)
    t = res["time"]
    np.testing.assert_allclose(t, time_grid(1.0, 2e-3), rtol=0, atol=1e-15)
    h = np.where(t[:, None] >= 0.25, 0.02 * np.array([1.0, 0, 1, 0]), 0.0)
    lib = simulate_exact(lab_plate("M3"), h, 0 * h, 2e-3)
    for c in COLS:
        assert_close(res[f"plate.{c}"], lib[c], 1e-12, c)
    # overriding a bound value at run time
    res2 = run_ssp(ssp, outputs=OUTPUTS, start_values={"source": {"amplitude": 0.04}})
    assert_close(res2["plate.w"], 2 * lib["w"], 1e-12, "doubled step")


def test_system_level_bindings_apply_with_qualified_names_and_conflicts_are_refused(ssp_dir, tmp_path):
    """A binding on the system names 'component.variable'; it is applied like a component's,
    and a variable bound twice to different values is an error naming both bindings."""
    from lxml import etree

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}

    def with_system_binding(values: dict[str, float]) -> Path:
        src = ssp_dir / "paper_matrix.ssp"
        out = tmp_path / f"sys{len(list(tmp_path.iterdir()))}.ssp"
        with zipfile.ZipFile(src) as zin, zipfile.ZipFile(out, "w") as zout:
            for item in zin.infolist():
                data = zin.read(item.filename)
                if item.filename == "SystemStructure.ssd":
                    root = etree.fromstring(data)
                    system = root.find("ssd:System", ns)
                    pbs = etree.Element(f"{{{ns['ssd']}}}ParameterBindings")
                    pv = etree.SubElement(etree.SubElement(pbs, f"{{{ns['ssd']}}}ParameterBinding"),
                                          f"{{{ns['ssd']}}}ParameterValues")
                    ps = etree.SubElement(pv, f"{{{ns['ssv']}}}ParameterSet", version="1.0", name="sys")
                    params = etree.SubElement(ps, f"{{{ns['ssv']}}}Parameters")
                    for name, val in values.items():
                        q = etree.SubElement(params, f"{{{ns['ssv']}}}Parameter", name=name)
                        etree.SubElement(q, f"{{{ns['ssv']}}}Real", value=repr(val))
                    system.insert(0, pbs)   # TSystem: ParameterBindings come before Elements
                    data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
                zout.writestr(item, data)
        return out

    r = resolve(with_system_binding({"plate.xA": 0.125, "source.t_step": 0.0}))
    assert r.components["plate"][1]["xA"] == 0.125
    assert r.bound_by[("plate", "xA")] == "inline values"
    with pytest.raises(SSPError, match="source.t_step bound twice with different values"):
        resolve(with_system_binding({"source.t_step": 0.5}))
    with pytest.raises(SSPError, match="'plate.mass' names no variable"):
        resolve(with_system_binding({"plate.mass": 1.0}))


def test_unknown_variants_and_components_are_refused(ssp_dir, runner):
    with pytest.raises(SSPError, match="no nope.ssd"):
        resolve(ssp_dir / "paper_matrix.ssp", "nope")
    with pytest.raises(SSPError, match="unknown component"):
        runner["paper_matrix"].run(start_values={"wheel": {"m": 1.0}})


def test_fmpy_simulate_ssp_gives_the_same_numbers_shifted_as_documented(ssp_dir, runner):
    """fmpy.ssp.simulate_ssp (fmpy 0.3.x) is a Jacobi loop: every connector starts at 0; each
    step sets the inputs from the connectors, steps every FMU from `time`, reads the outputs and
    only then copies outputs to inputs; the row is labelled `time` (the START of the step) but
    holds the values at its end; `time += step_size` accumulates. So:
    - the plate's first step sees h = dh = 0 (not the source's values at t0);
    - row k, labelled t_k, holds the outputs at t_k+1, sampled before the inputs for t_k+1
      are set (left limits: no damper jump in them yet);
    - 1e-3 added 2000 times stays below 2.0, so it takes a 2001st step (the last row holds the
      values at t = 2.001); whether a horizon gets that extra step depends on the rounding;
    - bindings are ignored: without parameter_set every FMU runs on its defaults.
    For a step at t0 the delayed first step and the shifted label cancel: row k equals the
    master's row k for k >= 1; row 0 holds the state before the step (w = 0, loads Q0, no
    velocity). For a step later than t0 the first step changes nothing and row k equals the
    master's row k + 1, left limit."""
    from fmpy.ssp.simulation import simulate_ssp

    ssp = ssp_dir / "paper_matrix.ssp"          # SystemStructure.ssd: M0, E3, damped
    r = resolve(ssp)
    fm = simulate_ssp(str(ssp), stop_time=2.0, step_size=1e-3, parameter_set=fmpy_parameter_set(r))
    ref = runner["paper_matrix"].run(outputs=OUTPUTS)
    n = len(ref)                                 # 2001 points, 2000 steps
    assert len(fm) == n                          # fmpy: 2001 steps, rows labelled t0 .. ~2.0
    assert fm["time"][-1] < 2.0 and fm["time"][-1] == pytest.approx(2.0, abs=1e-12)
    for c in COLS:
        assert_close(fm[f"plate.{c}"][1:n], ref[f"plate.{c}"][1:], 1e-12, f"{c} rows 1..N")
    p = lab_plate("M0")
    assert fm["plate.w"][0] == 0.0 and fm["plate.dw"][0] == 0.0
    assert fm["plate.Q1"][0] == pytest.approx(PlateModel(p).static_loads[0], rel=1e-12)
    # the master's t0 row has the damper jump of the E3 step under support 1: dw = b1 A / m
    from plate3dof.scenarios import PAPER_AMPLITUDE
    assert ref["plate.dw"][0] == pytest.approx(p.b1 * PAPER_AMPLITUDE / p.m, rel=1e-9)
    assert np.all(fm["source.h1"] == PAPER_AMPLITUDE) and np.all(fm["plate.h1"] == PAPER_AMPLITUDE)

    # a step at t_step = 0.5 s: row k is the master's row k + 1 (state outputs; left limits)
    ps = fmpy_parameter_set(r)
    for q in ps.parameters:
        if q.name == "source.t_step":
            q.value = 0.5
    fm2 = simulate_ssp(str(ssp), stop_time=2.0, step_size=1e-3, parameter_set=ps)
    ref2 = runner["paper_matrix"].run(outputs=OUTPUTS, start_values={"source": {"t_step": 0.5}})
    for c in ("w", "phi_x", "phi_y", "w1"):
        assert_close(fm2[f"plate.{c}"][:n - 1], ref2[f"plate.{c}"][1:], 1e-12, f"{c} shifted")

    # without parameter_set the bindings are ignored: the FMUs' defaults run (case E0, 10 mm)
    fm0 = simulate_ssp(str(ssp), stop_time=0.5, step_size=1e-3)
    t = time_grid(0.5, 1e-3)
    h = np.full((len(t), 4), HEAVISIDE.defaults()["amplitude"])
    lib = simulate_exact(DEFAULT_PARAMS, h, 0 * h, 1e-3)
    m = min(len(fm0), len(t))                    # (0.001 added 500 times passes 0.5: no extra row)
    assert_close(fm0["plate.w"][1:m], lib["w"][1:m], 1e-12, "defaults")


@pytest.mark.parametrize("ssp_name, variant", [("paper_matrix", None),
                                               ("paper_matrix", "M4_E2_undamped"),
                                               ("railway_wagon", "wedge_5kmh")])
def test_libcosim_runs_the_same_ssp_to_the_same_numbers(ssp_dir, runner, ssp_name, variant):
    """libcosim (C++, libcosimpy wheel) loads the pythonfmu FMUs, applies the component-level
    bindings (incl. the wagon's set shared by plate and source, with a String parameter),
    transfers at initialization and steps in integer nanoseconds. It reads every output right
    after doStep, before the new inputs are set: outputs that depend directly on an input (the
    modelDescription's dependencies: velocities, accelerations, loads) are then evaluated with
    the previous step's inputs. So from t0 + dt on: outputs without direct dependency equal the
    runner's everywhere; the others wherever the inputs did not change since the last point
    (after t0 everywhere for a Heaviside at t0; on the wedge, off the ramp)."""
    ssp = ssp_dir / f"{ssp_name}.ssp"
    inputs = [f"source.{n}" for n in INPUT_NAMES]
    ref = runner[ssp_name].run(variant, outputs=OUTPUTS + inputs)
    lc = run_ssp_libcosim(ssp, variant, outputs=OUTPUTS)
    assert len(lc) == len(ref) - 1
    step_ns = round((ref["time"][1] - ref["time"][0]) * 1e9)
    np.testing.assert_array_equal(np.round(lc["time"] * 1e9), step_ns * np.arange(1, len(ref)))
    u = np.column_stack([ref[c] for c in inputs])
    steady = np.all(u[1:] == u[:-1], axis=1)          # row k: inputs as at row k - 1
    deps = {v.name: v.depends for v in PLATE_VARIABLES}
    assert not deps["w"] and deps["dw"] and deps["Q1"]
    for c in COLS:
        rows = slice(None) if not deps[c] else steady
        assert_close(lc[f"plate.{c}"][rows], ref[f"plate.{c}"][1:][rows], 1e-9,
                     f"{c} libcosim vs runner")
    if ssp_name == "paper_matrix":
        assert steady.all()
    else:
        assert 0.1 < steady.mean() < 1.0


def test_wagon_statics_and_unloading_through_its_ssp(runner):
    """Wedge under wheel 1 at 5 km/h: at t0 (flat track, at rest) the wheel loads are the static
    loads and sum to m g; climbing slowly, the loads follow the static solution of the plate on
    the lifted support (a twist: wheels 1 and 3 load up, 2 and 4 unload); the unloading is
    reported against the twist-test limit."""
    cols = [f"plate.Q{j}" for j in range(1, 5)] + [f"plate.unload{j}" for j in range(1, 5)] + \
        ["source.h1", "source.h2"]
    res = runner["railway_wagon"].run("wedge_5kmh", outputs=cols)
    p = wagon()
    Q = np.column_stack([res[f"plate.Q{j}"] for j in range(1, 5)])
    unload = np.column_stack([res[f"plate.unload{j}"] for j in range(1, 5)])
    np.testing.assert_allclose(Q[0], static_wheel_loads(p), rtol=1e-12)
    assert Q[0].sum() == pytest.approx(p.m * p.g, rel=1e-12)
    # top of the wedge, just before the drop: quasi-static twist
    v = wagon_run("wedge_5kmh").speed_kmh / 3.6
    t_top = (WEDGE["x"] + WEDGE["length"] - p.lx1) / v
    k = int(np.searchsorted(res["time"], t_top)) - 5
    h1 = res["source.h1"][k]
    assert 0.9 * WEDGE["height"] < h1 < WEDGE["height"]
    mdl = PlateModel(p)
    s = mdl.equilibrium(np.array([h1, 0, 0, 0]))
    delta = mdl.G.T @ s[:3] - np.array([h1, 0, 0, 0])
    Q_static = mdl.static_loads - p.k * delta
    np.testing.assert_allclose(Q[k], Q_static, rtol=0.03)
    assert Q[k, 0] > Q[0, 0] and Q[k, 2] > Q[0, 2] and Q[k, 1] < Q[0, 1] and Q[k, 3] < Q[0, 3]
    # the drop: wheel 1 loses its rail by 30 mm at once and unloads most, after t_top
    rep = unloading_report(unload, Q)
    assert rep.limit == TWIST_UNLOADING_LIMIT
    assert rep.worst_wheel == 1 and res["time"][np.argmax(unload[:, 0])] >= t_top - 1e-9
    assert 0 < rep.peak.max() < 1 and not rep.lift_off


def test_sources_refuse_wrong_units_and_flag_a_short_table(fmu_dir, tmp_path):
    """Issue 34 item 3 through the SSP runner (it goes through the FMUs): a CSV source bound to
    a table in mm is refused with the library's reason; one bound to a 10 m table driven for
    50 m runs and its flag comes back in runner.flags."""
    from plate3dof.cosim.master import CosimError
    from plate3dof.profiles import example_csv_path, read_table
    from plate3dof.profiles.tables import CSV

    d = read_table(example_csv_path()).tolist()
    short, mm = tmp_path / "short.csv", tmp_path / "mm.csv"
    short.write_text("\n".join(f"{x!r},{l!r},{r!r}" for x, l, r in d if x <= 10.0))
    mm.write_text("\n".join(f"{x!r},{l * 1e3!r},{r * 1e3!r}" for x, l, r in d))
    src = Component("source", "SourceCSV.fmu", CSV.variables,
                    ParameterSet("track", {"file": str(short), "v": 10.0}), inline=True)
    plate = Component("plate", plate_fmu_name(), PLATE_VARIABLES,
                      ParameterSet("p", lab_plate("M0").as_dict()))
    sy = System("csv", (src, plate), connect_by_name(src, plate, INPUT_NAMES), 5.0, 1e-2)
    ssp = pack_ssp(tmp_path / "csv.ssp", sy, {p.name: p for p in fmu_dir.glob("*.fmu")})
    with SSPRunner(ssp) as rn, pytest.warns(Warning):
        rn.run(outputs=["plate.w"])
        (flag,) = [f for f in rn.flags if f.code == "track_length"]
        assert flag.message.startswith("source: the track table ends at 10 m, the run drives to 50.45 m")
        with pytest.raises(CosimError, match=r"parameter file = 'left = 2.522 at distance 0.0' "
                                             r"breaks the rule: \|left\| <= 0.2 m"):
            rn.run(outputs=["plate.w"], start_values={"source": {"file": str(mm)}})
