"""The co-simulation master (plate3dof.cosim.master) with the plate FMU and the source FMUs.

References are independent of the FMUs: the library's closed form (paper eq. 11) for the
Heaviside runs, scipy's solve_ivp on the monolithic model for the harmonic road, and the profile
library itself for what each source FMU must pass through.
"""
import fmpy
import fmpy.fmi2
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.util import read_csv

from plate3dof import PlateModel, lab_plate, simulate_closed_form, simulate_ivp
from plate3dof.cosim.master import (CosimError, Cosimulation, cosimulate, dependency_order,
                                    plate_connections, run_plate_with_source, time_points,
                                    write_csv)
from plate3dof.outputs import OUTPUT_NAMES, peak_relative_errors
from plate3dof.profiles import CSV, HARMONIC, ISO8608, OBSTACLES, RAIL, SOURCES, read_table
from plate3dof.profiles import example_csv_path
from plate3dof.scenarios import EXCITATION_CASES, excitation_case

PLATE = "Plate3dofPlate.fmu"


def fmu(fmu_dir, spec_or_name) -> str:
    name = spec_or_name if isinstance(spec_or_name, str) else spec_or_name.model_name
    return str(fmu_dir / (name if name.endswith(".fmu") else f"{name}.fmu"))


def plate_y(result) -> np.ndarray:
    return np.column_stack([result[f"plate.{n}"] for n in OUTPUT_NAMES])


def lever(p) -> float:
    return float(np.mean(np.concatenate([p.lx, p.ly])))


@pytest.fixture(scope="module")
def heaviside(fmu_dir):
    """One source + plate pair for all Heaviside runs, reset between runs."""
    comps = {"source": (fmu(fmu_dir, "SourceHeaviside"), {}), "plate": (fmu(fmu_dir, PLATE), {})}
    with Cosimulation(comps, plate_connections()) as sim:
        yield sim


# --- exactness: Heaviside source + plate = closed form ------------------------------------------
@pytest.mark.parametrize("dt", [1e-3, 1e-2, 5e-2])
@pytest.mark.parametrize("damped", [True, False], ids=["damped", "undamped"])
@pytest.mark.parametrize("mass", ["M0", "M5"])
def test_heaviside_cosim_equals_closed_form(heaviside, mass, damped, dt):
    p = lab_plate(mass, damped)
    mdl = PlateModel(p)
    stop = 0.5 if dt < 1e-2 else 1.0
    worst = 0.0
    for idx, case in enumerate(EXCITATION_CASES):
        for t_step in (0.0, 0.1):          # a step at t0 and one at a later communication point
            r = heaviside.run(stop, dt, start_values={
                "source": {"case": idx, "amplitude": 0.02, "t_step": t_step},
                "plate": p.as_dict()})
            t = r["time"]
            assert np.array_equal(t, dt * np.arange(len(t))) and t[-1] == pytest.approx(stop)
            ex = excitation_case(case, amplitude=0.02, t0=t_step)
            ref = simulate_closed_form(mdl, ex, t)
            assert np.array_equal(np.column_stack([r[f"source.h{j}"] for j in range(1, 5)]), ex.h(t))
            errs = peak_relative_errors(plate_y(r), ref.y, lever(p))
            assert max(errs.values()) <= 1e-9, (case, t_step, errs)
            worst = max(worst, max(errs.values()))
    assert worst < 1e-9


def test_gauss_seidel_open_loop_equals_closed_form(heaviside):
    """Gauss-Seidel on a graph without feedback: the source's outputs after its doStep are
    already those of t_k + dt, so the plate keeps the inputs of t_k, and the run is as exact
    as Jacobi's (handing the plate h(t_k + dt) shifted the step by dt: 0.63 of the peak off
    at the step's instant)."""
    p = lab_plate("M5", True)
    dt, stop = 1e-2, 0.5
    r = heaviside.run(stop, dt, scheme="gauss-seidel", start_values={
        "source": {"case": 0, "amplitude": 0.02, "t_step": 0.1}, "plate": p.as_dict()})
    ref = simulate_closed_form(PlateModel(p), excitation_case(next(iter(EXCITATION_CASES)), amplitude=0.02,
                                                              t0=0.1), r["time"])
    assert max(peak_relative_errors(plate_y(r), ref.y, lever(p)).values()) <= 1e-9


def test_plate_sees_h_at_t0(heaviside):
    """Row 0 is t0, after the source's h(t0) reached the plate: the springs are compressed by the
    step (delta = -a) and the damper impulse already moves the body (dw != 0)."""
    p = lab_plate("M0")
    r = heaviside.run(0.1, 1e-2, start_values={"source": {"case": 0, "amplitude": 0.01},
                                               "plate": p.as_dict()})
    assert r["time"][0] == 0.0
    for j in range(1, 5):
        assert r[f"plate.delta{j}"][0] == pytest.approx(-0.01)
    ref = simulate_closed_form(p, excitation_case("E0", 0.01), np.array([0.0]))
    assert r["plate.dw"][0] == pytest.approx(ref["dw"][0], rel=1e-12) and ref["dw"][0] > 0


def test_start_time_and_last_short_step(heaviside):
    """Time labels with t0 != 0 and a stop time that is no multiple of the step."""
    p = lab_plate("M5")
    r = heaviside.run(0.655, 0.05, start_time=0.25, start_values={
        "source": {"case": 3, "amplitude": 0.01, "t_step": 0.35}, "plate": p.as_dict()})
    t = r["time"]
    assert t[0] == 0.25 and t[-1] == 0.655 and np.allclose(np.diff(t)[:-1], 0.05)
    ex = excitation_case("E3", 0.01, t0=0.35 - 0.25)
    ref = simulate_closed_form(p, ex, t - 0.25)
    assert max(peak_relative_errors(plate_y(r), ref.y, lever(p)).values()) <= 1e-9


# --- convergence: harmonic source + plate against solve_ivp -------------------------------------
HARM = {"v": 5.0, "wavelength_left": 2.0, "wavelength_right": 1.5, "amplitude_left": 0.005,
        "amplitude_right": 0.004, "phase_left": 0.3, "phase_right": 1.1}


@pytest.mark.parametrize("rates,factor", [(True, 3.8), (False, 1.8)], ids=["h+dh", "h-only"])
def test_harmonic_convergence_against_solve_ivp(fmu_dir, rates, factor):
    p = lab_plate("M5")
    prof = HARMONIC.build(HARM)
    stop, coarse = 1.0, 0.02
    t_ref = coarse * np.arange(int(round(stop / coarse)) + 1)
    s0 = PlateModel(p).Br @ prof.h(0.0)       # the plate starts at rest at h = 0: a jump at t0
    ref = simulate_ivp(p, prof.pair(), t_ref, s0=s0)
    comps = {"source": (fmu(fmu_dir, HARMONIC), HARM), "plate": (fmu(fmu_dir, PLATE), p.as_dict())}
    errors = []
    with Cosimulation(comps, plate_connections(rates=rates)) as sim:
        for dt in (0.02, 0.01, 0.005, 0.0025):
            r = sim.run(stop, dt, outputs=["plate.w", "plate.phi_x", "plate.phi_y"])
            every = int(round(coarse / dt))
            q = np.column_stack([r["plate.w"], r["plate.phi_x"], r["plate.phi_y"]])[::every]
            assert np.allclose(r["time"][::every], t_ref, rtol=0, atol=1e-12)
            diff = (q - np.column_stack([ref["w"], ref["phi_x"], ref["phi_y"]])) * [1, lever(p), lever(p)]
            errors.append(np.abs(diff).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(ratios >= factor), (errors, ratios)
    if not rates:
        assert np.all(ratios < 3.0)   # first order indeed, not accidentally second


# --- travelling obstacles: the rear supports get the front signal, delayed ----------------------
def test_rear_supports_receive_front_signal_delayed(fmu_dir):
    geo = {"v": 4.5, "lx1": 0.45, "lx2": 0.45, "lx3": 0.45, "lx4": 0.45}
    course = ("wedge(x=1.0003, height=0.03, length=0.5); bump(x=2.2004, height=0.02, length=0.6, side=left); "
              "ramp(x=3.1002, height=-0.01, length=0.3, side=right)")
    dt = 1e-3
    shift = 200                             # (X_front - X_rear) / v = 0.9 / 4.5 = 0.2 s
    r = run_plate_with_source(fmu(fmu_dir, OBSTACLES), fmu(fmu_dir, PLATE),
                              {**geo, "obstacles": course}, lab_plate("M0"), 1.2, dt)
    for front, rear in ((1, 2), (4, 3)):
        for sig in ("source.h", "source.dh", "plate.Phi"):   # Phi_j = k h_j + b dh_j at the plate
            a, b = r[f"{sig}{front}"][:-shift], r[f"{sig}{rear}"][shift:]
            assert np.max(np.abs(a)) > 0
            assert np.allclose(b, a, rtol=0, atol=1e-12 * np.abs(a).max()), sig
    lib = OBSTACLES.build({**geo, "obstacles": course})
    assert np.allclose(r["source.h1"], lib.h(r["time"])[:, 0], rtol=0, atol=1e-15)


# --- the random and measured sources pass the library's numbers through --------------------------
def _source_h(result) -> np.ndarray:
    return np.column_stack([result[f"source.{s}{j}"] for s in ("h", "dh") for j in range(1, 5)])


def test_iso_rail_sources_pass_library_numbers_and_seed(fmu_dir):
    t = None
    for spec, params in ((ISO8608, {"road_class": "D", "seed": 7, "v": 20.0}),
                         (RAIL, {"spectrum": "GERMAN_HIGH", "seed": 2, "v": 30.0})):
        comps = {"source": (fmu(fmu_dir, spec), params)}
        with Cosimulation(comps) as sim:
            a = sim.run(0.4, 0.01)
            b = sim.run(0.4, 0.01)
            c = sim.run(0.4, 0.01, start_values={"source": {"seed": params["seed"] + 1}})
        t = a["time"]
        lib = spec.build(params)
        expect = np.hstack([lib.h(t), lib.dh(t)])
        assert np.allclose(_source_h(a), expect, rtol=0, atol=1e-14 * np.abs(expect).max())
        assert np.array_equal(_source_h(a), _source_h(b))          # same seed: bit-identical
        assert not np.allclose(_source_h(a), _source_h(c))         # another seed: another road


def test_iso8608_fmu_long_run_psd_and_coherence(fmu_dir):
    """The FMU's time signal over a long run: Welch on h1 (front left) and h4 (front right),
    G(n) = v S(f) at n = f / v, against ISO 8608 class C and the coherence model. Segments of
    half the road's period hopping by an eighth of it (see test_profiles)."""
    from scipy.signal import coherence, welch
    from plate3dof.profiles import exponential_coherence, iso8608_psd
    params = {"road_class": "C", "seed": 21, "v": 20.0, "n_harmonics": 1024, "coherence_decay": 2.0}
    road = ISO8608.build(params)
    period = 1.0 / (road.n[1] - road.n[0])
    Ps = 8 * int(np.ceil(period / 0.125 / 8))
    dt = period / Ps / params["v"]
    nper, hop = Ps // 2, Ps // 8
    r = cosimulate({"road": (fmu(fmu_dir, ISO8608), params)}, [], (nper + 7 * hop - 1) * dt, dt,
                   outputs=["road.h1", "road.h4"])
    assert len(r) == nper + 7 * hop
    kw = dict(fs=1 / dt, nperseg=nper, noverlap=nper - hop)
    f, P1 = welch(r["road.h1"], **kw)
    _, P4 = welch(r["road.h4"], **kw)
    _, C = coherence(r["road.h1"], r["road.h4"], **kw)
    n = f / params["v"]
    band = (n >= 0.05) & (n <= 2.0)
    for P in (P1, P4):
        ratio = params["v"] * P[band] / iso8608_psd(n[band], "C")
        assert ratio.min() > 1 / 1.5 and ratio.max() < 1.5
    assert np.abs(C[band] - exponential_coherence(n[band], 0.5, 2.0) ** 2).max() < 0.05


def test_csv_source_reproduces_shipped_table(fmu_dir, tmp_path):
    table = read_table(example_csv_path())
    # support 1 at s = s0 + v t + lx1 = 0.25 k: on the table's sample points
    params = {"v": 2.5, "s0": -0.45}
    r = cosimulate({"source": (fmu(fmu_dir, CSV), params)}, [], 20.0, 0.1)
    k = np.arange(len(r))
    assert np.allclose(r["source.h1"], table[k, 1], rtol=0, atol=1e-15)
    # a table given by path, and its exact rate
    mine = tmp_path / "mine.csv"
    mine.write_text("distance,left,right\n0,0,0\n1,0.01,0.0\n2,0.0,0.02\n3,0.0,0.0\n")
    p2 = {"v": 1.0, "s0": 0.0, "file": str(mine)}
    r2 = cosimulate({"source": (fmu(fmu_dir, CSV), p2)}, [], 2.0, 0.05)
    lib = CSV.build(p2)
    expect = np.hstack([lib.h(r2["time"]), lib.dh(r2["time"])])
    assert np.allclose(_source_h(r2), expect, rtol=0, atol=1e-15)


def test_plate_and_all_sources_in_one_process(fmu_dir):
    """Seven FMUs instantiated together (unique module names): each source gives its library
    numbers, and the plate, driven by the ISO road, gives its own."""
    comps = {name: (fmu(fmu_dir, spec), {}) for name, spec in SOURCES.items()}
    comps["plate"] = (fmu(fmu_dir, PLATE), {})
    r = cosimulate(comps, plate_connections("iso8608", "plate"), 0.2, 0.01)
    t = r["time"]
    for name, spec in SOURCES.items():
        lib = spec.build()
        got = np.column_stack([r[f"{name}.{s}{j}"] for s in ("h", "dh") for j in range(1, 5)])
        expect = np.hstack([lib.h(t), lib.dh(t)])
        assert np.allclose(got, expect, rtol=0, atol=1e-14 * max(1e-3, np.abs(expect).max())), name
    assert np.allclose(r["plate.delta1"] + [SOURCES["iso8608"].build().h(x)[0] for x in t],
                       r["plate.w1"], rtol=0, atol=1e-15)


# --- results: CSV, structure --------------------------------------------------------------------
def test_csv_round_trip_with_fmpy(heaviside, tmp_path):
    r = heaviside.run(0.05, 0.01, start_values={"source": {"case": 1}},
                      outputs=["plate.w", "plate.Q1", "source.h1"])
    path = write_csv(tmp_path / "out.csv", r)
    back = read_csv(str(path))
    assert back.dtype.names == ("time", "plate.w", "plate.Q1", "source.h1")
    for n in back.dtype.names:
        assert np.array_equal(back[n], r[n])


def test_dependency_order_and_time_points():
    conns = [("b", "y", "c", "u"), ("a", "y", "b", "u")]
    assert dependency_order(["c", "b", "a"], conns) == ["a", "b", "c"]
    with pytest.raises(ValueError, match="cycle a -> b -> a"):
        dependency_order(["a", "b"], [("a", "y", "b", "u"), ("b", "y", "a", "u")])
    assert time_points(0.0, 1.0, 0.1).tolist() == (0.1 * np.arange(11)).tolist()
    assert time_points(0.0, 0.25, 0.1).tolist() == [0.0, 0.1, 0.2, 0.25]
    with pytest.raises(ValueError, match="step_size"):
        time_points(0.0, 1.0, 0.0)


# --- errors ------------------------------------------------------------------------------------
def test_algebraic_loop_refused(fmu_dir):
    """delta1 = w1 - h1 depends on h1 directly (the modelDescription says so): a loop of two
    such outputs has nothing to start from, and the error names both connections."""
    comps = {"p1": (fmu(fmu_dir, PLATE), {}), "p2": (fmu(fmu_dir, PLATE), {})}
    conns = [("p1", "delta1", "p2", "h1"), ("p2", "delta1", "p1", "h1")]
    with pytest.raises(ValueError, match=r"algebraic loop through direct feedthrough: "
                       r"p1\.delta1 -> p2\.h1 \(feeds p2\.delta1 directly\), "
                       r"p2\.delta1 -> p1\.h1 \(feeds p1\.delta1 directly\)"):
        cosimulate(comps, conns, 0.1, 0.01)


def test_feedback_loop_broken_at_outputs_without_feedthrough(fmu_dir):
    """w1 (a position) does not depend on any input directly (the jump rule changes velocities
    only): the same two plates fed back through w1 form a loop the master breaks there, and
    its log says so. At rest it stays at rest (the equilibrium of both is h = 0)."""
    comps = {"p1": (fmu(fmu_dir, PLATE), {}), "p2": (fmu(fmu_dir, PLATE), {})}
    conns = [("p1", "w1", "p2", "h1"), ("p2", "w1", "p1", "h1")]
    with Cosimulation(comps, conns) as sim:
        assert sim.messages == ["feedback loop p1 <-> p2: broken at p1.w1, p2.w1 (outputs "
                                "without direct feedthrough)"]
        res = sim.run(0.05, 0.01, outputs=["p1.w", "p2.w"])
    assert np.all(res["p1.w"] == 0) and np.all(res["p2.w"] == 0)


@pytest.mark.parametrize("conn,match", [(("source", "h9", "plate", "h1"), "no variable 'h9'"),
                                        (("source", "h1", "plate", "w"), "not an input"),
                                        (("source", "v", "plate", "h1"), "not an output"),
                                        (("source", "h1", "plate", "dh1"), "units differ")])
def test_bad_connections_named(fmu_dir, conn, match):
    comps = {"source": (fmu(fmu_dir, OBSTACLES), {}), "plate": (fmu(fmu_dir, PLATE), {})}
    with pytest.raises(ValueError, match=match):
        cosimulate(comps, [conn], 0.1, 0.01)


@pytest.fixture
def free_counter(monkeypatch):
    calls = {"terminate": 0, "freeInstance": 0}
    for name in calls:
        orig = getattr(fmpy.fmi2.FMU2Slave, name)

        def spy(self, *a, _orig=orig, _name=name, **k):
            calls[_name] += 1
            return _orig(self, *a, **k)
        monkeypatch.setattr(fmpy.fmi2.FMU2Slave, name, spy)
    return calls


def test_source_error_names_fmu_call_status_reason(fmu_dir, free_counter):
    with pytest.raises(CosimError) as e:
        run_plate_with_source(fmu(fmu_dir, ISO8608), fmu(fmu_dir, PLATE), {"road_class": "Z"},
                              None, 0.1, 0.01)
    err = e.value
    assert err.instance == "source" and err.fmu == "SourceISO8608.fmu"
    assert "road_class" in str(err) and "ExitInitializationMode" in err.call
    assert free_counter == {"terminate": 2, "freeInstance": 2}     # both freed after the error


def test_plate_discard_is_raised_not_truncated(fmu_dir, free_counter):
    """A non-finite input makes the plate refuse the step (fmi2Discard, which fmpy raises as
    FMICallException without a reason): the master raises with the reason the plate logged."""
    with pytest.raises(CosimError) as e:
        cosimulate({"plate": (fmu(fmu_dir, PLATE), {"h1": float("nan")})}, [], 0.1, 0.01)
    err = e.value
    assert err.instance == "plate" and err.fmu == PLATE
    assert err.call == "fmi2DoStep" and err.status == 2 and err.time == 0.0
    assert "h1" in str(err) and "fmi2Discard" in str(err)
    assert isinstance(err.__cause__, FMICallException)    # fmpy raised; we added the context
    assert free_counter == {"terminate": 1, "freeInstance": 1}


def test_plate_bad_parameter_stops_at_initialization(fmu_dir, free_counter):
    """The plate logs a broken parameter rule at initialization (and would refuse every step):
    an error logged by a call that returned OK counts as a failure."""
    with pytest.raises(CosimError) as e:
        run_plate_with_source(fmu(fmu_dir, "SourceHeaviside"), fmu(fmu_dir, PLATE), {},
                              {"Jx": -1.0}, 0.1, 0.01)
    err = e.value
    assert err.instance == "plate" and err.call == "fmi2ExitInitializationMode"
    assert "Jx" in str(err)
    assert free_counter["freeInstance"] == 2


def test_bad_start_values_named(fmu_dir):
    with pytest.raises(ValueError, match="has no variable 'lx9'"):
        run_plate_with_source(fmu(fmu_dir, OBSTACLES), fmu(fmu_dir, PLATE), {"lx9": 1.0}, None, 0.1, 0.01)
    with pytest.raises(ValueError, match="source.h1: it is output"):
        run_plate_with_source(fmu(fmu_dir, OBSTACLES), fmu(fmu_dir, PLATE), {"h1": 1.0}, None, 0.1, 0.01)
    with pytest.raises(ValueError, match="does not exist"):
        cosimulate({"x": ("nowhere.fmu", {})}, [], 0.1, 0.01)


# --- inputs fed from arrays -----------------------------------------------------------------------
def test_plate_fed_from_arrays_equals_exact_stepper(fmu_dir):
    """Inputs given as arrays (one value per communication point, t0 included) reach the plate
    as a connected source's would: the run equals simulate_exact on the same samples."""
    from plate3dof import simulate_exact

    p = lab_plate("M5")
    dt, stop = 1e-3, 0.3
    t = time_points(0.0, stop, dt)
    w = 2 * np.pi * 5.0
    h = np.column_stack([0.004 * np.sin(w * t + j) + (j == 2) * 0.003 * (t >= 0.1) for j in range(4)])
    dh = np.column_stack([0.004 * w * np.cos(w * t + j) for j in range(4)])
    arrays = {f"plate.h{j + 1}": h[:, j] for j in range(4)}
    arrays.update({f"plate.dh{j + 1}": dh[:, j] for j in range(4)})
    r = cosimulate({"plate": (fmu(fmu_dir, PLATE), p.as_dict())}, [], stop, dt, inputs=arrays)
    ref = simulate_exact(p, h, dh, dt)
    errs = peak_relative_errors(plate_y(r), ref.y, lever(p))
    assert max(errs.values()) <= 1e-12, errs


def test_array_inputs_refused_with_the_reason(fmu_dir):
    comps = {"source": (fmu(fmu_dir, "SourceHeaviside"), {}), "plate": (fmu(fmu_dir, PLATE), {})}
    n = len(time_points(0.0, 0.01, 1e-3))
    with Cosimulation(comps, plate_connections()) as sim:
        for inputs, match in (({"plate.h1": np.zeros(n)}, "already fed by a connection"),
                              ({"plate.w": np.zeros(n)}, "plate.w is output, not an input"),
                              ({"truck.h1": np.zeros(n)}, "'instance.variable'"),
                              ({"plate.nothing": np.zeros(n)}, "no variable 'nothing'")):
            with pytest.raises(ValueError, match=match):
                sim.run(0.01, 1e-3, inputs=inputs)
    with Cosimulation({"plate": comps["plate"]}) as sim:
        with pytest.raises(ValueError, match=rf"shape \({n - 1},\).*\({n}, t0 included\)"):
            sim.run(0.01, 1e-3, inputs={"plate.h1": np.zeros(n - 1)})
