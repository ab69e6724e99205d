"""Ride analysis in the frequency domain: the plate's stationary random response to a track.

Conventions: every PSD here is one-sided; spatial PSDs G(n) in m^2/(cycles/m) over the spatial
frequency n [cycles/m], temporal PSDs S(f) in unit^2/Hz over f [Hz]. At speed v a spatial
frequency n is met at f = v n and S(f) = G(f / v) / v (same variance). The unit conversions of
the published track spectra stay in `profiles.spectra` (cm2_to_m2, per_cycle).

Input (the same statistics as the random sources of `profiles.random_track`): two tracks with
one-sided auto- and cross-spectra G_LL, G_RR, G_LR (real). Support j runs on side(j) at
s0 + v t + X_j, X = (lx1, -lx2, -lx3, lx4), so h_j's Fourier component is that of its track
times exp(i 2 pi n X_j) and the 4 x 4 cross-spectral density matrix of h1..h4 is

    G_ij(n) = G_side(i) side(j)(n) exp(i 2 pi n (X_j - X_i)),   S_ij(f) = G_ij(f / v) / v,

(S_ij = E[conj(H_i) H_j], scipy.signal.csd's convention): the front-rear time delay
(X_front - X_rear) / v is the phase 2 pi f (X_j - X_i) / v. Road (ISO 8608): G_LL = G_RR = Gd,
G_LR = gamma Gd with gamma the coherence model of the sources. Rail (FRA, German): centreline
Sv and height difference Sc independent, left = centreline + c/2, right = centreline - c/2:
G_LL = G_RR = Sv + Sc/4, G_LR = Sv - Sc/4.

Response: y = H(f) h with the plate's frequency response H (modes.frf: the dh part i w h
included, the dampers see v z'), and the output cross-spectral matrix S_yy = conj(H) S_hh H^T.
Statistics of a zero-mean stationary Gaussian output with moments m_k = int f^k S(f) df:
RMS sqrt(m0), mean zero-upcrossing rate nu0 = sqrt(m2 / m0) (Rice), expected largest peak over
a duration T (Davenport 1964): sigma (sqrt(2 ln(nu0 T)) + 0.5772 / sqrt(2 ln(nu0 T))), the
probability that y exceeds a level L at an instant, 1/2 erfc(L / (sigma sqrt 2)), and that it
does at least once in T, 1 - exp(-nu0 T exp(-L^2 / (2 sigma^2))) (Poisson upcrossings).

Vectorised: one call handles P parameter sets x n_v speeds x n_f frequencies (arrays
(P, n_v, n_f, n_outputs)); the FRF is a single stacked solve.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Mapping, Sequence

import numpy as np
from scipy.special import erfc

from .batch import BatchModel
from .modes import frf, modes
from .outputs import OUTPUT_INDEX, OUTPUTS
from .params import ParameterError, PlateParams
from .profiles import SOURCES, SIDE_OF_SUPPORT
from .profiles.base import FRONT_REAR_SIGN, Vehicle
from .profiles.random_track import MAX_HARMONICS, RandomTrack, frequencies
from .profiles.spectra import exponential_coherence, iso8608_psd, rail_psd

EULER_GAMMA = 0.5772156649015329
TRACK_KINDS = ("iso8608", "rail")
MAX_POINTS = 200_000
_UNIT = {o.name: o.unit for o in OUTPUTS}


# --- the input: two-track spectra and the 4 x 4 cross-spectral matrix ----------------------------
@dataclass(frozen=True)
class TrackSpectrum:
    """One-sided spectra of two tracks over the band [n_min, n_max] [cycles/m], zero outside
    (as the sources synthesise them): G_left, G_right, G_cross(n) in m^2/(cycles/m), G_cross
    real (the sources' left/right cross-spectrum has no quadrature part)."""

    name: str
    G_left: Callable[[np.ndarray], np.ndarray]
    G_right: Callable[[np.ndarray], np.ndarray]
    G_cross: Callable[[np.ndarray], np.ndarray]
    n_min: float
    n_max: float
    n_points: int = 2048      # midpoint bands over [n_min, n_max] (the sources' n_harmonics)

    def __post_init__(self) -> None:
        frequencies(self.n_min, self.n_max, self.n_points)   # the sources' band rules

    def grid(self, n_points: int | None = None) -> tuple[np.ndarray, float]:
        """Band centres n_k and width dn: the same midpoints as the sources' harmonics."""
        return frequencies(self.n_min, self.n_max, n_points or self.n_points)

    def tracks(self, n: np.ndarray) -> np.ndarray:
        """(len(n), 2, 2) real matrix [[G_LL, G_LR], [G_LR, G_RR]]."""
        n = np.asarray(n, dtype=float)
        L, R, X = (np.broadcast_to(np.asarray(g(n), dtype=float), n.shape)
                   for g in (self.G_left, self.G_right, self.G_cross))
        return np.stack([np.stack([L, X], -1), np.stack([X, R], -1)], -2)


def iso8608_spectrum(track_width: float, road_class: str = "C", waviness: float = 2.0,
                     n_min: float = 0.011, n_max: float = 2.83, coherence_decay: float = 1.0,
                     n_points: int = 2048) -> TrackSpectrum:
    """ISO 8608 road: both tracks Gd(n), cross-spectrum gamma(n) Gd(n) with the sources'
    coherence gamma = exp(-coherence_decay n B), B the track width."""
    iso8608_psd(1.0, road_class, waviness)   # validates the class
    if not (math.isfinite(coherence_decay) and coherence_decay >= 0):
        raise ParameterError("coherence_decay", coherence_decay, "coherence_decay >= 0")

    def G(n):
        return iso8608_psd(n, road_class, waviness)

    def X(n):
        return exponential_coherence(n, track_width, coherence_decay) * G(n)
    return TrackSpectrum(f"ISO 8608 class {str(road_class).upper()}", G, G, X, n_min, n_max,
                         n_points)


def rail_spectrum(spectrum: str = "FRA4", n_min: float = 1 / 304.8, n_max: float = 1 / 1.524,
                  n_points: int = 2048) -> TrackSpectrum:
    """Railway track (the sources' reading): rails centreline +- c/2, Sv and Sc independent."""
    Gv, Gc = rail_psd(spectrum)

    def rail(n):
        return Gv(n) + Gc(n) / 4

    def cross(n):
        return Gv(n) - Gc(n) / 4
    return TrackSpectrum(str(spectrum).upper(), rail, rail, cross, n_min, n_max, n_points)


def track_spectrum(kind: str, values: Mapping[str, object] | None = None,
                   track_width: float | None = None) -> TrackSpectrum:
    """The spectrum of a random source of `profiles.SOURCES` (iso8608 or rail) from its
    parameter values; the defaults are the source table's (one table for both paths).
    track_width: B for the road coherence (default (ly1+ly2+ly3+ly4)/2 of the values)."""
    if kind not in TRACK_KINDS:
        raise ParameterError("track", kind, f"track kind is one of {', '.join(TRACK_KINDS)}")
    vals = SOURCES[kind].resolve(values)
    band = dict(n_min=float(vals["n_min"]), n_max=float(vals["n_max"]),
                n_points=int(vals["n_harmonics"]))
    if kind == "rail":
        return rail_spectrum(str(vals["spectrum"]), **band)
    B = track_width if track_width is not None else Vehicle.from_values(vals).track_width
    return iso8608_spectrum(B, str(vals["road_class"]), float(vals["waviness"]),
                            coherence_decay=float(vals["coherence_decay"]), **band)


def support_positions(params: PlateParams) -> np.ndarray:
    """X_j along the track from C, (lx1, -lx2, -lx3, lx4), as the sources place the supports."""
    return FRONT_REAR_SIGN * np.asarray(params.lx, dtype=float)


def input_csd_spatial(track: TrackSpectrum, X: np.ndarray, n: np.ndarray) -> np.ndarray:
    """G_ij(n) = G_side(i)side(j)(n) exp(i 2 pi n (X_j - X_i)): (len(n), 4, 4) complex,
    Hermitian, m^2/(cycles/m); X (4,) or (..., 4) support positions [m]."""
    n = np.asarray(n, dtype=float)
    side = np.asarray(SIDE_OF_SUPPORT)
    Gt = track.tracks(n)[:, side][:, :, side]                        # (n_f, 4, 4) real
    X = np.asarray(X, dtype=float)
    dX = X[..., None, :] - X[..., :, None]                           # X_j - X_i
    return Gt * np.exp(2j * np.pi * n[:, None, None] * dX[..., None, :, :])


def _speeds(v) -> np.ndarray:
    from .validity import check_speed

    v = np.atleast_1d(np.asarray(v, dtype=float))
    if v.ndim != 1 or v.size == 0:
        raise ParameterError("v", v, "v is a speed or a 1-D list of speeds [m/s]")
    for x in v:
        if not (math.isfinite(x) and x > 0):
            raise ParameterError("v", float(x), "v > 0 [m/s]: at standstill a track does not "
                                 "excite the vehicle (S(f) = G(f/v)/v has no limit at v = 0)")
        check_speed(float(x), "v")
    return v


def input_csd(track: TrackSpectrum, params: PlateParams, v, f: np.ndarray) -> np.ndarray:
    """Temporal one-sided cross-spectral matrix S_ij(f) = G_ij(f / v) / v of h1..h4 at speed v
    [m^2/Hz], zero outside the track's band: (len(f), 4, 4) complex."""
    v = float(_speeds(v)[0])
    f = np.asarray(f, dtype=float)
    n = f / v
    inside = (n >= track.n_min) & (n <= track.n_max)
    S = np.zeros(n.shape + (4, 4), complex)
    S[inside] = input_csd_spatial(track, support_positions(params), n[inside]) / v
    return S


# --- the response ------------------------------------------------------------------------------
@dataclass(frozen=True)
class RideSpectrum:
    """Output PSDs of P parameter sets at n_v speeds on one spatial-frequency grid (midpoint
    bands of width dn): at speed v the band n_k is met at f = v n_k, width v dn."""

    names: tuple[str, ...]
    v: np.ndarray            # (n_v,) m/s
    n: np.ndarray            # (n_f,) cycles/m
    dn: float
    psd: np.ndarray          # (P, n_v, n_f, n_out) one-sided [unit^2/Hz]
    track: str = ""

    @property
    def f(self) -> np.ndarray:
        """(n_v, n_f) Hz."""
        return self.v[:, None] * self.n[None, :]

    @property
    def df(self) -> np.ndarray:
        """(n_v, 1) Hz: the band width at each speed."""
        return (self.v * self.dn)[:, None]

    def unit(self, name: str) -> str:
        """The output's unit (its PSD is in unit^2/Hz)."""
        return _UNIT[name]

    def column(self, name: str) -> int:
        if name not in self.names:
            raise ParameterError("output", name, f"output is one of {', '.join(self.names)}")
        return self.names.index(name)

    def moment(self, k: int) -> np.ndarray:
        """m_k = int f^k S(f) df  (P, n_v, n_out)."""
        fk = self.f[None, :, :, None] ** k
        return np.sum(fk * self.psd, axis=2) * self.df[None, :, :]

    @property
    def variance(self) -> np.ndarray:
        return self.moment(0)

    @property
    def rms(self) -> np.ndarray:
        """sqrt(m0): the RMS of the fluctuation (for Q: about the static load Q0)  (P, n_v, n_out)."""
        return np.sqrt(self.variance)

    @property
    def upcrossing_rate(self) -> np.ndarray:
        """nu0 = sqrt(m2 / m0) [1/s], Rice's mean rate of zero up-crossings."""
        m0, m2 = self.moment(0), self.moment(2)
        _no_content(m0, self.names)
        return np.sqrt(m2 / m0)

    def expected_max(self, duration: float) -> np.ndarray:
        """Expected largest value over `duration` [s] (Davenport): sigma (sqrt(2 ln nu0 T) +
        0.5772 / sqrt(2 ln nu0 T)); needs nu0 T > 1 (at least one cycle expected)."""
        T = _duration(duration)
        nuT = self.upcrossing_rate * T
        if np.any(nuT <= 1.0):
            raise ParameterError("duration", duration, f"duration * nu0 > 1 (nu0 T = "
                                 f"{float(nuT.min()):.3g}: fewer than one expected up-crossing)")
        c = np.sqrt(2 * np.log(nuT))
        return self.rms * (c + EULER_GAMMA / c)

    def exceedance(self, name: str, level: float, duration: float | None = None) -> np.ndarray:
        """P(y > level): at an instant (duration None) or at least once within `duration`
        (Poisson up-crossings at nu0 exp(-L^2 / 2 sigma^2)); (P, n_v)."""
        i = self.column(name)
        if not (isinstance(level, (int, float)) and math.isfinite(level)):
            raise ParameterError("level", level, "level is a finite number")
        sigma = self.rms[..., i]
        _no_content(sigma ** 2, (name,))
        if duration is None:
            return 0.5 * erfc(level / (sigma * math.sqrt(2)))
        rate = self.upcrossing_rate[..., i] * np.exp(-level ** 2 / (2 * sigma ** 2))
        return 1.0 - np.exp(-rate * _duration(duration))

    def weighted(self, weights: Mapping[str, Callable[[np.ndarray], np.ndarray]]) -> "RideSpectrum":
        """PSDs times |W(f)|^2 for the named outputs, e.g.
        {"ddwA": lambda f: comfort.response("Wk", f)}; the others unchanged."""
        psd = self.psd.copy()
        for name, W in weights.items():
            psd[..., self.column(name)] *= np.abs(W(self.f)) ** 2
        return replace(self, psd=psd)


def _duration(T: float) -> float:
    if not (isinstance(T, (int, float)) and math.isfinite(T) and T > 0):
        raise ParameterError("duration", T, "duration > 0 [s]")
    return float(T)


def _no_content(var: np.ndarray, names: Sequence[str]) -> None:
    var = np.asarray(var)
    if np.any(~np.isfinite(var)) or np.any(var <= 0):
        bad = np.argwhere(~(var > 0))      # last axis: the output (when there are several)
        which = names[int(bad[0][-1])] if len(names) > 1 else names[0]
        raise ParameterError("output", which, "the response has no content in the band (zero "
                             "variance): check the track band, the speed and the output")


def _has_content(track: TrackSpectrum, n: np.ndarray) -> None:
    G = track.tracks(n)
    if not np.all(np.isfinite(G)):
        raise ParameterError("track", track.name, "the track spectrum is finite over its band")
    if not np.any(G[:, 0, 0] > 0) and not np.any(G[:, 1, 1] > 0):
        raise ParameterError("track", track.name, f"the track spectrum has no content in its "
                             f"band {track.n_min:g}..{track.n_max:g} cycles/m")


def _as_sets(params) -> list[PlateParams]:
    return [params] if isinstance(params, PlateParams) else list(params)


def _require_damping(sets: Sequence[PlateParams]) -> None:
    for p in sets:
        zeta = modes(p).damping_ratio
        if not np.all(zeta > 0):
            raise ParameterError("b1..b4", tuple(p.b), "a stationary random response needs every "
                                 f"mode damped (damping ratios {np.round(zeta, 4).tolist()}): an "
                                 "undamped resonance has an infinite response PSD")


def _resolution(sets: Sequence[PlateParams], v: np.ndarray, track: TrackSpectrum,
                n_points: int | None) -> int:
    """Bands enough to resolve the narrowest resonance (half-power width 2 zeta f_n) by 8
    bands at the highest speed, never fewer than the track's own n_points."""
    if n_points is not None:
        if not (isinstance(n_points, (int, np.integer)) and 1 <= n_points <= MAX_POINTS):
            raise ParameterError("n_points", n_points, f"n_points is an integer in 1..{MAX_POINTS}")
        return int(n_points)
    width = min(float(np.min(2 * m.damping_ratio * m.natural_hz)) for m in map(modes, sets))
    need = math.ceil(8 * float(v.max()) * (track.n_max - track.n_min) / width)
    if need > MAX_HARMONICS:   # name what the user set (the speed, the band), not the bands
        raise ParameterError("v", float(v.max()), f"at {float(v.max()):g} m/s the band "
                             f"{track.n_min:g}..{track.n_max:g} cycles/m spans "
                             f"{float(v.max()) * (track.n_max - track.n_min):.4g} Hz and "
                             f"resolving the narrowest resonance (half-power width {width:.3g} "
                             f"Hz) by 8 bands needs {need:,} bands, more than {MAX_HARMONICS:,}: "
                             f"lower the speed or narrow the band (n_max)")
    return int(min(MAX_POINTS, max(track.n_points, need)))


def _output_rows(outputs: Sequence[str]) -> list[int]:
    rows = []
    for o in outputs:
        if o not in OUTPUT_INDEX:
            raise ParameterError("output", o, "output is one of plate3dof.outputs.OUTPUT_NAMES")
        rows.append(OUTPUT_INDEX[o])
    if not rows:
        raise ParameterError("outputs", outputs, "name at least one output")
    return rows


def _frf(sets: Sequence[PlateParams], outputs: Sequence[str], xA, yA, f: np.ndarray) -> np.ndarray:
    """H (P, *f.shape, n_out, 4) of every parameter set at the frequencies f, one stacked solve
    (the matrices of batch.BatchModel: the same as OutputMap's and the stepper's)."""
    rows = _output_rows(outputs)
    bm = BatchModel(sets, xA, yA)
    Bh = np.concatenate([np.zeros((bm.n, 3, 4)), bm.Minv @ bm.Gk], axis=1)
    Br = np.swapaxes(bm.BrT, -1, -2)
    lead = (slice(None),) + (None,) * np.ndim(f)      # parameter sets against f's axes
    C, Dh, Dr = (m[:, rows][lead] for m in (bm.C, bm.Dh, bm.Dr))
    return frf(bm.A[lead], Bh[lead], Br[lead], C, Dh, Dr, f)


def response_spectrum(params: PlateParams | Sequence[PlateParams], track: TrackSpectrum, v,
                      outputs: Sequence[str] = ("w", "ddwA", "Q1"), xA=0.0, yA=0.0,
                      n_points: int | None = None) -> RideSpectrum:
    """One-sided output PSDs of the named outputs (any of OUTPUT_NAMES; wA/dwA/ddwA at the point
    A (xA, yA) from T, one per parameter set or shared) for each parameter set and speed.
    n_points: midpoint bands over the track's band (default: enough to resolve the resonances,
    at least the track's n_points, which are the sources' harmonics)."""
    sets = _as_sets(params)
    if not sets:
        raise ParameterError("params", params, "at least one parameter set")
    v = _speeds(v)
    _output_rows(outputs)
    _require_damping(sets)
    n, dn = track.grid(_resolution(sets, v, track, n_points))
    _has_content(track, n)
    X = np.stack([support_positions(p) for p in sets])              # (P, 4)
    G = input_csd_spatial(track, X, n)                               # (P, n_f, 4, 4)
    H = _frf(sets, outputs, xA, yA, v[:, None] * n[None, :])         # (P, n_v, n_f, n_out, 4)
    # S_y(f) = conj(H) G(n) H^T / v per output (diagonal of the output matrix)
    S = np.einsum("pvfai,pfij,pvfaj->pvfa", H.conj(), G, H, optimize=True).real / v[None, :, None, None]
    # what cancels (roll of a symmetric plate on a coherent road) is zero, not rounding noise
    scale = np.einsum("pvfai,pfij,pvfaj->pvfa", np.abs(H), np.abs(G), np.abs(H), optimize=True)
    S[S <= 1e-12 * scale / v[None, :, None, None]] = 0.0
    if not np.all(np.isfinite(S)):
        raise ParameterError("params", "", "the frequency response is not finite on the grid")
    return RideSpectrum(tuple(outputs), v, n, dn, S, track.name)


def output_csd(params: PlateParams, track: TrackSpectrum, v: float, outputs: Sequence[str],
               xA: float = 0.0, yA: float = 0.0, n_points: int | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """The full output cross-spectral matrix S_yy(f) = conj(H) S_hh H^T [unit_a unit_b / Hz] of
    one parameter set at one speed: (f (n_f,), S (n_f, n_out, n_out) complex Hermitian)."""
    v = float(_speeds(v)[0])
    _require_damping([params])
    n, _ = track.grid(_resolution([params], np.array([v]), track, n_points))
    _has_content(track, n)
    H = _frf([params], outputs, xA, yA, v * n)[0]
    G = input_csd_spatial(track, support_positions(params), n)
    return v * n, np.einsum("fai,fij,fbj->fab", H.conj(), G, H) / v


# --- the time-domain twin: the sources' profiles sampled fast on a uniform grid -------------------
def _spacing(track: RandomTrack) -> float:
    n = track.n
    dn = float(n[1] - n[0]) if len(n) > 1 else 1.0
    if len(n) > 2 and not np.allclose(np.diff(n), dn, rtol=1e-9, atol=0):
        raise ParameterError("n", "", "the fast sampler needs equally spaced harmonics")
    return dn


class _Chirp:
    """sum_k x_k w^(k m), m = 0..M-1, for |w| = 1, w = exp(i 2 pi alpha), by Bluestein's
    identity k m = (k^2 + m^2 - (m - k)^2) / 2: a linear convolution done by FFT."""

    def __init__(self, K: int, M: int, alpha: float):
        from scipy import fft

        self.K, self.M, self.fft = K, M, fft
        self.L = fft.next_fast_len(K + M - 1)
        j = np.arange(-(K - 1), max(K, M))
        # the phase pi alpha j^2 reduced mod 2 pi from the exact integer j^2
        half_turns = np.mod(alpha * (j.astype(np.int64) ** 2).astype(float), 2.0)
        c = np.exp(1j * np.pi * half_turns)                           # w^(j^2/2)
        self.ck = c[K - 1:2 * K - 1]                                  # j = 0..K-1
        self.cm = c[K - 1:K - 1 + M]                                  # j = 0..M-1
        v = np.zeros(self.L, complex)
        v[:M] = np.conj(c[K - 1:K - 1 + M])                           # j = 0..M-1
        v[self.L - (K - 1):] = np.conj(c[:K - 1])                     # j = -(K-1)..-1
        self.V = fft.fft(v)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        U = self.fft.fft(x * self.ck, self.L, axis=-1)
        return self.fft.ifft(U * self.V, axis=-1)[..., :self.M] * self.cm


def track_blocks(tracks: Sequence[RandomTrack], dt: float, t0: float = 0.0
                 ) -> Callable[[int, int], tuple[np.ndarray, np.ndarray]]:
    """blocks(a, b) -> h, dh (R, b - a, 4) of R random sources at t0 + k dt, k = a..b-1: the
    same sums as RandomTrack.h / dh, evaluated by the chirp-z transform (the harmonics are
    equally spaced, so each series is a geometric sum in time): O((N + K) log) per series
    instead of O(N K). The tracks share one vehicle and one set of harmonics (the seeds of one
    source). For `batch.simulate_batch_stats`, which asks block by block."""
    tracks = list(tracks)
    if not tracks:
        raise ParameterError("tracks", tracks, "at least one random track")
    veh: Vehicle = tracks[0].vehicle
    n = tracks[0].n
    for tr in tracks[1:]:
        if tr.vehicle != veh or not np.array_equal(tr.n, n):
            raise ParameterError("tracks", "", "the tracks share one vehicle and one set of "
                                 "harmonics (seeds of one source)")
    if veh.v <= 0:
        raise ParameterError("v", veh.v, "v > 0 [m/s] for a time series of a track")
    dn = _spacing(tracks[0])
    side = list(SIDE_OF_SUPPORT)
    C = np.stack([tr.coeffs[side] for tr in tracks])                 # (R, 4, K)
    rate = veh.v * 2j * np.pi * n                                    # d/dt of each harmonic
    plans: dict[int, _Chirp] = {}

    def blocks(a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        m = b - a
        plan = plans.get(m)
        if plan is None:
            plan = plans[m] = _Chirp(len(n), m, veh.v * dn * dt)
        s_start = veh.s0 + veh.v * (t0 + a * dt) + veh.X               # (4,) track positions
        c = C * np.exp(2j * np.pi * n * s_start[:, None])
        z = plan(np.concatenate([c, c * rate], axis=1))                # (R, 8, m)
        z *= np.exp(2j * np.pi * veh.v * n[0] * dt * np.arange(m))     # the base harmonic
        y = np.swapaxes(z.real, 1, 2)
        return np.ascontiguousarray(y[..., :4]), np.ascontiguousarray(y[..., 4:])
    return blocks


def sample_track(track: RandomTrack, t0: float, dt: float, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """h, dh (n_points, 4) of one random source at t0 + k dt (see track_blocks)."""
    h, dh = track_blocks([track], dt, t0)(0, n_points)
    return h[0], dh[0]


@dataclass(frozen=True)
class MonteCarlo:
    """Time-domain statistics of one parameter set over many seeds of a random source."""

    names: tuple[str, ...]
    seeds: tuple[int, ...]
    std: np.ndarray          # (n_seeds, n_out): RMS of the fluctuation of each run
    max: np.ndarray          # (n_seeds, n_out): largest value above the run's mean
    duration: float          # s accumulated per run

    @property
    def rms(self) -> np.ndarray:
        """sqrt of the seeds' mean of the runs' mean squares (n_out,): the estimate of the
        spectral RMS (a mean of variances is unbiased; a mean of RMS values is not)."""
        return np.sqrt(np.mean(self.std ** 2, axis=0))

    @property
    def rms_standard_error(self) -> np.ndarray:
        """Standard error of `rms` from the seeds' scatter (delta method: se(var) / (2 rms))."""
        var = self.std ** 2
        return np.std(var, axis=0, ddof=1) / math.sqrt(len(self.seeds)) / (2 * self.rms)


def source_values(kind: str, params: PlateParams, v: float, values: Mapping[str, object] | None = None
                  ) -> dict[str, object]:
    """The source parameters of a random track under this plate: its support geometry, speed v
    and the given values (the names of profiles.SOURCES[kind])."""
    if kind not in TRACK_KINDS:
        raise ParameterError("track", kind, f"track kind is one of {', '.join(TRACK_KINDS)}")
    geometry = {f"{s}{j}": getattr(params, f"{s}{j}") for s in ("lx", "ly") for j in range(1, 5)}
    return {**geometry, **(values or {}), "v": float(_speeds(v)[0])}


def monte_carlo(params: PlateParams, kind: str, v: float, seeds: Sequence[int], duration: float,
                dt: float, outputs: Sequence[str], values: Mapping[str, object] | None = None,
                settle: float = 0.0, xA: float = 0.0, yA: float = 0.0) -> MonteCarlo:
    """The time-domain path: one random source per seed (profiles.SOURCES[kind], the plate's
    geometry and speed v), all runs at once in the batch solver with running statistics over
    `duration` seconds after `settle` seconds; each run starts at rest in equilibrium on h(0)."""
    from .batch import simulate_batch_stats
    from .model import PlateModel
    from .stepper import StepperState

    vals = source_values(kind, params, v, values)
    tracks = [SOURCES[kind].build({**vals, "seed": int(s)}) for s in seeds]
    blocks = track_blocks(tracks, dt)
    n_settle = int(round(_duration(settle) / dt)) if settle else 0
    n_points = n_settle + int(round(_duration(duration) / dt))
    mdl = PlateModel(params)
    h0, _ = blocks(0, 1)
    state = [StepperState(mdl.equilibrium(h0[i, 0]), h0[i, 0]) for i in range(len(tracks))]
    st = simulate_batch_stats([mdl] * len(tracks), blocks, n_points, dt, outputs, skip=n_settle,
                              state=state, xA=xA, yA=yA,
                              block=int(np.clip(2 ** 18 // len(tracks), 256, 4096)))  # ~60 MB
    return MonteCarlo(st.names, tuple(int(s) for s in seeds), st.std, st.max - st.mean,
                      (n_points - n_settle) * dt)


# --- the ride table: comfort at points A and wheel unloading, per speed ---------------------------
UNLOAD = tuple(f"unload{j}" for j in range(1, 5))


def ride_table(params: PlateParams, kind: str, speeds, points: Mapping[str, tuple[float, float]],
               values: Mapping[str, object] | None = None, duration: float = 60.0,
               limit: float = 0.6, n_points: int | None = None) -> list[dict[str, object]]:
    """One row per speed and point A (name -> (xA, yA) from T): RMS vertical acceleration,
    its comfort weighting (road: ISO 2631-1 Wk and the seat total value with the rotations
    through We, labelled by Annex C; rail: EN 12299 Wb and the vertical N_MV term, labelled by
    its scale), and for the vehicle at that speed the largest RMS of dQ/Q0, Davenport's
    expected largest dQ/Q0 over `duration` and the probability that one exceeds `limit` at an
    instant and within `duration` (the worst wheel)."""
    from . import comfort

    from .validity import unload_flags, warnings_cell

    v = _speeds(speeds)
    spec = track_spectrum(kind, source_values(kind, params, float(v[0]), values))
    flags = ride_flags(params, spec, v)
    rail = kind == "rail"
    vert = "Wb" if rail else "Wk"
    loads = response_spectrum(params, spec, v, UNLOAD + ("ddphi_x", "ddphi_y"), n_points=n_points)
    rms_u = loads.rms[0, :, :4]
    peak_u = loads.expected_max(_duration(duration))[0, :, :4]
    p_inst = np.stack([loads.exceedance(u, limit)[0] for u in UNLOAD], -1)
    p_T = np.stack([loads.exceedance(u, limit, duration)[0] for u in UNLOAD], -1)
    rot = loads.weighted({"ddphi_x": lambda f: comfort.response("We", f),
                          "ddphi_y": lambda f: comfort.response("We", f)}).rms[0, :, 4:]
    rows = []
    for name, (xA, yA) in points.items():
        r = response_spectrum(params, spec, v, ("ddwA",), xA=xA, yA=yA, n_points=n_points)
        wr = r.weighted({"ddwA": lambda f: comfort.response(vert, f)})
        a_w = wr.rms[0, :, 0]
        S = wr.psd[0, :, :, 0]
        Be = (np.sum(S, axis=1) * wr.df[:, 0]) ** 2 / (np.sum(S ** 2, axis=1) * wr.df[:, 0])
        for k, vk in enumerate(v):
            # km/h to 12 digits: 60 km/h, not the 60.00000000000001 of (60 / 3.6) * 3.6
            row: dict[str, object] = {"v_kmh": float(f"{float(vk) * 3.6:.12g}"), "point": name,
                                      "xA": xA, "yA": yA,
                                      "rms_ddwA": float(r.rms[0, k, 0]), f"a_w_{vert}": float(a_w[k])}
            if rail:
                nmv = float(comfort.nmv_vertical_spectral(a_w[k], Be[k]))
                row.update({"N_MV_z": nmv, "comfort": comfort.nmv_label(nmv)})
            else:
                a_v = comfort.total_value({"z": float(a_w[k]), "rx": float(rot[k, 0]), "ry": float(rot[k, 1])})
                row.update({"a_v": a_v, "comfort": comfort.comfort_label(a_v)})
            j = int(np.argmax(peak_u[k]))
            row.update({"worst_wheel": j + 1, "rms_unload": float(rms_u[k, j]),
                        "expected_max_unload": float(peak_u[k, j]),
                        "P_unload_gt_limit": float(p_inst[k, j]),
                        "P_in_duration": float(p_T[k].max()),
                        "warnings": warnings_cell(flags[k] + unload_flags(float(peak_u[k, j])))})
            rows.append(row)
    return rows


def ride_flags(params: PlateParams, track: TrackSpectrum, v) -> list[list]:
    """The validity flags of a ride at each speed (plate3dof.validity): a static load Q0_j <= 0,
    and a band that ends below the highest mode's resonance at that speed."""
    from .validity import band_flags, static_load_flags

    static = static_load_flags(params)
    return [static + band_flags(params, track.n_max, float(x)) for x in _speeds(v)]


ROW_UNITS = {"v_kmh": "km/h", "xA": "m", "yA": "m", "rms_ddwA": "m/s2", "a_w_Wk": "m/s2",
             "a_w_Wb": "m/s2", "a_v": "m/s2", "N_MV_z": "1", "rms_unload": "1",
             "expected_max_unload": "1", "P_unload_gt_limit": "1", "P_in_duration": "1"}
