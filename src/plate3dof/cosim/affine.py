"""The library's exact step and output map as two matrices, for a cheap FMU step.

With x = (s, h_end, h, dh) (6 + 4 + 4 + 4): ExactStepper.step is linear in x and OutputMap of
the post-jump state is affine in x. Both maps are *sampled from the library* (ExactStepper on
the 18 unit vectors; OutputMap.matrices composed with the sampled post-jump map), never
re-derived, so the physics stays in plate3dof.stepper and plate3dof.outputs; what changes is
only the cost per step: one 10x18 and one n_out x 18 matrix product instead of some thirty
small numpy calls. The results agree with the library to rounding (tests: <= 1e-12 relative).
With continuous=True (the FMU's continuous_inputs) the step is plate3dof.motion_coupling's
step_spread and the outputs are those of the state before any jump.
"""
from __future__ import annotations

from collections import OrderedDict

import numpy as np

from ..motion_coupling import step_spread
from ..outputs import OutputMap
from ..stepper import ExactStepper, StepperState

N_X = 18                       # s (6), h_end (4), h (4), dh (4)
S, H_END, H, DH = slice(0, 6), slice(6, 10), slice(10, 14), slice(14, 18)


class AffinePlate:
    """z_next = step_matrix(dt) @ x  (z = x[:10] = (s, h_end));  y = W @ x + y0."""

    def __init__(self, omap: OutputMap, maxsize: int = 16, continuous: bool = False):
        self.omap = omap
        self.stepper = ExactStepper(omap.model)
        self.maxsize = maxsize
        self.continuous = continuous
        self._steps: OrderedDict[float, np.ndarray] = OrderedDict()
        eye = np.eye(N_X)
        post = np.empty((6, N_X))  # post_jump: the state just after the inputs h have acted
        for i in range(N_X):
            self.stepper.set_state(StepperState(eye[i, S], eye[i, H_END]))
            post[:, i] = eye[i, S] if continuous else self.stepper.post_jump(eye[i, H])
        C, Dh, Dr, y0 = omap.matrices
        W = C @ post
        W[:, H] += Dh
        W[:, DH] += Dr
        self.W, self.y0 = W, y0

    def step_matrix(self, dt: float) -> np.ndarray:
        """(10, 18): ExactStepper.step(h, dh, dt) sampled on the unit vectors (cached per dt)."""
        m = self._steps.get(dt)
        if m is not None:
            self._steps.move_to_end(dt)
            return m
        eye = np.eye(N_X)
        m = np.empty((10, N_X))
        for i in range(N_X):
            self.stepper.set_state(StepperState(eye[i, S], eye[i, H_END]))
            m[:6, i] = (step_spread(self.stepper, eye[i, H], eye[i, DH], dt) if self.continuous
                        else self.stepper.step(eye[i, H], eye[i, DH], dt))
            m[6:, i] = self.stepper.h_end
        self._steps[dt] = m
        if len(self._steps) > self.maxsize:
            self._steps.popitem(last=False)
        return m

    def outputs(self, x: np.ndarray) -> np.ndarray:
        return self.W @ x + self.y0

    def initial_state(self, on_inputs: bool, h0: np.ndarray, dh0: np.ndarray | None = None) -> np.ndarray:
        """z = (s, h_end) at rest: in the h = 0 equilibrium, or in equilibrium on h0; with dh0
        (and on_inputs) riding the ramp h0 + dh0 t instead."""
        st = self.stepper.on_inputs(h0, dh0) if on_inputs else ExactStepper.at_rest()
        return np.concatenate([st.s, st.h_end])
