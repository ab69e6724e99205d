"""The master with feedback loops: the native plate on two native wheelset FMUs fed by the
obstacle source (issue 18, item 5), each scheme against the monolithic 7-DOF model of
plate3dof.vehicle_system (an independent model: one exact stepper over all seven DOF, no
coupling at all); the loop analysis (breaks, algebraic loops) on plain graphs.

The track: a 5 mm step under the front left wheel only (a twist: the wagon is statically
indeterminate, so the springs carry static loads a consistent start must reproduce) and a
10 mm cosine bump over 2 m on the right rail, met by the front right wheel after 75 ms.
"""
import numpy as np
import pytest

from plate3dof.cosim.master import CosimError, Cosimulation, loop_plan
from plate3dof.profiles.base import Vehicle
from plate3dof.profiles.obstacles import ObstacleCourse
from plate3dof.vehicle_system import simulate_vehicle, wagon_system
from plate3dof.vehicles import wagon, wagon_wheelsets

OBSTACLES = "step(x=0, height=0.005, side=left); bump(x=6, height=0.01, length=2, side=right)"
SPEED = 20.0
STOP = 0.2
AXLES = (("front", (1, 4)), ("rear", (2, 3)))   # wheelset: (left support, right support)
RATES = {f"plate.h{j}": f"plate.dh{j}" for j in range(1, 5)}


def vehicle_loop(fmu_dir):
    p = wagon()
    front, rear = wagon_wheelsets(p)
    geometry = {"v": SPEED, **{f"lx{j}": getattr(p, f"lx{j}") for j in range(1, 5)},
                **{f"ly{j}": getattr(p, f"ly{j}") for j in range(1, 5)}}
    comps = {"track": (fmu_dir / "SourceObstaclesNative2.fmu", {**geometry, "obstacles": OBSTACLES}),
             "front": (fmu_dir / "Plate3dofWheelset2.fmu", {**front.as_dict(), "start_on_inputs": True}),
             "rear": (fmu_dir / "Plate3dofWheelset2.fmu", {**rear.as_dict(), "start_on_inputs": True}),
             "plate": (fmu_dir / "Plate3dofNative2.fmu", {**p.as_dict(), "start_on_inputs": True})}
    conns = []
    for ws, (left, right) in AXLES:
        for side, j in (("L", left), ("R", right)):
            conns += [("track", f"h{j}", ws, f"r_{side}"), ("track", f"dh{j}", ws, f"dr_{side}"),
                      (ws, f"h_{side}", "plate", f"h{j}"), (ws, f"dh_{side}", "plate", f"dh{j}"),
                      ("plate", f"Q{j}", ws, f"Q_{side}")]
    return comps, conns


OUTPUTS = [f"plate.w{j}" for j in range(1, 5)] + [f"plate.S{j}" for j in range(1, 5)]


def monolithic(dt: float):
    """w_j and S_j of the 7-DOF model on the same rail samples (starting riding the ramp)."""
    vs = wagon_system()
    p = wagon()
    course = ObstacleCourse.parse(Vehicle(v=SPEED, lx=tuple(p.lx), ly=tuple(p.ly)), OBSTACLES)
    t = dt * np.arange(int(round(STOP / dt)) + 1)
    res = simulate_vehicle(vs, course.h(t), course.dh(t), dt, on_inputs=True)
    names = list(vs.output_names)
    cols = lambda stem: np.column_stack([res.y[:, names.index(f"{stem}{j}")] for j in range(1, 5)])
    return cols("w"), cols("S")


def peak_errors(res, ref_w, ref_S) -> tuple[float, float]:
    w = np.column_stack([res[f"plate.w{j}"] for j in range(1, 5)])
    S = np.column_stack([res[f"plate.S{j}"] for j in range(1, 5)])
    return (float(np.max(np.abs(w - ref_w)) / np.max(np.abs(ref_w))),
            float(np.max(np.abs(S - ref_S)) / np.max(np.abs(ref_S))))


@pytest.fixture(scope="module")
def runs(fmu_dir):
    """{(scheme, dt): (displacement error, force error, mean passes)} and the run log."""
    comps, conns = vehicle_loop(fmu_dir)
    out = {}
    with Cosimulation(comps, conns) as sim:
        first = None
        for dt in (1e-3, 5e-4):
            ref_w, ref_S = monolithic(dt)
            for scheme in ("jacobi", "gauss-seidel", "iterative"):
                res = sim.run(STOP, dt, outputs=OUTPUTS, scheme=scheme, rates=RATES)
                if first is None:
                    first = (res, ref_S)
                out[(scheme, dt)] = (*peak_errors(res, ref_w, ref_S), float(sim.iterations.mean()))
        messages = list(sim.messages)
    return out, messages, first


def test_loop_broken_where_no_feedthrough_and_logged(runs):
    _, messages, _ = runs
    assert messages[0] == ("feedback loop front <-> rear <-> plate: broken at front.h_L, "
                           "front.dh_L, front.h_R, front.dh_R, rear.h_L, rear.dh_L, rear.h_R, "
                           "rear.dh_R (outputs without direct feedthrough)")
    assert any(m.startswith("iterative scheme: ") and "passes over 400 steps" in m for m in messages)


def test_consistent_initial_equilibrium(runs):
    """At t0 every component sits in the one equilibrium of the whole vehicle on the twisted
    track: the support forces equal the 7-DOF statics (the twist loads them by about 3.3 kN);
    a start with each component in its own equilibrium alone would give S = 0 at the wheelsets
    and the plate's own S, not these."""
    _, _, (res, ref_S) = runs
    S0 = np.array([res[f"plate.S{j}"][0] for j in range(1, 5)])
    assert np.max(np.abs(ref_S[0])) > 3e3
    assert np.max(np.abs(S0 - ref_S[0])) <= 1e-6 * np.max(np.abs(ref_S[0]))


def order(runs, scheme: str, which: int) -> float:
    e1, e2 = runs[(scheme, 1e-3)][which], runs[(scheme, 5e-4)][which]
    return float(np.log2(e1 / e2))


def test_jacobi_against_monolithic(runs):
    out, _, _ = runs
    ew, eS, passes = out[("jacobi", 1e-3)]
    assert ew < 1e-4 and eS < 6e-3 and passes == 1
    assert order(out, "jacobi", 1) > 1.0      # forces: first order (Q held over the step)


def test_gauss_seidel_first_order(runs):
    """Gauss-Seidel hands the plate the wheelsets' h(t_k + dt) for its step from t_k: a shift
    by one step, so first order (and far less accurate than Jacobi for this plate)."""
    out, _, _ = runs
    ew, eS, _ = out[("gauss-seidel", 1e-3)]
    assert ew < 5e-2
    assert 0.8 < order(out, "gauss-seidel", 0) < 1.2


def test_iterative_second_order(runs):
    """Mean axle-box force over the step, the plate's h with its secant rate: second order,
    a few passes a step."""
    out, _, _ = runs
    ew, eS, passes = out[("iterative", 1e-3)]
    assert ew < 5e-5 and eS < 3e-3
    assert 1.7 < order(out, "iterative", 0) < 2.5 and 1.7 < order(out, "iterative", 1) < 2.5
    assert 2 <= passes <= 8


def test_iterative_non_convergence_is_an_error(fmu_dir):
    comps, conns = vehicle_loop(fmu_dir)
    with Cosimulation(comps, conns) as sim:
        with pytest.raises(CosimError, match=r"iterative step at t = .* no convergence in 2 passes: "
                           r"\w+\.\w+ -> \w+\.\w+ still changed by"):
            sim.run(0.1, 1e-3, outputs=OUTPUTS, scheme="iterative", rates=RATES,
                    max_iterations=2, tolerance=1e-14, abs_tolerance=0.0)


def test_bad_scheme_options_named(fmu_dir):
    comps, conns = vehicle_loop(fmu_dir)
    with Cosimulation(comps, conns) as sim:
        with pytest.raises(ValueError, match="scheme = 'seidel' must be one of jacobi, gauss-seidel, iterative"):
            sim.run(0.01, 1e-3, scheme="seidel")
        with pytest.raises(ValueError, match="rates: the value 'plate.dh9' must be a connected input"):
            sim.run(0.01, 1e-3, scheme="iterative", rates={"plate.h1": "plate.dh9"})


# --- the loop analysis on plain graphs ------------------------------------------------------------
FT = {"plate": {"Q1": {"h1", "dh1"}, "w1": set()},
      "ws": {"h1": set(), "dh1": {"r1"}, "N1": {"r1"}},
      "rail": {"r1": set()}}
LOOP = [("rail", "r1", "ws", "r1"), ("ws", "h1", "plate", "h1"), ("ws", "dh1", "plate", "dh1"),
        ("plate", "Q1", "ws", "Q1")]


def test_loop_plan_orders_reads_after_their_inputs():
    plan = loop_plan(["plate", "ws", "rail"], LOOP, FT)
    order = [f"{a}.{v}" for a, v in plan.outputs]
    # Q1 depends on h1, dh1: read after the wheelset's h1, dh1 were passed on
    assert order.index("plate.Q1") > max(order.index("ws.h1"), order.index("ws.dh1"))
    assert plan.loops == [["plate", "ws"]]
    # dh1 depends on r1, but r1 comes from outside the loop: it still breaks the loop
    assert plan.breaks == {0: ["ws.h1", "ws.dh1"]}
    assert plan.step_order == ["rail", "ws", "plate"]   # Gauss-Seidel: the breaking side first


def test_algebraic_loop_named():
    ft = {"a": {"y": {"u"}}, "b": {"y": {"u"}, "z": set()}}
    with pytest.raises(ValueError, match=r"algebraic loop through direct feedthrough: a\.y -> b\.u "
                       r"\(feeds b\.y directly\), b\.y -> a\.u \(feeds a\.y directly\)"):
        loop_plan(["a", "b"], [("a", "y", "b", "u"), ("b", "y", "a", "u")], ft)
    # the same loop closed through b.z (no feedthrough) is a feedback loop, not an algebraic one
    plan = loop_plan(["a", "b"], [("a", "y", "b", "u"), ("b", "z", "a", "u")], ft)
    assert plan.breaks == {0: ["b.z"]}


# --- a generic (libcosim-like) master: read every output after doStep, then set every input ------
def s_peaks(res) -> tuple[float, float]:
    """max |S_j| over the first half and over the last tenth of a run."""
    S = np.column_stack([res[f"plate.S{j}"] for j in range(1, 5)])
    n = len(S)
    return float(np.abs(S[:n // 2]).max()), float(np.abs(S[-(n // 10):]).max())


def test_force_coupling_unstable_in_a_generic_master(fmu_dir):
    """The issue's finding with the FMUs as they ship: in the generic order the plate's S
    carries the damper force of the old dh; at 1.5 ms (inside the window 1.30..2.01 ms that the
    numpy analysis of benchmarks/closed_loop.py gives) the loop grows, in the ordered
    exchange it decays to the static twist loads."""
    comps, conns = vehicle_loop(fmu_dir)
    with Cosimulation(comps, conns) as sim:
        _, ordered_end = s_peaks(sim.run(1.0, 1.5e-3, outputs=OUTPUTS))
        first, generic_end = s_peaks(sim.run(1.0, 1.5e-3, outputs=OUTPUTS, exchange="generic"))
    assert ordered_end < 4e3            # the twist's static ~3.3 kN is what remains
    assert generic_end > 10 * first     # grown past ten times the bump's peak


@pytest.fixture(scope="module")
def spring_wheelset_fmu(tmp_path_factory):
    from pathlib import Path

    from plate3dof.cosim.build import build_fmu

    script = Path(__file__).parent / "fmus" / "plate3dof_test_spring_wheelset.py"
    return build_fmu(script, tmp_path_factory.mktemp("spring_ws"))


def motion_loop(fmu_dir, ws_fmu):
    """The plate as it ships and two wheelsets carrying the axle-box springs, exchanging only
    motion: plate w_j, dw_j -> wheelset, wheelset h, dh -> plate (plate3dof.motion_coupling)."""
    p = wagon()
    comps, _ = vehicle_loop(fmu_dir)
    conns = []
    for (ws, (left, right)), wp in zip(AXLES, wagon_wheelsets(p)):
        comps[ws] = (ws_fmu, {**wp.as_dict(), "k_L": p.k[left - 1], "k_R": p.k[right - 1],
                              "b_L": p.b[left - 1], "b_R": p.b[right - 1], "start_on_inputs": True})
        for side, j in (("L", left), ("R", right)):
            conns += [("track", f"h{j}", ws, f"r_{side}"), ("track", f"dh{j}", ws, f"dr_{side}"),
                      (ws, f"h_{side}", "plate", f"h{j}"), (ws, f"dh_{side}", "plate", f"dh{j}"),
                      ("plate", f"w{j}", ws, f"w_{side}"), ("plate", f"dw{j}", ws, f"dw_{side}")]
    return comps, conns


def test_motion_coupling_stable_and_accurate_in_a_generic_master(fmu_dir, spring_wheelset_fmu):
    """Motion both ways: no output the generic master reads early depends on an input, so it
    is stable at every dt from 0.1 ms to 10 ms, and at 1 ms within 1e-4 (displacements) and
    0.2 % (forces) of the 7-DOF model on the same rail samples, second order."""
    comps, conns = motion_loop(fmu_dir, spring_wheelset_fmu)
    errs = {}
    with Cosimulation(comps, conns) as sim:
        assert "broken at front.h_L, front.dh_L, plate.w1" in sim.messages[0]
        for dt in (1e-4, 1.5e-3, 1e-2):
            first, end = s_peaks(sim.run(1.0, dt, outputs=OUTPUTS, exchange="generic"))
            assert end < 0.1 * first, dt     # decayed to the static twist loads (3.3 kN)
        for dt in (1e-3, 5e-4):
            res = sim.run(STOP, dt, outputs=OUTPUTS, exchange="generic")
            errs[dt] = peak_errors(res, *monolithic(dt))
    assert errs[1e-3][0] < 1e-4 and errs[1e-3][1] < 2e-3
    for which in (0, 1):
        assert 1.7 < np.log2(errs[1e-3][which] / errs[5e-4][which]) < 2.5
