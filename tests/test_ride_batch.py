"""The batch solver's lean modes (what the ride Monte Carlo stands on): named outputs, no state
histories, running statistics over blocks of points, inputs on demand. Reference: the full
histories of the same solver, which tests/test_batch.py holds to ExactStepper."""
import numpy as np
import pytest

from plate3dof import lab_plate
from plate3dof.batch import simulate_batch, simulate_batch_stats
from plate3dof.outputs import OUTPUT_INDEX
from plate3dof.scenarios import excitation_case
from plate3dof.stepper import StepperState

NAMES = ("w", "phi_y", "ddwA", "Q2", "unload3")


def _inputs(R, N, dt, seed=0):
    """Smooth random inputs with rates, plus a Heaviside at a block boundary (a jump)."""
    rng = np.random.default_rng(seed)
    t = dt * np.arange(N)
    f = rng.uniform(0.5, 12.0, (R, 1, 4))
    ph = rng.uniform(0, 2 * np.pi, (R, 1, 4))
    h = 0.01 * np.sin(2 * np.pi * f * t[:, None] + ph)
    dh = 0.01 * 2 * np.pi * f * np.cos(2 * np.pi * f * t[:, None] + ph)
    h[:, 256:] += excitation_case("E5", 0.004).h(np.array([0.0]))[0]
    return h, dh


def test_stats_equal_the_statistics_of_the_full_histories():
    sets = [lab_plate(c) for c in ("M0", "M3", "M5")]
    dt, N, skip = 2e-3, 1000, 137
    h, dh = _inputs(len(sets), N, dt)
    st0 = [StepperState(np.linspace(-1e-3, 1e-3, 6) * (i + 1), h[i, 0] * 0.5) for i in range(3)]
    xA, yA = np.array([0.1, -0.2, 0.3]), np.array([0.0, 0.1, -0.1])
    full = simulate_batch(sets, h, dh, dt, state=st0, xA=xA, yA=yA)
    y = full.y[:, skip:][..., [OUTPUT_INDEX[n] for n in NAMES]]
    for block in (2, 100, 256, 4096):        # block edges anywhere, even at the jump
        st = simulate_batch_stats(sets, (h, dh), N, dt, NAMES, skip=skip, state=st0, xA=xA,
                                  yA=yA, block=block)
        scale = np.abs(y).max(axis=(0, 1))
        assert np.all(np.abs(st.mean - y.mean(axis=1)) <= 1e-12 * scale)
        assert np.all(np.abs(st.rms - np.sqrt(np.mean(y ** 2, axis=1))) <= 1e-12 * scale)
        assert np.all(np.abs(st.min - y.min(axis=1)) <= 1e-12 * scale)
        assert np.all(np.abs(st.max - y.max(axis=1)) <= 1e-12 * scale)
        assert np.allclose(st.state_end, full.s[:, -1], rtol=0, atol=1e-12 * np.abs(full.s).max())
        assert st.count == N - skip


def test_inputs_on_demand_equal_arrays_and_named_outputs_equal_columns():
    sets = [lab_plate("M4")] * 2
    dt, N = 1e-3, 700
    h, dh = _inputs(2, N, dt, seed=3)
    asked = []

    def blocks(a, b):
        asked.append((a, b))
        return h[:, a:b], dh[:, a:b]
    a = simulate_batch_stats(sets, blocks, N, dt, NAMES, block=300)
    b = simulate_batch_stats(sets, (h, dh), N, dt, NAMES, block=300)
    assert asked == [(0, 300), (300, 600), (600, 700)]
    assert np.array_equal(a.mean_square, b.mean_square) and np.array_equal(a.max, b.max)
    full = simulate_batch(sets, h, dh, dt)
    lean = simulate_batch(sets, h, dh, dt, outputs=NAMES, keep_states=False)
    assert lean.s is None and lean.names == NAMES
    for n in NAMES:
        assert np.array_equal(lean[n], full[n])
    with pytest.raises(ValueError, match="needs the states"):
        lean.run(0)
    with pytest.raises(KeyError, match="was not kept"):
        lean["Q1"]


def test_lean_modes_refuse_bad_arguments():
    p = [lab_plate("M0")]
    h = np.zeros((10, 4))
    with pytest.raises(ValueError, match="unknown: nope"):
        simulate_batch(p, h, h, 1e-3, outputs=("w", "nope"))
    with pytest.raises(ValueError, match="skip"):
        simulate_batch_stats(p, (h, h), 10, 1e-3, ("w",), skip=10)
    with pytest.raises(ValueError, match="n_points"):
        simulate_batch_stats(p, (h, h), 11, 1e-3, ("w",))
    with pytest.raises(ValueError, match="block"):
        simulate_batch_stats(p, (h, h), 10, 1e-3, ("w",), block=1)
    with pytest.raises(ValueError, match="dt"):
        simulate_batch_stats(p, (h, h), 10, 0.0, ("w",))
