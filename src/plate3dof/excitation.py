"""Piecewise-linear support excitation: sums of Heavisides and ramps per support.

h_j(t) = sum_i a_ij H(t - t_i) + sum_i r_ij (t - t_i) H(t - t_i),  H right-continuous (H(0) = 1),
so that sampling at a communication point gives the value just after a step there.

The linear model's scale-free input (unit steps for the closed form and the paper's
normalised responses): amplitudes are only required finite. The plausibility rules of a real
track (heights in metres, speeds, track length: docs/sources.md) belong to the track sources
of plate3dof.profiles, where a user describes a road or a rail.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .params import ParameterError


def _vec4(values, name: str = "amplitude") -> tuple[float, float, float, float]:
    try:
        a = np.broadcast_to(np.asarray(values, dtype=float), (4,))
    except ValueError:
        raise ParameterError(name, values, f"{name} is one number or four (supports 1..4)") from None
    if not np.all(np.isfinite(a)):
        raise ParameterError(name, tuple(a.tolist()), f"every {name} must be finite")
    return tuple(float(v) for v in a)  # type: ignore[return-value]


def _time(t0) -> float:
    t = float(t0)
    if not math.isfinite(t):
        raise ParameterError("t0", t0, "t0 must be finite")
    return t


@dataclass(frozen=True)
class Excitation:
    """steps: ((t0, (a1..a4)), ...) Heavisides; ramps: ((t0, (r1..r4)), ...) ramps [m/s]."""

    steps: tuple[tuple[float, tuple[float, float, float, float]], ...] = ()
    ramps: tuple[tuple[float, tuple[float, float, float, float]], ...] = field(default=())

    @classmethod
    def heaviside(cls, amplitude=1.0, t0: float = 0.0) -> "Excitation":
        """Step of the given amplitude (scalar or per support, e.g. a case mask) at t0."""
        return cls(steps=((_time(t0), _vec4(amplitude)),))

    @classmethod
    def ramp(cls, rate, t0: float = 0.0) -> "Excitation":
        return cls(ramps=((_time(t0), _vec4(rate, "rate")),))

    def __add__(self, other: "Excitation") -> "Excitation":
        return Excitation(self.steps + other.steps, self.ramps + other.ramps)

    @property
    def times(self) -> list[float]:
        """Times where h or dh is not smooth (where an ODE solver must stop and restart)."""
        return sorted({t for t, _ in self.steps} | {t for t, _ in self.ramps})

    def h(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)[..., None]
        out = np.zeros(t.shape[:-1] + (4,))
        for t0, a in self.steps:
            out = out + np.where(t >= t0, np.asarray(a), 0.0)
        for t0, r in self.ramps:
            out = out + np.where(t >= t0, np.asarray(r) * (t - t0), 0.0)
        return out

    def dh(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)[..., None]
        out = np.zeros(t.shape[:-1] + (4,))
        for t0, r in self.ramps:
            out = out + np.where(t >= t0, np.asarray(r), 0.0)
        return out
