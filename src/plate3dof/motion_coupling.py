"""Coupling the plate to its wheelsets by motion both ways: stable in any co-simulation master.

Why (issue 18; benchmarks/closed_loop.py measures it): coupled by force, the plate's support
force S_j depends directly on the axle-box rate dh_j through its damper b_j. A generic Jacobi
master reads S right after doStep, before the new dh is set, so the wheelset receives the
damper force of its velocity one step late. The wheelset on its stiff rail contact rings at
about 190 Hz (k_c = 1e9 N/m, 1400 kg); delayed by dt, the damper's force lags that motion by
omega dt, turns from damping into excitation and beats the track damping b_c: the wagon's
loop is unstable for dt from 1.30 to 2.01 ms (growing mode 193 Hz). The damper-jump rule is
not the cause (without it the window is the same), and no interpretation of the inputs inside
the plate removes a delay the master imposes.

The remedy puts each spring-damper's dependence on the fast wheelset's own velocity where that
velocity is known at once, inside the wheelset, and exchanges only motions, which are states on
both sides (no output depends on an input directly, apart from the jump rule's velocity step,
which is O(dt^2)): the plate as it ships takes h_j, dh_j and gives w_j, dw_j (its body motion
above the supports); the wheelset carries a copy of the two axle-box springs and dampers
(k_j, b_j) and takes w_j, dw_j of the plate above them. Each side integrates the same
spring-damper exactly with the other's motion held as a first-order hold; action and reaction
agree to O(dt^2). Measured (numpy, generic Jacobi, the wagon): stable from 0.1 ms to 0.5 s;
at 1 ms on FRA 4 at 120 km/h displacements within 1.2e-4 of their peak and support forces
within 0.29 % (the monolithic model on the same rail samples: 0.29 %), second order.

    M qdd + B qd + K q = Fu u + Fdu du,   u = (w_L, w_R, r_L, r_R)
    K = k_c U^T U + H^T diag(k) H,   B = b_c U^T U + H^T diag(b) H,
    Fu = [H^T diag(k), k_c U^T],   Fdu = [H^T diag(b), b_c U^T]
(U, H as in plate3dof.wheelset: wheel and axle-box heights). States are deviations from the
static equilibrium of the whole vehicle, so the static spring loads Q0 drop out.
"""
from __future__ import annotations

import numpy as np

from .linear_system import LinearSystem
from .params import ParameterError
from .wheelset import WheelsetModel, WheelsetParams


def spring_wheelset_system(ws: WheelsetParams, k: tuple[float, float],
                           b: tuple[float, float]) -> LinearSystem:
    """The wheelset with its two axle-box spring-dampers (k = (k_L, k_R), b = (b_L, b_R), the
    plate's k_j, b_j of the supports above), inputs u = (w_L, w_R, r_L, r_R): the plate's body
    motion above the two springs and the rail heights under the two wheels."""
    k = np.asarray(k, dtype=float)
    b = np.asarray(b, dtype=float)
    for name, v in (("k", k), ("b", b)):
        if v.shape != (2,) or not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ParameterError(name, v.tolist(), f"{name} needs two finite values >= 0 (left, right)")
    m = WheelsetModel(ws)
    H, U = m.H, m.U
    K = m.K + sum(k[i] * np.outer(H[i], H[i]) for i in range(2))
    B = m.B + sum(b[i] * np.outer(H[i], H[i]) for i in range(2))
    Fu = np.hstack([H.T * k, ws.k_c * U.T])
    Fdu = np.hstack([H.T * b, ws.b_c * U.T])
    return LinearSystem(m.M, B, K, Fu, Fdu)


def support_forces(ws: WheelsetParams, k, b, s: np.ndarray, w: np.ndarray,
                   dw: np.ndarray) -> np.ndarray:
    """The wheelset's copy of the springs' forces on the body, S = -k (w - h) - b (dw - dh),
    for its state s (..., 4) and the plate's motion w, dw (..., 2) above it."""
    H = WheelsetModel(ws).H
    s = np.asarray(s, dtype=float)
    h, dh = s[..., :2] @ H.T, s[..., 2:] @ H.T
    return -np.asarray(k) * (np.asarray(w) - h) - np.asarray(b) * (np.asarray(dw) - dh)


# --- inputs that are another component's states: continuous, no damper jump ---------------------
def _start(stepper, u: np.ndarray, continuous: np.ndarray) -> np.ndarray:
    """Where the step's input ramp starts: at the value a continuous input ended with (its
    mismatch with the new value is the master's sampling, not a step of the signal), at the
    new value for the others (a true step acts through the damper-jump rule)."""
    return np.where(continuous, stepper.h_end, np.asarray(u, dtype=float))


def post_jump_continuous(stepper, u: np.ndarray, continuous) -> np.ndarray:
    """The state just after the inputs u were set, the damper-jump rule applied only to the
    inputs that are not flagged continuous."""
    return stepper.post_jump(_start(stepper, u, np.asarray(continuous, dtype=bool)))


def step_continuous(stepper, u: np.ndarray, du: np.ndarray, dt: float, continuous) -> np.ndarray:
    """One exact first-order-hold step (plate3dof.linear_system.FOHStepper) in which each input
    flagged continuous ramps from where it ended to u + du dt (its mismatch spread over the step,
    the spring-damper's impulse equal to the whole displacement, no velocity jump); the others
    are stepped as today (u + du (t - t_k), a jump through the dampers). Every input ends the
    step at u + du dt."""
    c = np.asarray(continuous, dtype=bool)
    u = np.asarray(u, dtype=float)
    du = np.asarray(du, dtype=float)
    start = _start(stepper, u, c)
    rate = np.where(c, (u + du * dt - start) / dt, du)
    return stepper.step(start, rate, dt)


def step_spread(stepper, u: np.ndarray, du: np.ndarray, dt: float) -> np.ndarray:
    """One exact first-order-hold step for inputs that are another component's continuous
    states sampled by a master (the plate FMU's `continuous_inputs`): the springs see the new
    samples u + du (t - t_k), the dampers the rate du + J / dt, J = u - h_end the mismatch with
    where the last step's hold ended. The damper's impulse Fdu J is spread over the step rather
    than a velocity jump at t_k (the dampers' total impulse stays Fdu times the total travel,
    as with the jump rule), so the state is continuous and a generic master reads the motion
    right after the step. The springs take the samples, not a ramp from h_end (what
    `step_continuous` does): an axle box ringing at 190 Hz would reach them with a lag of
    O(omega^2 dt^2) of that motion. The hold ends at u + du dt."""
    u = np.asarray(u, dtype=float)
    du = np.asarray(du, dtype=float)
    sysm, d = stepper.system, stepper.cache(dt)
    F0 = sysm.Fu @ u + sysm.Fdu @ (du + (u - stepper.h_end) / dt)
    F1 = sysm.Fu @ du
    stepper.s = d.Phi @ stepper.s + d.Gamma0 @ F0 + d.Gamma1 @ F1
    stepper.h_end = u + du * dt
    return stepper.s
