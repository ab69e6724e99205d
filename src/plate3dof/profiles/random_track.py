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
from .base import LEFT, RIGHT, SIDE_OF_SUPPORT, TrackProfile, Vehicle, finite, positive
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

    def _eval(self, side: int, s: np.ndarray, order: int) -> np.ndarray:
        """The track or its order-th derivative in s (0, 1, 2): d/ds Re(C e^{i w s}) =
        Re(i w C e^{i w s}), d2/ds2 = Re(-w^2 C e^{i w s}); exact, one factor per harmonic."""
        s = np.asarray(s, dtype=float)
        flat = s.reshape(-1)
        c = self.coeffs[0 if side == LEFT else 1]
        w = 2 * np.pi * self.n
        if order == 1:
            c = 1j * w * c
        elif order == 2:
            c = -(w * w) * c
        out = np.empty(flat.shape)
        step = max(1, _CHUNK // len(w))
        for a in range(0, len(flat), step):
            arg = np.multiply.outer(flat[a:a + step], w)
            out[a:a + step] = np.cos(arg) @ c.real - np.sin(arg) @ c.imag
        return out.reshape(s.shape)

    def stepper(self) -> "PhasorStepper":
        return PhasorStepper(self)

    def z(self, side: int, s: np.ndarray) -> np.ndarray:
        return self._eval(side, s, 0)

    def ddz(self, side: int, s: np.ndarray) -> np.ndarray:
        return self._eval(side, s, 2)

    def dz(self, side: int, s: np.ndarray) -> np.ndarray:
        return self._eval(side, s, 1)


def _split(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """a = hi + lo exactly, hi with 26 significant bits (Dekker)."""
    c = 134217729.0 * a   # 2^27 + 1
    hi = c - (c - a)
    return hi, a - hi


def _product_error(a, b, p):
    """a b - p exactly for p = fl(a b) (Dekker's product: numpy fuses no multiply-add)."""
    ah, al = _split(np.asarray(a, dtype=float))
    bh, bl = _split(np.asarray(b, dtype=float))
    return ((ah * bh - p) + ah * bl + al * bh) + al * bl


class PhasorStepper:
    """h and dh of a RandomTrack at one time per call, by the phasor recurrence of the native
    sources (fmu_src/native/sources.c, docs/native_sources.md): support j's track is
    z_j = Re sum_k D_jk P_k with D_jk = C_k e^{i w_k X_j} and P_k = e^{i w_k x}, x = s0 + v t,
    z_j' = -sum_k w_k Im(D_jk P_k). A time one step dt after the last (to 1e-9 of dt, the
    rest taken to first order) turns P by R = e^{i w v dt}: one complex product per harmonic
    instead of a cos and a sin per harmonic and support. P is computed afresh (the position
    and each w x carried with their rounding errors, so exact to ~1e-16) at the first two
    calls, at a new step size, a jump, and every REANCHOR_STEPS steps, so rounding does not
    build up. The same time twice gives the same numbers. A cache of the times given: not to be
    called from two threads at once."""

    REANCHOR_STEPS = 64   # as sources.c

    def __init__(self, track: RandomTrack):
        veh = track.vehicle
        self.v, self.s0 = float(veh.v), float(veh.s0)
        self.w = 2 * np.pi * track.n   # RandomTrack._eval's w
        sides = [track.coeffs[0 if side == LEFT else 1] for side in SIDE_OF_SUPPORT]
        self.D = np.stack(sides) * np.exp(1j * np.outer(veh.X, self.w))   # (4, K)
        self.Dw = self.D * self.w
        self.Dww = self.Dw * self.w
        self.t = 0.0
        self.dt = 0.0
        self.steps = 0
        self.P: np.ndarray | None = None
        self.R: np.ndarray | None = None
        self._values: tuple[np.ndarray, np.ndarray] | None = None

    def _anchor(self, t: float) -> np.ndarray:
        p = self.v * t
        pe = _product_error(self.v, t, p)
        x = self.s0 + p
        bb = x - self.s0
        lo = ((self.s0 - (x - bb)) + (p - bb)) + pe   # s0 + v t = x + lo exactly
        a = self.w * x
        e = self.w * lo + _product_error(self.w, x, a)
        c, s = np.cos(a), np.sin(a)
        return (c - e * s) + 1j * (s + e * c)

    def h_dh(self, t) -> tuple[np.ndarray, np.ndarray]:
        t = float(t)
        step = t - self.t
        same_step = self.P is not None and self.dt > 0 and abs(step - self.dt) <= 1e-9 * self.dt
        if self.P is not None and step == 0.0 and self._values is not None:
            return self._values[0].copy(), self._values[1].copy()
        if same_step and self.steps < self.REANCHOR_STEPS:
            if self.R is None:   # the second step of this size: worth a rotation
                self.R = np.exp(1j * (self.w * (self.v * self.dt)))
            self.P = self.P * self.R
            delta = step - self.dt
            if delta != 0.0:   # the caller's rounding of t + dt
                self.P = self.P * (1 + 1j * (self.w * (self.v * delta)))
            self.steps += 1
        else:
            if not same_step:   # a new step size (or none yet): its rotation when it recurs
                self.dt = step if (self.P is not None and step > 0) else 0.0
                self.R = None
            self.P = self._anchor(t)
            self.steps = 0
        self.t = t
        h = (self.D @ self.P).real
        dh = self.v * -(self.Dw @ self.P).imag
        self._values = (h, dh)
        return h.copy(), dh.copy()

    def h_dh_ddh(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """h_dh(t) and d2h/dt2 = -v^2 Re sum_k w_k^2 D_jk P_k from the same phasors."""
        h, dh = self.h_dh(t)
        return h, dh, (self.v * self.v) * -(self.Dww @ self.P).real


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
