"""The paper's Heaviside excitation: a step of the support heights at one time.

h_j(t) = amplitude * mask_j * H(t - t_step), H right-continuous (H(0) = 1), dh = 0: at the step
time itself the output is already the stepped value, as the plate's jump rule expects.
The mask is one of the paper's cases E0..E5 (docs/model.md) or free.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import ParameterError
from ..scenarios import EXCITATION_CASES
from .base import Profile, finite, reached

CASES: tuple[str, ...] = tuple(EXCITATION_CASES)   # index 0..5 = E0..E5
CUSTOM = -1                                        # case index: use the free mask


def case_mask(case: int, mask=None) -> tuple[float, float, float, float]:
    """Support mask of case index 0..5 (E0..E5), or the given mask for case -1."""
    if case == CUSTOM:
        if mask is None:
            raise ParameterError("mask1..mask4", mask, "case -1 needs the four mask values")
        m = tuple(finite(f"mask{j}", x) for j, x in enumerate(mask, start=1))
        if len(m) != 4:
            raise ParameterError("mask1..mask4", mask, "the mask has four values")
        return m  # type: ignore[return-value]
    if not (isinstance(case, (int, np.integer)) and 0 <= case < len(CASES)):
        raise ParameterError("case", case, f"case is -1 (free mask) or 0..{len(CASES) - 1} "
                                           f"for {', '.join(CASES)}")
    return EXCITATION_CASES[CASES[case]]


@dataclass(frozen=True)
class HeavisideProfile(Profile):
    mask: tuple[float, float, float, float]
    amplitude: float = 1.0
    t_step: float = 0.0

    def __post_init__(self) -> None:
        finite("amplitude", self.amplitude)
        finite("t_step", self.t_step)

    @classmethod
    def case(cls, case: int | str, amplitude: float = 1.0, t_step: float = 0.0,
             mask=None) -> "HeavisideProfile":
        idx = CASES.index(case) if isinstance(case, str) and case in CASES else case
        return cls(case_mask(idx, mask), amplitude, t_step)  # type: ignore[arg-type]

    def h(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        on = reached(t, self.t_step)[..., None]
        return np.where(on, self.amplitude * np.asarray(self.mask), 0.0)

    def dh(self, t) -> np.ndarray:
        return np.zeros(np.shape(t) + (4,))

    def ddh(self, t) -> np.ndarray:
        return np.zeros(np.shape(t) + (4,))
