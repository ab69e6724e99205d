"""The wheelset FMUs' quadratic rail rule and their outputs as a generic master records them
(issue 27, items 1 and 2 for the rails and the wheelsets).

- One doStep with the rails held as r + dr tau + ddr tau^2 / 2 (inputs ddr_L, ddr_R, the track
  sources' ddh_j) against solve_ivp (DOP853, rtol 1e-11) on the spec's equations as written
  (per-wheel Kelvin forces, the rail a quadratic in tau): no matrix exponential in the
  reference. The force wheelset (linear and unilateral contacts: a wheel lifting inside the
  step because its rail accelerates away, the reference stopping at N_L = 0 by an event and
  going on with the wheel open) and the motion-coupled wheelset.
- After doStep, until the master sets an input: the outputs with the inputs at the end of
  their hold (rails r + dr dt + ddr dt^2 / 2, dr + ddr dt; the motion form's w extrapolated
  quadratically from its last two dw), checked against the spec's formulas on the reference
  state; once an input is set the outputs use it again.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from support.fmu_instance import FMUInstance
from plate3dof.wheelset_variables import (RAIL_ACCELERATION_INPUTS, SPRING_WHEELSET_INPUTS,
                                          WHEELSET_INPUTS, wagon_front_springs,
                                          wagon_front_wheelset)

STATES = ("z", "theta", "dz", "dtheta")
P = wagon_front_wheelset()
SPRINGS = wagon_front_springs()
RTOL = 1e-11


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, str]:
    from plate3dof.fmu_build.native import build_native

    out = tmp_path_factory.mktemp("rail_rule")
    built = build_native(out, model="wheelset", platforms="host", fmi_versions=(2,))
    built.update(build_native(out, model="wheelset_spring", platforms="host", fmi_versions=(2,)))
    return {"force": str(built["Plate3dofWheelset2"]),
            "spring": str(built["Plate3dofWheelsetSpring2"])}


def rhs(p: dict, rail, springs=None, Q=None, open_left: bool = False):
    """The spec's equations in deviations from statics: N_w = N0_w + k_c (r_w - u_w) + b_c
    (dr_w - du_w) (absolute; an open wheel transmits 0), u_L = z - e0 theta, u_R = z + e0 theta;
    the axle boxes at +y_L, -y_R take dQ = Q - Q0 (force form) or -(k (w - h) + b (dw - dh))
    (motion form: w(tau), dw(tau) from springs). rail(tau) -> (r, dr) per wheel."""
    m, J, e0, k, b = p["m_ws"], p["J_ws"], p["e0"], p["k_c"], p["b_c"]
    yL, yR, g = p["y_L"], p["y_R"], p["g"]
    total = p["Q0_L"] + p["Q0_R"] + m * g
    diff = (yL * p["Q0_L"] - yR * p["Q0_R"]) / e0
    N0 = (0.5 * (total + diff), 0.5 * (total - diff))

    def f(tau, s):
        z, th, dz, dth = s
        r, dr = rail(tau)
        u, du = (z - e0 * th, z + e0 * th), (dz - e0 * dth, dz + e0 * dth)
        N = [N0[w] + k * (r[w] - u[w]) + b * (dr[w] - du[w]) for w in range(2)]
        if open_left:
            N[0] = 0.0
        if springs is None:
            dQ = (Q[0] - p["Q0_L"], Q[1] - p["Q0_R"])
        else:
            w, dw = springs(tau)
            h, dh = (z - yL * th, z + yR * th), (dz - yL * dth, dz + yR * dth)
            dQ = tuple(-(p[f"k_{s}"] * (w[i] - h[i]) + p[f"b_{s}"] * (dw[i] - dh[i]))
                       for i, s in enumerate("LR"))
        zdd = (N[0] + N[1] - N0[0] - N0[1] - dQ[0] - dQ[1]) / m
        thdd = (-e0 * (N[0] - N0[0]) + e0 * (N[1] - N0[1]) + yL * dQ[0] - yR * dQ[1]) / J
        return [dz, dth, zdd, thdd]
    return f, N0


def quadratic(r, dr, ddr):
    r, dr, ddr = (np.asarray(x, dtype=float) for x in (r, dr, ddr))
    return lambda tau: (r + dr * tau + 0.5 * ddr * tau * tau, dr + ddr * tau)


def integrate(f, s0, dt, events=None):
    return solve_ivp(f, (0.0, dt), s0, method="DOP853", rtol=RTOL, atol=1e-18, events=events)


def start(path: str, names, u0, params: dict, **flags) -> FMUInstance:
    fmu = FMUInstance(path, 2, "cs", instance_name="ws")
    fmu.enter_initialization(params, start_on_inputs=True, **flags)
    fmu.set(names, u0)
    fmu.fmu.exitInitializationMode()
    return fmu


FORCE_IN = (*WHEELSET_INPUTS, *RAIL_ACCELERATION_INPUTS)
SPRING_IN = (*SPRING_WHEELSET_INPUTS, *RAIL_ACCELERATION_INPUTS)


@pytest.mark.parametrize("dt", [1e-3, 4e-3])
@pytest.mark.parametrize("unilateral", [False, True])
def test_force_wheelset_step_integrates_the_quadratic_rail(fmus, dt, unilateral):
    """One step on rails r + dr tau + ddr tau^2 / 2 (from the steady state of the initial ramp,
    no jump) is solve_ivp's; the first-order hold (ddr dropped) is far off it."""
    Q = (P["Q0_L"] + 3e3, P["Q0_R"] - 1e3)
    r, dr, ddr = (1e-3, -2e-3), (0.05, -0.03), (4.0, -2.5)
    fmu = start(fmus["force"], FORCE_IN, (*Q, *r, *dr, *ddr), P, unilateral=unilateral)
    s0 = fmu.get(STATES)
    fmu.fmu.doStep(0.0, dt)
    got = fmu.get(STATES)
    f, _ = rhs(P, quadratic(r, dr, ddr), Q=Q)
    ref = integrate(f, s0, dt).y[:, -1]
    lin = integrate(rhs(P, quadratic(r, dr, (0.0, 0.0)), Q=Q)[0], s0, dt).y[:, -1]
    scale = np.abs(ref).max()
    assert np.abs(got - ref).max() <= 1e-9 * scale, np.abs(got - ref).max() / scale
    assert np.abs(lin - ref).max() > 1e-6 * scale   # ddr does act


def test_unilateral_wheel_lifts_inside_the_step_on_its_accelerating_rail(fmus):
    """The left rail accelerates away at 400 m/s2 (more than the wheelset can follow under its
    load): N_L reaches 0 inside the step. Reference: solve_ivp up to N_L = 0 (an event on the
    quadratic rail), then with the left wheel open. With ddr = 0 (today's rule: the rail
    held as r + dr tau, here at rest) the wheel stays on the rail."""
    dt = 2e-3
    Q = (P["Q0_L"], P["Q0_R"])
    r, dr, ddr = (0.0, 0.0), (0.0, 0.0), (-400.0, 0.0)
    fmu = start(fmus["force"], FORCE_IN, (*Q, *r, *dr, *ddr), P, unilateral=True)
    s0 = fmu.get(STATES)
    fmu.fmu.doStep(0.0, dt)
    got = fmu.get(STATES)
    rail = quadratic(r, dr, ddr)
    f, N0 = rhs(P, rail, Q=Q)
    k, b, e0 = P["k_c"], P["b_c"], P["e0"]

    def NL(tau, s):
        rl, drl = rail(tau)
        return N0[0] + k * (rl[0] - (s[0] - e0 * s[1])) + b * (drl[0] - (s[2] - e0 * s[3]))
    NL.terminal, NL.direction = True, -1
    first = integrate(f, s0, dt, events=NL)
    assert first.status == 1            # the wheel lifts inside the step
    t_ev, s_ev = first.t_events[0][0], first.y_events[0][0]
    g, _ = rhs(P, rail, Q=Q, open_left=True)
    rest = solve_ivp(g, (t_ev, dt), s_ev, method="DOP853", rtol=RTOL, atol=1e-18)
    ref = rest.y[:, -1]
    scale = np.abs(ref).max()
    assert np.abs(got - ref).max() <= 1e-9 * scale, np.abs(got - ref).max() / scale
    assert not fmu.fmu.getBoolean([fmu.vr["contact_L"]])[0]
    assert fmu.get(["n_liftoff_L"])[0] == 1.0
    assert abs(fmu.get(["t_flight_L"])[0] - (dt - t_ev)) < 1e-12
    still = start(fmus["force"], FORCE_IN, (*Q, *r, *dr, 0.0, 0.0), P, unilateral=True)
    still.fmu.doStep(0.0, dt)
    assert still.get(["n_liftoff_L"])[0] == 0.0


@pytest.mark.parametrize("dt", [1e-3, 4e-3])
def test_spring_wheelset_step_integrates_the_quadratic_rail(fmus, dt):
    """The motion-coupled wheelset: the plate's body along w + dw tau, the rails quadratic."""
    params = {**P, **SPRINGS}
    w, dw = (2e-3, -1e-3), (0.02, 0.01)
    r, dr, ddr = (1e-3, -2e-3), (0.05, -0.03), (4.0, -2.5)
    fmu = start(fmus["spring"], SPRING_IN, (*w, *r, *dw, *dr, *ddr), params)
    s0 = fmu.get(STATES)
    fmu.fmu.doStep(0.0, dt)
    got = fmu.get(STATES)
    springs = lambda tau: (np.add(w, np.multiply(dw, tau)), np.asarray(dw))
    ref = integrate(rhs(params, quadratic(r, dr, ddr), springs=springs)[0], s0, dt).y[:, -1]
    lin = integrate(rhs(params, quadratic(r, dr, (0, 0)), springs=springs)[0], s0, dt).y[:, -1]
    scale = np.abs(ref).max()
    assert np.abs(got - ref).max() <= 1e-9 * scale, np.abs(got - ref).max() / scale
    assert np.abs(lin - ref).max() > 1e-6 * scale


def wheel_loads(p: dict, s, r, dr) -> np.ndarray:
    e0, k, b = p["e0"], p["k_c"], p["b_c"]
    total = p["Q0_L"] + p["Q0_R"] + p["m_ws"] * p["g"]
    diff = (p["y_L"] * p["Q0_L"] - p["y_R"] * p["Q0_R"]) / e0
    N0 = np.array([0.5 * (total + diff), 0.5 * (total - diff)])
    u = np.array([s[0] - e0 * s[1], s[0] + e0 * s[1]])
    du = np.array([s[2] - e0 * s[3], s[2] + e0 * s[3]])
    return N0 + k * (np.asarray(r) - u) + b * (np.asarray(dr) - du)


@pytest.mark.parametrize("unilateral", [False, True])
def test_force_wheelset_records_the_loads_at_the_end_of_the_rails_hold(fmus, unilateral):
    """Read right after doStep (a generic master's recording): N_L, N_R are the spec's forces
    of the reference state with the rails at the end of their hold, r + dr dt + ddr dt^2 / 2,
    dr + ddr dt (no jump: the velocities are the state's). Setting exactly those inputs changes
    nothing; setting the next sample's rail makes the outputs follow it."""
    dt = 1e-3
    Q = (P["Q0_L"] + 3e3, P["Q0_R"] - 1e3)
    r, dr, ddr = np.array([1e-3, -2e-3]), np.array([0.05, -0.03]), np.array([4.0, -2.5])
    fmu = start(fmus["force"], FORCE_IN, (*Q, *r, *dr, *ddr), P, unilateral=unilateral)
    s0 = fmu.get(STATES)
    fmu.fmu.doStep(0.0, dt)
    ref = integrate(rhs(P, quadratic(r, dr, ddr), Q=Q)[0], s0, dt).y[:, -1]
    r_e, dr_e = r + dr * dt + 0.5 * ddr * dt * dt, dr + ddr * dt
    held = fmu.get(["N_L", "N_R", "F_L", "F_R", "dz", "dtheta"])
    want = wheel_loads(P, ref, r_e, dr_e)
    assert np.allclose(held[:2], want, rtol=0, atol=1e-9 * np.abs(want).max()), held[:2] - want
    assert np.array_equal(held[2:4], held[:2])
    assert np.allclose(held[4:], ref[2:], rtol=0, atol=1e-9 * np.abs(ref[2:]).max())
    fmu.set(["r_L", "r_R", "dr_L", "dr_R"], [*r_e, *dr_e])
    assert np.array_equal(fmu.get(["N_L", "N_R", "F_L", "F_R", "dz", "dtheta"]), held)
    fmu.set(["r_L"], [r_e[0] + 1e-6])
    assert abs(fmu.get(["N_L"])[0] - held[0]) > 0.5 * P["k_c"] * 1e-6


def test_spring_wheelset_records_forces_with_w_extrapolated_quadratically(fmus):
    """After the second step, read before any input is set: S_L, S_R are -k (w_e - h) -
    b (dw_e - dh) of the state with w_e = w + dw dt + a_w dt^2 / 2, dw_e = dw + a_w dt,
    a_w = (dw_k - dw_k-1) / dt (after the first step: a_w = 0); N with the rails' hold end."""
    params = {**P, **SPRINGS}
    dt = 1e-3
    k, b = np.array([SPRINGS["k_L"], SPRINGS["k_R"]]), np.array([SPRINGS["b_L"], SPRINGS["b_R"]])
    w0, dw0 = np.array([2e-3, -1e-3]), np.array([0.02, 0.01])
    r, dr, ddr = np.array([1e-3, -2e-3]), np.array([0.05, -0.03]), np.array([4.0, -2.5])
    fmu = start(fmus["spring"], SPRING_IN, (*w0, *r, *dw0, *dr, *ddr), params)

    def expect(w, dw, a):
        s = fmu.get(STATES)
        h = np.array([s[0] - params["y_L"] * s[1], s[0] + params["y_R"] * s[1]])
        dh = np.array([s[2] - params["y_L"] * s[3], s[2] + params["y_R"] * s[3]])
        we, dwe = w + dw * dt + 0.5 * a * dt * dt, dw + a * dt
        return -k * (we - h) - b * (dwe - dh)

    fmu.fmu.doStep(0.0, dt)
    S1 = fmu.get(["S_L", "S_R"])
    assert np.allclose(S1, expect(w0, dw0, 0.0), rtol=1e-12, atol=1e-9)
    w1, dw1 = w0 + dw0 * dt + np.array([1e-7, -2e-7]), dw0 + np.array([3e-3, -1e-3])
    r1, dr1 = r + dr * dt + 0.5 * ddr * dt * dt, dr + ddr * dt
    fmu.set(SPRING_IN, (*w1, *r1, *dw1, *dr1, *ddr))
    s_set = fmu.get(["S_L", "S_R"])   # the set values again: S of w1, dw1 themselves
    s = fmu.get(STATES)
    h = np.array([s[0] - params["y_L"] * s[1], s[0] + params["y_R"] * s[1]])
    dh = np.array([s[2] - params["y_L"] * s[3], s[2] + params["y_R"] * s[3]])
    assert np.allclose(s_set, -k * (w1 - h) - b * (dw1 - dh), rtol=1e-12, atol=1e-9)
    fmu.fmu.doStep(dt, dt)
    a = (dw1 - dw0) / dt
    S2 = fmu.get(["S_L", "S_R"])
    assert np.allclose(S2, expect(w1, dw1, a), rtol=1e-12, atol=1e-9)
    s = fmu.get(STATES)
    N = fmu.get(["N_L", "N_R"])
    want = wheel_loads(params, s, r1 + dr1 * dt + 0.5 * ddr * dt * dt, dr1 + ddr * dt)
    assert np.allclose(N, want, rtol=1e-13, atol=1e-9)
