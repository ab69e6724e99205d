"""One rigid railway wheelset with its two axle boxes, linear, small motion (issue 18's spec).

Coordinates q = (z, theta): vertical displacement of the wheelset's centre (up positive) and
roll with the plate's sign convention, so that a point at lateral coordinate y (left positive)
rises z - y theta (docs/model.md's w_A = w + x phi_y - y phi_x with x = 0). States are
deviations from the static equilibrium on r = 0 under the static spring loads Q0.

    wheel heights        u_L = z - e0 theta,   u_R = z + e0 theta
    axle-box heights     h_L = z - y_L theta,  h_R = z + y_R theta     (what the plate's h_j take)
    wheel-rail forces    N = N0 + k_c (r - u) + b_c (dr - du)         (compression positive)
    m_ws z''     =  (N_L - N0_L) + (N_R - N0_R) - (Q_L - Q0_L) - (Q_R - Q0_R)
    J_ws theta'' = -e0 (N_L - N0_L) + e0 (N_R - N0_R) + y_L (Q_L - Q0_L) - y_R (Q_R - Q0_R)

The moment of an upward force F at lateral y is -y F: by virtual work, F does F (dz - y dtheta).
Statics: N0_L + N0_R = Q0_L + Q0_R + m_ws g and e0 (N0_L - N0_R) = y_L Q0_L - y_R Q0_R.

As a linear mechanical system M qdd + B qd + K q = Fu u + Fdu du (plate3dof.linear_system) its
inputs are u = (Q_L - Q0_L, Q_R - Q0_R, r_L, r_R): the dynamic spring forces (the plate's -S_j)
and the rail heights. No FMI import.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .params import G_STANDARD, ParameterError, _is_real, _p


@dataclass(frozen=True)
class WheelsetParams:
    """A rigid wheelset (bounce and roll) on the rail under two axle-box springs. Frozen."""

    m_ws: float = _p("kg", "mass of the wheelset with its two axle boxes")
    J_ws: float = _p("kg.m2", "roll inertia of the wheelset with its axle boxes about its centre")
    e0: float = _p("m", "half the lateral distance of the two wheel-rail contact points")
    y_L: float = _p("m", "lateral distance of the left axle-box spring from the centre (at +y_L)")
    y_R: float = _p("m", "lateral distance of the right axle-box spring from the centre (at -y_R)")
    k_c: float = _p("N/m", "wheel-rail stiffness per wheel (Hertz contact in series with the track)")
    b_c: float = _p("N.s/m", "wheel-rail damping per wheel (the track's)")
    Q0_L: float = _p("N", "static load of the left axle-box spring (the plate's Q0_j)")
    Q0_R: float = _p("N", "static load of the right axle-box spring (the plate's Q0_j)")
    g: float = _p("m/s2", "gravitational acceleration (static loads only)", G_STANDARD)

    def __post_init__(self) -> None:
        validate_wheelset(self)

    def replace(self, **changes: float) -> "WheelsetParams":
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}


WHEELSET_PARAMETER_NAMES: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(WheelsetParams))


def validate_wheelset(p: WheelsetParams) -> None:
    """Raise ParameterError naming the first parameter that breaks a rule: every parameter a
    finite real number; m_ws, J_ws > 0 (mass matrix positive definite); e0, y_L, y_R > 0
    (positive lengths); k_c > 0 (without contact stiffness the wheelset has no equilibrium);
    b_c >= 0; g >= 0. Q0_L, Q0_R may have any sign (a negative one is a spring in tension)."""
    for name in WHEELSET_PARAMETER_NAMES:
        v = getattr(p, name)
        if not _is_real(v):
            raise ParameterError(name, v, "must be a real number")
        if not math.isfinite(v):
            raise ParameterError(name, v, "must be finite")
    for name in ("m_ws", "J_ws"):
        if getattr(p, name) <= 0:
            raise ParameterError(name, getattr(p, name), f"{name} > 0 (mass matrix positive definite)")
    for name in ("e0", "y_L", "y_R"):
        if getattr(p, name) <= 0:
            raise ParameterError(name, getattr(p, name), f"{name} > 0 (lateral distances are positive lengths)")
    if p.k_c <= 0:
        raise ParameterError("k_c", p.k_c, "k_c > 0 (the wheelset stands on its wheel-rail contacts)")
    if p.b_c < 0:
        raise ParameterError("b_c", p.b_c, "b_c >= 0")
    if p.g < 0:
        raise ParameterError("g", p.g, "g >= 0")


@dataclass(frozen=True, eq=False)
class WheelsetModel:
    """All matrices of one wheelset, computed once. q = (z, theta), s = (q, qd)."""

    p: WheelsetParams

    @cached_property
    def U(self) -> np.ndarray:
        """2x2: rows map q to the wheel heights (u_L, u_R)."""
        return np.array([[1.0, -self.p.e0], [1.0, self.p.e0]])

    @cached_property
    def H(self) -> np.ndarray:
        """2x2: rows map q to the axle-box heights (h_L, h_R) at the two spring positions."""
        return np.array([[1.0, -self.p.y_L], [1.0, self.p.y_R]])

    @cached_property
    def M(self) -> np.ndarray:
        return np.diag([self.p.m_ws, self.p.J_ws])

    @cached_property
    def K(self) -> np.ndarray:
        """k_c sum over the wheels of u_i u_i^T (each wheel's term alone: exactly symmetric)."""
        return self.p.k_c * sum(np.outer(r, r) for r in self.U)

    @cached_property
    def B(self) -> np.ndarray:
        return self.p.b_c * sum(np.outer(r, r) for r in self.U)

    @cached_property
    def Fu(self) -> np.ndarray:
        """2x4: generalised force per unit input u = (Q_L - Q0_L, Q_R - Q0_R, r_L, r_R): the
        springs push down at the axle boxes (-H^T), the rail's stiffness pushes up (k_c U^T)."""
        return np.hstack([-self.H.T, self.p.k_c * self.U.T])

    @cached_property
    def Fdu(self) -> np.ndarray:
        """2x4: per unit input rate; only the rail rates act, through the track damping."""
        return np.hstack([np.zeros((2, 2)), self.p.b_c * self.U.T])

    @cached_property
    def static_wheel_loads(self) -> np.ndarray:
        """(N0_L, N0_R) from the two static equations (force and moment balance)."""
        p = self.p
        total = p.Q0_L + p.Q0_R + p.m_ws * p.g
        moment = (p.y_L * p.Q0_L - p.y_R * p.Q0_R) / p.e0
        return np.array([0.5 * (total + moment), 0.5 * (total - moment)])

    @cached_property
    def system(self):
        """The wheelset as a plate3dof.linear_system.LinearSystem (inputs as in the module doc)."""
        from .linear_system import LinearSystem
        return LinearSystem(self.M, self.B, self.K, self.Fu, self.Fdu)

    def inputs(self, Q: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The system's inputs u (..., 4) from total spring loads Q (..., 2) and rails r (..., 2)."""
        p = self.p
        return np.concatenate([np.asarray(Q, float) - np.array([p.Q0_L, p.Q0_R]),
                               np.asarray(r, float)], axis=-1)

    def input_rates(self, dQ: np.ndarray, dr: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(dQ, float), np.asarray(dr, float)], axis=-1)

    def outputs(self, s: np.ndarray, r: np.ndarray, dr: np.ndarray) -> dict[str, np.ndarray]:
        """h (..., 2), dh (states only), N (..., 2) (feedthrough from r, dr only), the
        unloading (N0 - N)/N0 and the lift-off flag N < 0 per wheel."""
        s = np.asarray(s, float)
        q, qd = s[..., :2], s[..., 2:]
        N0 = self.static_wheel_loads
        N = N0 + self.p.k_c * (np.asarray(r, float) - q @ self.U.T) \
            + self.p.b_c * (np.asarray(dr, float) - qd @ self.U.T)
        unload = np.divide(N0 - N, N0, out=np.zeros_like(N), where=N0 != 0)
        return {"h": q @ self.H.T, "dh": qd @ self.H.T, "N": N, "unload": unload,
                "lift_off": N < 0}
