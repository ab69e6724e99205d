"""Harmonic road or rail waviness, one sine per track:

    z_side(s) = amplitude_side sin(2 pi s / wavelength_side + phase_side)

(left: supports 1, 2; right: 3, 4), with the exact slope. A smooth input: the plate's exact
step with the rates connected converges with dt^2, with h alone with dt (docs/model.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import LEFT, TrackProfile, Vehicle, finite, positive


@dataclass(frozen=True)
class HarmonicTrack(TrackProfile):
    vehicle: Vehicle
    wavelength: tuple[float, float] = (2.0, 2.0)    # (left, right) [m]
    amplitude: tuple[float, float] = (0.005, 0.005)  # [m]
    phase: tuple[float, float] = (0.0, 0.0)         # [rad]

    def __post_init__(self) -> None:
        for i, side in enumerate(("left", "right")):
            positive(f"wavelength_{side}", self.wavelength[i])
            finite(f"amplitude_{side}", self.amplitude[i])
            finite(f"phase_{side}", self.phase[i])

    def _arg(self, side: int, s: np.ndarray) -> np.ndarray:
        i = 0 if side == LEFT else 1
        return 2 * np.pi * np.asarray(s, dtype=float) / self.wavelength[i] + self.phase[i]

    def z(self, side: int, s: np.ndarray) -> np.ndarray:
        i = 0 if side == LEFT else 1
        return self.amplitude[i] * np.sin(self._arg(side, s))

    def dz(self, side: int, s: np.ndarray) -> np.ndarray:
        i = 0 if side == LEFT else 1
        return self.amplitude[i] * 2 * np.pi / self.wavelength[i] * np.cos(self._arg(side, s))

    def ddz(self, side: int, s: np.ndarray) -> np.ndarray:
        i = 0 if side == LEFT else 1
        k = 2 * np.pi / self.wavelength[i]
        return -self.amplitude[i] * k * k * np.sin(self._arg(side, s))
