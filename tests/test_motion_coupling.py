"""plate3dof.motion_coupling: the spring-carrying wheelset against the 7-DOF vehicle model's
own assembly (plate3dof.vehicle_system, written independently), and the continuous-input
step against solve_ivp on the ramp it stands for."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plate3dof.linear_system import FOHStepper
from plate3dof.motion_coupling import (post_jump_continuous, spring_wheelset_system,
                                       step_continuous, support_forces)
from plate3dof.params import ParameterError
from plate3dof.vehicle_system import wagon_system
from plate3dof.vehicles import wagon, wagon_wheelsets


@pytest.mark.parametrize("axle,supports", [(0, (0, 3)), (1, (1, 2))])
def test_spring_wheelset_is_the_vehicle_models_wheelset_row(axle, supports):
    """Its K, B are the 7-DOF model's wheelset block; its inputs' maps are the 7-DOF model's
    coupling to the plate (through w_j = g_j . q_plate) and to the rails."""
    vs = wagon_system()
    p = wagon()
    ws = wagon_wheelsets(p)[axle]
    sy = spring_wheelset_system(ws, p.k[list(supports)], p.b[list(supports)])
    o = vs.offsets[axle]
    rows = slice(o, o + 2)
    K7, B7 = vs.system.K, vs.system.B
    G = vs.plate_model.G
    for name, big, small, F in (("K", K7, sy.K, sy.Fu), ("B", B7, sy.B, sy.Fdu)):
        scale = np.abs(big).max()
        assert np.abs(big[rows, rows] - small).max() <= 1e-12 * scale, name
        # the plate's motion enters as w = G^T q: -(coupling block) = F[:, :2] G^T
        assert np.abs(-big[rows, :3] - F[:, :2] @ G[:, list(supports)].T).max() <= 1e-12 * scale, name
    assert np.abs(vs.system.Fu[rows][:, list(supports)] - sy.Fu[:, 2:]).max() <= 1e-12 * ws.k_c
    assert np.abs(vs.system.Fdu[rows][:, list(supports)] - sy.Fdu[:, 2:]).max() <= 1e-12 * ws.b_c


def test_support_forces_at_rest_are_zero_and_sign():
    p = wagon()
    ws = wagon_wheelsets(p)[0]
    k, b = p.k[[0, 3]], p.b[[0, 3]]
    assert np.all(support_forces(ws, k, b, np.zeros(4), np.zeros(2), np.zeros(2)) == 0)
    # the body 1 mm above the axle boxes: the springs pull it down with k * 1 mm
    S = support_forces(ws, k, b, np.zeros(4), np.full(2, 1e-3), np.zeros(2))
    assert np.allclose(S, -k * 1e-3, rtol=1e-15)


def test_bad_spring_values_named():
    ws = wagon_wheelsets(wagon())[0]
    with pytest.raises(ParameterError, match="b needs two finite values >= 0"):
        spring_wheelset_system(ws, (1e6, 1e6), (-1.0, 0.0))


def ramp_reference(sy, s0, start, rate, dt):
    sol = solve_ivp(lambda t, s: sy.derivative(s, start + rate * t, rate), (0.0, dt), s0,
                    method="DOP853", rtol=1e-12, atol=1e-15)
    return sol.y[:, -1]


def test_continuous_inputs_ramp_out_a_mismatch():
    """A continuous input whose new value misses where it ended by J: no velocity jump at t_k
    (the jump rule fires only for the rails), and the step is the exact response to the ramp
    from where it ended to u + du dt (solve_ivp on that ramp); a rail input keeps the rule."""
    p = wagon()
    sy = spring_wheelset_system(wagon_wheelsets(p)[0], p.k[[0, 3]], p.b[[0, 3]])
    st = FOHStepper(sy)
    rng = np.random.default_rng(3)
    s0 = rng.normal(scale=1e-4, size=4)
    h_end = rng.normal(scale=1e-3, size=4)
    st.set_state(st.state_type(s0.copy(), h_end.copy()))
    cont = np.array([True, True, False, False])
    u = h_end + np.array([2e-6, -1e-6, 0.0, 0.0])    # w mismatched, rails continuous
    du = rng.normal(scale=1e-2, size=4)
    assert np.array_equal(post_jump_continuous(st, u, cont), s0)
    dt = 1e-3
    end = u + du * dt
    ref = ramp_reference(sy, s0, h_end, (end - h_end) / dt, dt)
    got = step_continuous(st, u, du, dt, cont)
    assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()
    assert np.allclose(st.h_end, end, rtol=0, atol=1e-18)
    # a rail step of 1 mm still acts through the track damping at once (the exact rule)
    st.set_state(st.state_type(s0.copy(), h_end.copy()))
    u2 = h_end + np.array([0.0, 0.0, 1e-3, 0.0])
    jumped = post_jump_continuous(st, u2, cont)
    assert np.allclose(jumped - s0, sy.Bdu @ (u2 - h_end), rtol=1e-14, atol=0)
    assert np.abs(jumped[2:] - s0[2:]).max() > 1e-3


def test_spread_step_is_exact_for_the_input_it_stands_for():
    """step_spread (the plate FMU's continuous_inputs): from a state whose hold ended at h_end,
    new samples u, du give no velocity jump; the step is solve_ivp (DOP853, rtol 1e-12) on the
    plate with its springs on u + du tau and its dampers on the rate du + (u - h_end) / dt,
    within 1e-9 of the peak; the hold ends at u + du dt."""
    from plate3dof.model import PlateModel
    from plate3dof.motion_coupling import step_spread
    from plate3dof.scenarios import lab_plate
    from plate3dof.stepper import ExactStepper, StepperState

    sy = PlateModel(lab_plate("M5")).system
    st = ExactStepper(lab_plate("M5"))
    rng = np.random.default_rng(7)
    s0 = rng.normal(scale=1e-3, size=6)
    h_end = rng.normal(scale=1e-2, size=4)
    u = h_end + rng.normal(scale=1e-4, size=4)     # the master's samples miss the extrapolation
    du = rng.normal(scale=0.1, size=4)
    dt = 2e-3
    st.set_state(StepperState(s0.copy(), h_end.copy()))
    got = step_spread(st, u, du, dt)
    rate = du + (u - h_end) / dt
    sol = solve_ivp(lambda t, s: sy.A @ s + sy.Bu @ (u + du * t) + sy.Bdu @ rate, (0.0, dt), s0,
                    method="DOP853", rtol=1e-12, atol=1e-16)
    ref = sol.y[:, -1]
    assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max()
    assert np.array_equal(st.h_end, u + du * dt)
    # the jump rule's step from the same state: the same damper impulse, given at t_k rather
    # than over the step, so it ends near, not on, the spread step's state
    st.set_state(StepperState(s0.copy(), h_end.copy()))
    jumped = st.step(u, du, dt)
    gap = np.abs(jumped - got)[3:].max() / np.abs(got[3:]).max()
    assert 1e-4 < gap < 1e-2, gap
