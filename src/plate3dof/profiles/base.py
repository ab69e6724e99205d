"""What every track profile shares: the vehicle geometry and the h(t), dh(t) interface.

A profile gives, for times t (any shape), the heights h (..., 4) under the four supports and
their exact rates dh (..., 4). Track-based profiles describe the ground as two tracks (left,
right) along the travelled distance s and map them to the supports through the vehicle:

    support j is at s_j(t) = s0 + v t + X_j,  X = (lx1, -lx2, -lx3, lx4)   (docs/model.md, P1..P4)
    supports 1, 2 run on the left track, 3, 4 on the right one
    h_j(t) = z_side(j)(s_j(t)),   dh_j(t) = v z'_side(j)(s_j(t))

so a rear support meets what the front one met (X_front - X_rear) / v later. No FMI import.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..params import ParameterError

LEFT, RIGHT = 0, 1
SIDE_OF_SUPPORT = (LEFT, LEFT, RIGHT, RIGHT)           # supports 1, 2 left; 3, 4 right
FRONT_REAR_SIGN = np.array([1.0, -1.0, -1.0, 1.0])     # X_j = sign_j lx_j (1, 4 front)
SIDE_NAMES = {"left": (LEFT,), "right": (RIGHT,), "both": (LEFT, RIGHT)}

# A step (in time or along the track) counts as reached within this relative tolerance:
# communication times arrive as t + dt, computed by the master, and may fall an ulp or a few
# short of the step time they were meant to hit.
EVENT_RTOL = 1e-12


def reached(x: np.ndarray, at: float) -> np.ndarray:
    """x >= at, right-continuous, with the EVENT_RTOL tolerance."""
    return np.asarray(x) >= at - EVENT_RTOL * max(1.0, abs(at))


def finite(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(name, value, f"{name} must be finite")
    return v


def positive(name: str, value: float) -> float:
    v = finite(name, value)
    if v <= 0:
        raise ParameterError(name, value, f"{name} > 0")
    return v


@dataclass(frozen=True)
class Vehicle:
    """Speed and support geometry, named as the plate's parameters (lx1..lx4, ly1..ly4)."""

    v: float
    lx: tuple[float, float, float, float]
    ly: tuple[float, float, float, float]
    s0: float = 0.0

    def __post_init__(self) -> None:
        v = finite("v", self.v)
        if v < 0:
            raise ParameterError("v", self.v, "v >= 0 (the vehicle drives forward, towards +X)")
        for stem, vals in (("lx", self.lx), ("ly", self.ly)):
            if len(vals) != 4:
                raise ParameterError(stem, vals, f"{stem} needs four values ({stem}1..{stem}4)")
            for j, x in enumerate(vals, start=1):
                positive(f"{stem}{j}", x)
        finite("s0", self.s0)

    @classmethod
    def from_values(cls, values: Mapping[str, float]) -> "Vehicle":
        """From a parameter mapping with v, s0, lx1..lx4, ly1..ly4 (the FMU parameter names)."""
        return cls(v=float(values["v"]), s0=float(values.get("s0", 0.0)),
                   lx=tuple(float(values[f"lx{j}"]) for j in range(1, 5)),  # type: ignore[arg-type]
                   ly=tuple(float(values[f"ly{j}"]) for j in range(1, 5)))  # type: ignore[arg-type]

    @property
    def X(self) -> np.ndarray:
        """Support positions along the track relative to the geometric centre C."""
        return FRONT_REAR_SIGN * np.asarray(self.lx)

    @property
    def track_width(self) -> float:
        """Mean distance between the left and the right supports, (ly1 + ly2 + ly3 + ly4)/2."""
        return float(sum(self.ly)) / 2.0

    def positions(self, t) -> np.ndarray:
        """s_j(t) (..., 4): where each support is along the track at time t."""
        t = np.asarray(t, dtype=float)
        return self.s0 + self.v * t[..., None] + self.X

    def delay(self, front: int, rear: int) -> float:
        """Time after support `front` (1-based) by which support `rear` reaches the same point."""
        X = self.X
        return float((X[front - 1] - X[rear - 1]) / self.v)


class Profile(ABC):
    """h(t) and its exact rate dh(t) under the four supports (both (..., 4) for t of shape (...))."""

    @abstractmethod
    def h(self, t) -> np.ndarray: ...

    @abstractmethod
    def dh(self, t) -> np.ndarray: ...

    def ddh(self, t) -> np.ndarray:
        """The exact second derivative d2h/dt2 (..., 4): what the source FMUs output as ddh_j
        so that a wheelset can hold the rail as r + dr tau + ddr tau^2 / 2 over a step (issue
        27). 0 where the profile is piecewise linear; at a kink or an edge the right-hand
        value (the jump rule carries the rest)."""
        raise NotImplementedError(f"{type(self).__name__} has no second derivative")

    def h_dh_ddh(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(h(t), dh(t), ddh(t)) at once (for the source FMUs, one time per step)."""
        h, dh = self.h_dh(t)
        return h, dh, self.ddh(t)

    def pair(self) -> tuple:
        """(h, dh) as the function pair plate3dof.simulate.simulate_ivp accepts."""
        return self.h, self.dh

    def h_dh(self, t) -> tuple[np.ndarray, np.ndarray]:
        """(h(t), dh(t)) at once, the same numbers; a profile that can share work between the
        two (the random tracks: one cos and sin per harmonic for both) overrides it. For
        callers that need both per step (the pythonfmu source FMUs)."""
        return self.h(t), self.dh(t)

    def stepper(self) -> "Profile":
        """An object whose h_dh(t) gives this profile's values at successive times, for callers
        that evaluate one time per step (the pythonfmu source FMUs). Here the profile
        itself; a random track returns its phasor recurrence (random_track.PhasorStepper, 20x
        and more faster per step), which differs from h_dh by the direct sum's rounding."""
        return self


class TrackProfile(Profile):
    """A profile given by two tracks z_left(s), z_right(s) and a vehicle driving over them."""

    vehicle: Vehicle

    @abstractmethod
    def z(self, side: int, s: np.ndarray) -> np.ndarray:
        """Track height [m] at distances s (any shape) on one side (LEFT or RIGHT)."""

    @abstractmethod
    def dz(self, side: int, s: np.ndarray) -> np.ndarray:
        """Track slope dz/ds [1] at distances s on one side."""

    def _per_support(self, fn, t) -> np.ndarray:
        s = self.vehicle.positions(t)
        out = np.empty_like(s)
        for side, cols in ((LEFT, [0, 1]), (RIGHT, [2, 3])):
            out[..., cols] = fn(side, s[..., cols])
        return out

    def ddz(self, side: int, s: np.ndarray) -> np.ndarray:
        """Track curvature d2z/ds2 [1/m] at distances s on one side."""
        raise NotImplementedError(f"{type(self).__name__} has no second derivative")

    def h(self, t) -> np.ndarray:
        return self._per_support(self.z, t)

    def ddh(self, t) -> np.ndarray:
        """d2h/dt2 = v^2 z''(s_j) (s_j = s0 + v t + X_j)."""
        return self.vehicle.v ** 2 * self._per_support(self.ddz, t)

    def dh(self, t) -> np.ndarray:
        return self.vehicle.v * self._per_support(self.dz, t)
