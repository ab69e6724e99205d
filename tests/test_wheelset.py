"""The wheelset module (issue 18's spec): parameter rules, statics by force and moment balance,
kinematics by virtual work."""
import math

import numpy as np
import pytest

from plate3dof.params import ParameterError
from plate3dof.vehicles import wagon, wagon_wheelsets
from plate3dof.wheelset import WheelsetModel, WheelsetParams

BASE = dict(m_ws=1400.0, J_ws=800.0, e0=0.75, y_L=1.0, y_R=0.9, k_c=1e9, b_c=5e4,
            Q0_L=1.1e5, Q0_R=0.9e5)


@pytest.mark.parametrize("name, value, rule", [
    ("m_ws", 0.0, "m_ws > 0"), ("J_ws", -1.0, "J_ws > 0"), ("e0", 0.0, "e0 > 0"),
    ("y_L", -0.1, "y_L > 0"), ("y_R", 0.0, "y_R > 0"), ("k_c", 0.0, "k_c > 0"),
    ("b_c", -1.0, "b_c >= 0"), ("g", -9.81, "g >= 0"), ("Q0_L", math.nan, "must be finite"),
    ("J_ws", "800", "must be a real number"), ("k_c", math.inf, "must be finite")])
def test_bad_parameters_are_named(name, value, rule):
    with pytest.raises(ParameterError) as e:
        WheelsetParams(**{**BASE, name: value})
    assert e.value.parameter == name and rule in e.value.rule
    assert f"parameter {name} = " in str(e.value)


def test_static_wheel_loads_balance_force_and_moment():
    p = WheelsetParams(**BASE)
    N0 = WheelsetModel(p).static_wheel_loads
    # vertical: rail forces carry the springs and the wheelset's weight
    assert N0.sum() == pytest.approx(p.Q0_L + p.Q0_R + p.m_ws * p.g, rel=1e-15)
    # moment about the left contact point (x = 0 there, lever arms measured to the right):
    # N_R at 2 e0, Q_L at e0 - y_L, Q_R at e0 + y_R, weight at e0
    lhs = N0[1] * 2 * p.e0
    rhs = p.Q0_L * (p.e0 - p.y_L) + p.Q0_R * (p.e0 + p.y_R) + p.m_ws * p.g * p.e0
    assert lhs == pytest.approx(rhs, rel=1e-14)


def test_generalised_forces_by_virtual_work():
    """Fu's columns are the generalised forces of unit loads: an upward force F at lateral y
    does F (dz - y dtheta), checked by finite virtual displacements of the kinematics."""
    p = WheelsetParams(**BASE)
    m = WheelsetModel(p)
    rng = np.random.default_rng(1)
    for _ in range(5):
        dq = rng.normal(size=2) * 1e-3
        # the springs push down at +y_L (left) and -y_R (right)
        dh = np.array([dq[0] - p.y_L * dq[1], dq[0] + p.y_R * dq[1]])
        assert m.Fu[:, :2].T @ dq == pytest.approx(-dh, rel=1e-14)
        # the rail's spring force k_c r pushes up at +e0 and -e0
        du = np.array([dq[0] - p.e0 * dq[1], dq[0] + p.e0 * dq[1]])
        assert m.Fu[:, 2:].T @ dq == pytest.approx(p.k_c * du, rel=1e-14)
        assert m.H @ dq == pytest.approx(dh, rel=1e-14) and m.U @ dq == pytest.approx(du, rel=1e-14)


def test_wagon_wheelsets_sit_under_the_plate_supports():
    p = wagon()
    front, rear = wagon_wheelsets(p)
    assert (front.y_L, front.y_R, rear.y_L, rear.y_R) == (p.ly1, p.ly4, p.ly2, p.ly3)
    Q0 = WheelsetModel(front).static_wheel_loads.sum() + WheelsetModel(rear).static_wheel_loads.sum()
    assert Q0 == pytest.approx((p.m + 2 * front.m_ws) * p.g, rel=1e-14)
