"""Symmetry, energy conservation and the convergence orders docs/model.md claims for the stepper."""
import numpy as np
import pytest

from plate3dof import ExactStepper, PlateModel, simulate_exact, simulate_ivp, time_grid
from plate3dof.scenarios import excitation_case, lab_plate


@pytest.mark.parametrize("dt", [1e-3, 1e-2, 5e-2])
def test_symmetric_plate_symmetric_excitation_no_rotation(dt):
    t = time_grid(2.0, dt)
    for damped in (True, False):
        ex = excitation_case("E0", 1.0)   # the paper's unit step
        r = simulate_exact(lab_plate("M0", damped), ex.h(t), ex.dh(t), dt)
        assert np.all(r["phi_x"] == 0) and np.all(r["phi_y"] == 0)
        assert np.all(r["dphi_x"] == 0) and np.all(r["dphi_y"] == 0)
        assert np.abs(r["w"]).max() > 0.5  # it did move
        ex = excitation_case("E1", 1.0)  # front wheels: symmetric about x, so no roll
        r = simulate_exact(lab_plate("M0", damped), ex.h(t), ex.dh(t), dt)
        assert np.all(r["phi_x"] == 0) and np.all(r["dphi_x"] == 0)
        assert np.abs(r["phi_y"]).max() > 0.1


@pytest.mark.parametrize("case", ["M0", "M3", "M5"])
def test_undamped_energy_conserved_over_1e5_steps(case):
    mdl = PlateModel(lab_plate(case, damped=False))
    h = np.array([1.0, 0.0, 0.3, 0.7])  # a step at t0, then constant
    st = ExactStepper(mdl)
    dt, n = 1e-3, 100_000
    e = np.empty(n // 100 + 1)
    zero = np.zeros(4)
    for k in range(n + 1):
        if k % 100 == 0:
            e[k // 100] = mdl.energy(st.post_jump(h), h)
        if k < n:
            st.step(h, zero, dt)
    # energy brought in by the step (undamped: no damper impulse) = E_p of the sudden deflection
    e0 = 0.5 * np.sum(mdl.p.k * h ** 2)
    assert e[0] == pytest.approx(e0, rel=1e-14)
    assert np.max(np.abs(e - e0)) / e0 <= 1e-10


def _harmonic(freqs, amps):
    w, a = 2 * np.pi * np.asarray(freqs), np.asarray(amps)
    return (lambda t: a * np.sin(np.multiply.outer(t, w)),
            lambda t: a * w * np.cos(np.multiply.outer(t, w)))


def _errors(with_rates: bool, jump_rule: bool = True):
    p = lab_plate("M5")
    hf, dhf = _harmonic([1.3, 2.1, 0.7, 3.2], [0.01, -0.02, 0.015, 0.008])
    T, coarse = 2.0, 0.04
    t_ref = time_grid(T, coarse)
    ref = simulate_ivp(p, (hf, dhf), t_ref)
    errs = []
    for dt in (coarse / 4, coarse / 8, coarse / 16, coarse / 32):
        t = time_grid(T, dt)
        dh = dhf(t) if with_rates else np.zeros((len(t), 4))
        r = simulate_exact(p, hf(t), dh, dt, jump_rule=jump_rule)
        every = int(round(coarse / dt))
        errs.append(np.abs(r.s[::every, :3] - ref.s[:, :3]).max() / np.abs(ref.s[:, :3]).max())
    return np.array(errs)


def test_smooth_inputs_with_rates_converge_second_order():
    e = _errors(with_rates=True)
    assert np.all(e[:-1] / e[1:] >= 3.8), e


def test_smooth_inputs_without_rates_converge_first_order():
    e = _errors(with_rates=False)
    assert np.all(e[:-1] / e[1:] >= 1.8), e


def test_without_the_jump_rule_h_alone_does_not_converge():
    """With rates at zero and no jump rule the dampers never see the road: no convergence."""
    e = _errors(with_rates=False, jump_rule=False)
    # 8x smaller steps leave the error above half its value (first order would divide it by 8):
    # it tends to a limit, the response without damper excitation, about 10 % of the peak
    assert e[-1] > 0.5 * e[0], e
    assert e[-1] > 0.05
    assert e[-1] > 10 * _errors(with_rates=False)[-1]  # the rule at the same step: 12x smaller


def test_heaviside_between_methods_exact_only_with_jump_rule():
    """A Heaviside at a communication point: the jump rule makes the stepper exact; without it
    the damper impulse is lost (compared against the closed form)."""
    from plate3dof import simulate_closed_form
    p = lab_plate("M2")
    ex = excitation_case("E3")
    t = time_grid(1.0, 1e-2)
    ref = simulate_closed_form(p, ex, t)
    good = simulate_exact(p, ex.h(t), ex.dh(t), 1e-2)
    bad = simulate_exact(p, ex.h(t), ex.dh(t), 1e-2, jump_rule=False)
    peak = np.abs(ref["w"]).max()
    assert np.abs(good["w"] - ref["w"]).max() <= 1e-12 * peak
    assert np.abs(bad["w"] - ref["w"]).max() > 1e-2 * peak
