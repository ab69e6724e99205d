"""Random two-track profiles by harmonic superposition, so h and dh are exact.

Each track is z(s) = Re sum_k C_k exp(i 2 pi n_k s) over K equally spaced spatial frequencies
n_k = n_min + (k + 1/2) dn, dn = (n_max - n_min) / K, with |C_k|^2 / 2 = G(n_k) dn: the
variance in each band is that of the one-sided PSD G, and a Welch estimate with segments
shorter than the period 1/dn sees G (equal spacing makes the sum over the window's kernel
exact). Phases are uniform random from numpy's default_rng(seed): one seed, one road, the same
numbers on every machine numpy's generator is stable on.

- road (ISO 8608): C_left = A e^{i phi}, C_right = A e^{i (phi + sigma_k arccos gamma(n_k))},
  sigma_k = +-1 alternating: both tracks have exactly G, and the real cross-spectrum is
  gamma G, i.e. the coherence (magnitude) is gamma(n) of the chosen model;
- rail (FRA, German): centreline z_v and cross-level c (see spectra), C_left = C_v + C_c / 2,
  C_right = C_v - C_c / 2 with C_c in quadrature to C_v (phase phi + sigma_k pi/2, sigma_k
  alternating): z_v and c are uncorrelated, and the centreline has exactly Sv, the difference
  exactly Sc and each rail exactly Sv + Sc/4 (independent phases would make the rails' PSD
  scatter by the random cross term of each harmonic).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..params import ParameterError
from .base import LEFT, RIGHT, TrackProfile, Vehicle, finite, positive
from .spectra import ISO_WAVINESS, exponential_coherence, iso8608_psd, rail_psd

MAX_HARMONICS = 100_000
_CHUNK = 1 << 21   # elements of the (points x harmonics) work array at a time


def frequencies(n_min: float, n_max: float, n_harmonics: int) -> tuple[np.ndarray, float]:
    """Band centres n_k and the spacing dn."""
    positive("n_min", n_min)
    if not finite("n_max", n_max) > n_min:
        raise ParameterError("n_max", n_max, f"n_max > n_min = {n_min!r}")
    if not (isinstance(n_harmonics, (int, np.integer)) and 1 <= n_harmonics <= MAX_HARMONICS):
        raise ParameterError("n_harmonics", n_harmonics, f"n_harmonics is an integer in 1..{MAX_HARMONICS}")
    dn = (n_max - n_min) / n_harmonics
    return n_min + (np.arange(n_harmonics) + 0.5) * dn, dn


def amplitudes(G: Callable, n: np.ndarray, dn: float) -> np.ndarray:
    """|C_k| = sqrt(2 G(n_k) dn): each harmonic carries its band's variance."""
    return np.sqrt(2.0 * np.asarray(G(n), dtype=float) * dn)


@dataclass(frozen=True, eq=False)
class RandomTrack(TrackProfile):
    """Two tracks given by complex harmonic coefficients (left, right) at spatial frequencies n."""

    vehicle: Vehicle
    n: np.ndarray          # (K,) cycles/m
    coeffs: np.ndarray     # (2, K) complex: row LEFT, row RIGHT
    band: tuple[float, float]

    def _eval(self, side: int, s: np.ndarray, derivative: bool) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        flat = s.reshape(-1)
        c = self.coeffs[0 if side == LEFT else 1]
        w = 2 * np.pi * self.n
        if derivative:
            c = 1j * w * c   # d/ds Re(C e^{i w s}) = Re(i w C e^{i w s})
        out = np.empty(flat.shape)
        step = max(1, _CHUNK // len(w))
        for a in range(0, len(flat), step):
            arg = np.multiply.outer(flat[a:a + step], w)
            out[a:a + step] = np.cos(arg) @ c.real - np.sin(arg) @ c.imag
        return out.reshape(s.shape)

    def _eval_both(self, side: int, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """_eval(side, s, False) and _eval(side, s, True) from one cos and sin of the same
        arguments: the same operations on the same numbers, so the same bits, at half the cost."""
        s = np.asarray(s, dtype=float)
        flat = s.reshape(-1)
        c = self.coeffs[0 if side == LEFT else 1]
        w = 2 * np.pi * self.n
        cd = 1j * w * c
        z, dz = np.empty(flat.shape), np.empty(flat.shape)
        step = max(1, _CHUNK // len(w))
        for a in range(0, len(flat), step):
            arg = np.multiply.outer(flat[a:a + step], w)
            cos, sin = np.cos(arg), np.sin(arg)
            z[a:a + step] = cos @ c.real - sin @ c.imag
            dz[a:a + step] = cos @ cd.real - sin @ cd.imag
        return z.reshape(s.shape), dz.reshape(s.shape)

    def h_dh(self, t) -> tuple[np.ndarray, np.ndarray]:
        pos = self.vehicle.positions(t)
        h, dz = np.empty_like(pos), np.empty_like(pos)
        for side, cols in ((LEFT, [0, 1]), (RIGHT, [2, 3])):   # as TrackProfile._per_support
            h[..., cols], dz[..., cols] = self._eval_both(side, pos[..., cols])
        return h, self.vehicle.v * dz

    def z(self, side: int, s: np.ndarray) -> np.ndarray:
        return self._eval(side, s, False)

    def dz(self, side: int, s: np.ndarray) -> np.ndarray:
        return self._eval(side, s, True)


def _alternating(k: int) -> np.ndarray:
    """+1, -1, +1, ...: the quadrature parts of neighbouring harmonics cancel in any band."""
    return np.where(np.arange(k) % 2 == 0, 1.0, -1.0)


def _seed(seed: int) -> np.random.Generator:
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise ParameterError("seed", seed, "seed is an integer >= 0")
    return np.random.default_rng(int(seed))


def iso8608_road(vehicle: Vehicle, road_class: str = "C", seed: int = 0, n_min: float = 0.011,
                 n_max: float = 2.83, n_harmonics: int = 2048, waviness: float = ISO_WAVINESS,
                 coherence_decay: float = 1.0) -> RandomTrack:
    """ISO 8608 road of the class, left/right coherence gamma(n) = exp(-decay n B), B the
    vehicle's track width. Default band: ISO 8608's 0.011..2.83 cycles/m."""
    finite("waviness", waviness)
    if finite("coherence_decay", coherence_decay) < 0:
        raise ParameterError("coherence_decay", coherence_decay, "coherence_decay >= 0")
    n, dn = frequencies(n_min, n_max, n_harmonics)
    A = amplitudes(lambda x: iso8608_psd(x, road_class, waviness), n, dn)
    phi = _seed(seed).uniform(0.0, 2 * np.pi, len(n))
    gamma = exponential_coherence(n, vehicle.track_width, coherence_decay)
    coeffs = np.vstack([A * np.exp(1j * phi),
                        A * np.exp(1j * (phi + _alternating(len(n)) * np.arccos(gamma)))])
    return RandomTrack(vehicle, n, coeffs, (n_min, n_max))


def rail_track(vehicle: Vehicle, spectrum: str = "FRA4", seed: int = 0, n_min: float = 1 / 304.8,
               n_max: float = 1 / 1.524, n_harmonics: int = 2048) -> RandomTrack:
    """Railway vertical irregularity with cross-level, FRA classes 1..6 or German low/high.
    Default band: wavelengths 1.524 m .. 304.8 m (5 ft .. 1000 ft, the FRA spectra's range)."""
    Gv, Gc = rail_psd(spectrum)
    n, dn = frequencies(n_min, n_max, n_harmonics)
    phi = _seed(seed).uniform(0.0, 2 * np.pi, len(n))
    Cv = amplitudes(Gv, n, dn) * np.exp(1j * phi)
    Cc = amplitudes(Gc, n, dn) * np.exp(1j * (phi + _alternating(len(n)) * np.pi / 2))
    return RandomTrack(vehicle, n, np.vstack([Cv + Cc / 2, Cv - Cc / 2]), (n_min, n_max))
