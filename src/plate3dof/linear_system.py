"""One linear mechanical system and its exact first-order-hold step (docs/model.md, method 2).

    M qdd + B qd + K q = Fu u + Fdu du          s = (q, qd),  sd = A s + Bu u + Bdu du

u are the inputs (the plate's support heights h, a wheelset's rails and spring forces, a
vehicle's rails), du their rates. Over a communication step [t_k, t_k + dt] the input is
u_k + du_k (t - t_k); the generalised force is then F0 + F1 tau with F0 = Fu u_k + Fdu du_k,
F1 = Fu du_k, and one augmented matrix exponential per step size (cached) makes the step exact.
A jump J of u at t_k (u_k minus the value the previous step ended with) is a Heaviside through
the dampers: qd jumps by M^-1 Fdu J, q does not (the damper-jump rule).

The plate (plate3dof.model.PlateModel.system), the wheelset and the 7-DOF vehicle are instances;
plate3dof.stepper.ExactStepper is this module's stepper on the plate. Like scipy.signal's
StateSpace, one object is one linear system; `state_space` returns that object.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """M qdd + B qd + K q = Fu u + Fdu du. M (n, n) positive definite; Fu, Fdu (n, n_u)."""

    M: np.ndarray
    B: np.ndarray
    K: np.ndarray
    Fu: np.ndarray
    Fdu: np.ndarray

    def __post_init__(self) -> None:
        n = np.shape(self.M)[0]
        for name in ("M", "B", "K"):
            if np.shape(getattr(self, name)) != (n, n):
                raise ValueError(f"{name} must be ({n}, {n}), got {np.shape(getattr(self, name))}")
        if np.ndim(self.Fu) != 2 or np.shape(self.Fu)[0] != n or np.shape(self.Fdu) != np.shape(self.Fu):
            raise ValueError(f"Fu and Fdu must both be ({n}, n_u), got {np.shape(self.Fu)} and "
                             f"{np.shape(self.Fdu)}")

    @property
    def n(self) -> int:
        """Degrees of freedom (the state has 2 n entries)."""
        return int(np.shape(self.M)[0])

    @property
    def n_inputs(self) -> int:
        return int(np.shape(self.Fu)[1])

    @cached_property
    def Minv(self) -> np.ndarray:
        return np.linalg.inv(self.M)

    @cached_property
    def A(self) -> np.ndarray:
        n = self.n
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -self.Minv @ self.K
        A[n:, n:] = -self.Minv @ self.B
        return A

    @cached_property
    def Bu(self) -> np.ndarray:
        return np.vstack([np.zeros((self.n, self.n_inputs)), self.Minv @ self.Fu])

    @cached_property
    def Bdu(self) -> np.ndarray:
        """Also the velocity jump per unit jump of u (Heaviside through the dampers)."""
        return np.vstack([np.zeros((self.n, self.n_inputs)), self.Minv @ self.Fdu])

    def derivative(self, s: np.ndarray, u: np.ndarray, du: np.ndarray) -> np.ndarray:
        return self.A @ s + self.Bu @ u + self.Bdu @ du

    def equilibrium(self, u: np.ndarray) -> np.ndarray:
        """State at rest in equilibrium on constant inputs u: K q = Fu u."""
        q = np.linalg.solve(self.K, self.Fu @ np.asarray(u, float))
        return np.concatenate([q, np.zeros(self.n)])

    def on_ramp(self, u: np.ndarray, du: np.ndarray) -> np.ndarray:
        """The state of the steady response to the ramp u + du t at t = 0 (no transient):
        q = q0 + qd t with K qd = Fu du and K q0 + B qd = Fu u + Fdu du."""
        du = np.asarray(du, float)
        qd = np.linalg.solve(self.K, self.Fu @ du)
        q = np.linalg.solve(self.K, self.Fu @ np.asarray(u, float) + self.Fdu @ du - self.B @ qd)
        return np.concatenate([q, qd])

    @cached_property
    def cache(self) -> "DiscretisationCache":
        return DiscretisationCache(self)

    def state_space(self, C: np.ndarray, Du: np.ndarray, Ddu: np.ndarray):
        """scipy.signal.StateSpace with inputs (u, du) and outputs y = C s + Du u + Ddu du."""
        from scipy.signal import StateSpace
        return StateSpace(self.A, np.hstack([self.Bu, self.Bdu]), C, np.hstack([Du, Ddu]))


def _system(model) -> LinearSystem:
    """A LinearSystem, or a model carrying one as `.system` (PlateModel, WheelsetModel, ...)."""
    return model if isinstance(model, LinearSystem) else model.system


class Discretisation:
    """One step size dt: s(dt) = Phi s + Gamma0 F0 + Gamma1 F1 for the generalised force
    F(t_k + tau) = F0 + F1 tau, F0 = Fu u_k + Fdu du_k, F1 = Fu du_k.

    Working with F rather than with u keeps symmetry exact: for a symmetric plate under
    symmetric excitation the roll and pitch forces are exactly 0, and so stay roll and pitch."""

    def __init__(self, model, dt: float):
        from scipy.linalg import expm   # on first use: plate3dof.model imports this module

        sysm = _system(model)
        n = sysm.n
        Z = np.zeros((4 * n, 4 * n))
        Z[:2 * n, :2 * n] = sysm.A
        Z[n:2 * n, 2 * n:3 * n] = sysm.Minv     # sd = A s + [0; M^-1] F
        Z[2 * n:3 * n, 3 * n:] = np.eye(n)      # dF/dt = F1, dF1/dt = 0 within the step
        E = expm(Z * dt)
        self.Phi = E[:2 * n, :2 * n]
        self.Gamma0 = E[:2 * n, 2 * n:3 * n]
        self.Gamma1 = E[:2 * n, 3 * n:]


class DiscretisationCache:
    """Per-step-size cache (bounded): a master with a few step sizes pays expm a few times."""

    def __init__(self, model, maxsize: int = 16):
        self.model, self.maxsize = model, maxsize
        self._d: OrderedDict[float, Discretisation] = OrderedDict()

    def __call__(self, dt: float) -> Discretisation:
        d = self._d.get(dt)
        if d is None:
            d = self._d[dt] = Discretisation(self.model, dt)
            if len(self._d) > self.maxsize:
                self._d.popitem(last=False)
        else:
            self._d.move_to_end(dt)
        return d


@dataclass(frozen=True)
class SystemState:
    """Everything the stepper carries from one step to the next."""

    s: np.ndarray      # (2 n,) state (q, qd) before any jump at the current time
    h_end: np.ndarray  # (n_u,) value the input held at the end of the last step

    def to_list(self) -> list[float]:
        return [float(v) for v in np.concatenate([self.s, self.h_end])]


class FOHStepper:
    """Explicit-state exact first-order-hold stepper of one LinearSystem. `step` advances;
    `state`/`set_state` save and restore. The input is called h as in the plate (its u)."""

    state_type = SystemState

    def __init__(self, system: LinearSystem, state: SystemState | None = None):
        self.system = _system(system)
        self.cache = DiscretisationCache(self.system)
        self.set_state(state or self.at_rest_state())

    def at_rest_state(self) -> SystemState:
        """At rest in the u = 0 equilibrium: a step of u at t0 acts as a Heaviside."""
        return self.state_type(np.zeros(2 * self.system.n), np.zeros(self.system.n_inputs))

    def on_inputs(self, h0: np.ndarray, dh0: np.ndarray | None = None) -> SystemState:
        """At rest in equilibrium on the initial inputs: a profile starts without a jump.
        With dh0: riding the ramp h0 + dh0 t instead (`LinearSystem.on_ramp`), which a stiff
        contact needs (at rest on moving rails a wheelset starts with a velocity step)."""
        h0 = np.asarray(h0, dtype=float)
        s = self.system.equilibrium(h0) if dh0 is None else self.system.on_ramp(h0, dh0)
        return self.state_type(s, h0.copy())

    @property
    def state(self) -> SystemState:
        return self.state_type(self.s.copy(), self.h_end.copy())

    def set_state(self, state: SystemState) -> None:
        self.s = np.array(state.s, dtype=float)
        self.h_end = np.array(state.h_end, dtype=float)

    def post_jump(self, h: np.ndarray) -> np.ndarray:
        """The state just after the inputs h have been applied at the current time."""
        J = np.asarray(h, dtype=float) - self.h_end
        return self.s + np.concatenate([np.zeros(self.system.n), self.system.Minv @ (self.system.Fdu @ J)])

    def step(self, h: np.ndarray, dh: np.ndarray, dt: float, jump_rule: bool = True) -> np.ndarray:
        """Advance by dt with input h + dh (t - t_k). Returns the new state (before any jump at
        the new time). jump_rule=False exists only to show why the rule is needed."""
        h = np.asarray(h, dtype=float)
        dh = np.asarray(dh, dtype=float)
        d = self.cache(dt)
        s = self.post_jump(h) if jump_rule else self.s
        F0 = self.system.Fu @ h + self.system.Fdu @ dh
        F1 = self.system.Fu @ dh
        self.s = d.Phi @ s + d.Gamma0 @ F0 + d.Gamma1 @ F1
        self.h_end = h + dh * dt
        return self.s


def march(stepper: FOHStepper, h: np.ndarray, dh: np.ndarray, dt: float,
          jump_rule: bool = True) -> np.ndarray:
    """States (N, 2 n) just after the inputs at each communication point acted (right-
    continuous, as plate3dof.simulate.simulate_exact records them), for inputs sampled there."""
    h = np.asarray(h, dtype=float)
    dh = np.asarray(dh, dtype=float)
    n = len(h)
    s = np.empty((n, 2 * stepper.system.n))
    for k in range(n):
        s[k] = stepper.post_jump(h[k]) if jump_rule else stepper.s
        if k < n - 1:
            stepper.step(h[k], dh[k], dt, jump_rule=jump_rule)
    return s
