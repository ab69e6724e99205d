"""The exact stepper of docs/model.md: the co-simulation step with first-order-hold input, exact.

Over [t_k, t_k + dt] the input is h_k + dh_k (t - t_k); one augmented matrix exponential per
step size (cached) makes the step exact. A jump J of h at t_k (h_k minus the value the previous
step ended with) is a Heaviside through the dampers: qd jumps by M^-1 G diag(b) J, q does not.

The plate is one instance of plate3dof.linear_system (Fu = G diag(k), Fdu = G diag(b)): the
discretisation, its cache and the step live there, shared with the wheelset and the vehicle.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linear_system import Discretisation, DiscretisationCache, FOHStepper, SystemState
from .model import PlateModel
from .params import PlateParams

__all__ = ["Discretisation", "DiscretisationCache", "ExactStepper", "StepperState"]


@dataclass(frozen=True)
class StepperState(SystemState):
    """Everything the plate's stepper carries from one step to the next: s (6,) the state
    (q, qd) before any jump at the current time, h_end (4,) the input at the end of the last step."""

    @classmethod
    def from_list(cls, values: list[float]) -> "StepperState":
        a = np.asarray(values, dtype=float)
        if a.shape != (10,):
            raise ValueError(f"stepper state needs 10 numbers, got {a.shape}")
        return cls(a[:6].copy(), a[6:].copy())


class ExactStepper(FOHStepper):
    """Explicit-state exact stepper. `step` advances; `state`/`set_state` save and restore."""

    state_type = StepperState

    def __init__(self, params: PlateParams | PlateModel, state: StepperState | None = None):
        self.model = params if isinstance(params, PlateModel) else PlateModel(params)
        super().__init__(self.model.system, state)

    @staticmethod
    def at_rest() -> StepperState:
        """At rest in the h = 0 equilibrium: a step of h at t0 acts as the paper's Heaviside."""
        return StepperState(np.zeros(6), np.zeros(4))

    def at_rest_state(self) -> StepperState:
        return self.at_rest()
