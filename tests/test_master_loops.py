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


def monolithic(dt: float, obstacles: str = OBSTACLES, stop: float = STOP):
    """w_j and S_j of the 7-DOF model on the same rail samples (starting riding the ramp)."""
    vs = wagon_system()
    p = wagon()
    course = ObstacleCourse.parse(Vehicle(v=SPEED, lx=tuple(p.lx), ly=tuple(p.ly)), obstacles)
    t = dt * np.arange(int(round(stop / dt)) + 1)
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


def test_gauss_seidel_against_monolithic(runs):
    """The wheelsets step first; the plate then gets h_j(t_k) with the secant rate to the
    wheelsets' new h_j (h_j, dh_j are detected as a value with its rate), so its first-order
    hold ends where they are: as accurate as Jacobi, the forces first order from the
    wheelsets' held Q_j. (Setting h_j(t_k + dt) itself for the step from t_k shifted it by a
    step: 2.0e-2 of the peak on FRA 4 at 1 ms, first order.)"""
    out, messages, _ = runs
    assert "rates (Gauss-Seidel and iterative: a value with its secant rate over the step): " \
        "plate.dh1 of plate.h1, plate.dh4 of plate.h4, plate.dh2 of plate.h2, plate.dh3 of " \
        "plate.h3" in messages
    ew, eS, passes = out[("gauss-seidel", 1e-3)]
    assert ew < 1e-4 and eS < 6e-3 and passes == 1
    assert order(out, "gauss-seidel", 1) > 0.8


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


def motion_loop(fmu_dir):
    """Native FMUs only: the plate as it ships and two motion-coupled wheelsets
    (Plate3dofWheelsetSpring2: the wheelset carrying the axle-box springs,
    plate3dof.motion_coupling), exchanging only motion: plate w_j, dw_j -> wheelset, wheelset
    h, dh -> plate."""
    p = wagon()
    comps, _ = vehicle_loop(fmu_dir)
    conns = []
    for (ws, (left, right)), wp in zip(AXLES, wagon_wheelsets(p)):
        comps[ws] = (fmu_dir / "Plate3dofWheelsetSpring2.fmu",
                     {**wp.as_dict(), "k_L": p.k[left - 1], "k_R": p.k[right - 1],
                      "b_L": p.b[left - 1], "b_R": p.b[right - 1], "start_on_inputs": True})
        for side, j in (("L", left), ("R", right)):
            conns += [("track", f"h{j}", ws, f"r_{side}"), ("track", f"dh{j}", ws, f"dr_{side}"),
                      (ws, f"h_{side}", "plate", f"h{j}"), (ws, f"dh_{side}", "plate", f"dh{j}"),
                      ("plate", f"w{j}", ws, f"w_{side}"), ("plate", f"dw{j}", ws, f"dw_{side}")]
    return comps, conns


@pytest.fixture(scope="module")
def motion_runs(fmu_dir):
    """The motion loop in the generic order: {dt: (first-half peak, last-tenth peak)} of S_j
    over 1 s, {dt: (displacement error, force error)} against the 7-DOF model over 0.2 s, and
    the messages."""
    comps, conns = motion_loop(fmu_dir)
    peaks, errs = {}, {}
    with Cosimulation(comps, conns) as sim:
        for dt in (1e-4, 1e-3, 1.5e-3, 1e-2):
            peaks[dt] = s_peaks(sim.run(1.0, dt, outputs=OUTPUTS, exchange="generic"))
        for dt in (1e-3, 5e-4):
            res = sim.run(STOP, dt, outputs=OUTPUTS, exchange="generic")
            errs[dt] = peak_errors(res, *monolithic(dt))
        messages = list(sim.messages)
    return peaks, errs, messages


def test_native_motion_coupling_stable_in_a_generic_master(motion_runs):
    """Motion both ways, native FMUs only: no output the generic master reads early depends on
    an input, so the loop decays to the static twist loads (3.3 kN) at every dt from 0.1 ms
    to 10 ms, 1.5 ms included (where force coupling grows, test above)."""
    peaks, _, messages = motion_runs
    assert messages[0] == ("feedback loop front <-> rear <-> plate: broken at front.h_L, "
                           "front.dh_L, plate.w1, front.h_R, front.dh_R, plate.w4, rear.h_L, "
                           "rear.dh_L, plate.w2, rear.h_R, rear.dh_R, plate.w3 (outputs without "
                           "direct feedthrough)")
    for dt, (first, end) in peaks.items():
        assert first > 3e3 and end < 0.1 * first and end < 5e3, dt


def test_native_motion_coupling_accurate_and_second_order(motion_runs):
    """At 1 ms within 1e-4 (displacements) and 0.2 % (forces) of the 7-DOF model on the same
    rail samples; second order in dt."""
    _, errs, _ = motion_runs
    assert errs[1e-3][0] < 1e-4 and errs[1e-3][1] < 2e-3
    for which in (0, 1):
        assert 1.7 < np.log2(errs[1e-3][which] / errs[5e-4][which]) < 2.5


# --- libcosim itself (libcosimpy): the generic Jacobi master the motion FMU is for -----------------
LIBCOSIM_CHILD = r"""
import json, os, sys
import numpy as np
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

comps, conns, outputs, dt, steps, out = json.loads(sys.argv[1])
log_output_level(CosimLogLevel.ERROR)
ex = CosimExecution.from_step_size(step_size=round(dt * 1e9))
idx, vrs = {}, {}
for name, (path, params) in comps.items():
    idx[name] = ex.add_local_slave(CosimLocalSlave(fmu_path=path, instance_name=name))
    vrs[name] = {v.name.decode(): (v.reference, v.type) for v in ex.slave_variables(idx[name])}
    for var, value in params.items():
        ref, kind = vrs[name][var]
        if isinstance(value, bool):
            ex.boolean_initial_value(idx[name], ref, value)
        elif isinstance(value, str):
            ex.string_initial_value(idx[name], ref, value)
        else:
            ex.real_initial_value(idx[name], ref, float(value))
for a, av, b, bv in conns:
    ex.connect_real_variables(idx[a], vrs[a][av][0], idx[b], vrs[b][bv][0])
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
rows = []
for k in range(steps):
    assert ex.step(), ex.status()
    row = []
    for col in outputs:
        inst, var = col.split(".")
        row += obs.last_real_values(idx[inst], [vrs[inst][var][0]])
    rows.append(row)
np.save(out, np.array(rows))
sys.stdout.flush()
os._exit(0)   # no teardown (see plate3dof.cosim.ssp.run_ssp_libcosim)
"""
BUMP = "bump(x=6, height=0.01, length=2, side=right)"   # a flat start: every component at rest


def run_libcosim(comps, conns, outputs, dt: float, stop: float, tmp_path) -> np.ndarray:
    """Rows at t0 + dt .. stop (libcosim's observer samples after each step)."""
    import json
    import subprocess
    import sys

    comps = {n: (str(path), {k: (v if isinstance(v, (bool, str)) else float(v))
                             for k, v in params.items()}) for n, (path, params) in comps.items()}
    out = tmp_path / f"libcosim_{dt}.npy"
    args = json.dumps([comps, conns, outputs, dt, int(round(stop / dt)), str(out)])
    proc = subprocess.run([sys.executable, "-c", LIBCOSIM_CHILD, args], capture_output=True,
                          text=True, env={**__import__("os").environ, "TMPDIR": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(out)


def test_native_motion_coupling_in_libcosim(fmu_dir, tmp_path):
    """libcosim (C++, a generic Jacobi master: all step, then all outputs are passed on) runs
    the native plate on two native motion wheelsets over the bump: stable at 1.5 ms (where
    force coupling grows) and at 10 ms (the motion after the bump decays below 1 % of its
    peak), at 1 ms within 1.5e-4 (displacements) and 0.5 % (the springs' forces from the
    motions libcosim reports) of the 7-DOF model, and its displacements are the project's
    master's in the generic order."""
    comps, conns = motion_loop(fmu_dir)
    comps["track"] = (comps["track"][0], {**comps["track"][1], "obstacles": BUMP})
    for dt in (1.5e-3, 1e-2):   # the rear wheel meets the bump near 0.8 s; 3 s: decayed
        y = run_libcosim(comps, conns, OUTPUTS, dt, 3.0, tmp_path)
        S = np.abs(y[:, 4:])
        n = len(S)
        assert S[:n // 2].max() > 1e4 and S[-(n // 10):].max() < 1e-2 * S[:n // 2].max(), dt
    motions = OUTPUTS[:4] + [f"plate.dw{j}" for j in range(1, 5)] + [
        f"{ws}.{v}_{side}" for ws, _ in AXLES for v in ("h", "dh") for side in ("L", "R")]
    y = run_libcosim(comps, conns, motions, 1e-3, STOP, tmp_path)
    col = {n: y[:, i] for i, n in enumerate(motions)}
    p = wagon()
    # the springs' forces from the motions on both sides at the same instant (libcosim's
    # observer reads the plate's own S_j before the new h, dh reach it: one step stale)
    S = np.column_stack([
        -p.k[j - 1] * (col[f"plate.w{j}"] - col[f"{ws}.h_{side}"])
        - p.b[j - 1] * (col[f"plate.dw{j}"] - col[f"{ws}.dh_{side}"])
        for j in range(1, 5) for ws, (left, right) in AXLES for side, jj in (("L", left), ("R", right))
        if jj == j])
    w = np.column_stack([col[f"plate.w{j}"] for j in range(1, 5)])
    ref_w, ref_S = monolithic(1e-3, BUMP)
    ew = np.abs(w - ref_w[1:]).max() / np.abs(ref_w).max()
    eS = np.abs(S - ref_S[1:]).max() / np.abs(ref_S).max()
    assert ew < 1.5e-4 and eS < 5e-3, (ew, eS)
    # and the project's master in the generic order gives the same numbers
    with Cosimulation(comps, conns) as sim:
        res = sim.run(STOP, 1e-3, outputs=OUTPUTS, exchange="generic")
    ours = np.column_stack([res[f"plate.w{j}"] for j in range(1, 5)])[1:]
    assert np.abs(ours - w).max() <= 1e-12 * np.abs(ref_w).max()
