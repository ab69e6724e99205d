"""Ride analysis of the vehicle model (plate3dof.vehicle_system) in the frequency domain.

The same input as plate3dof.ride: two rails with one-sided auto- and cross-spectra, wheel i at
X_i along the track (the plate's support positions, wheel i under support i), so the 4 x 4
cross-spectral matrix of the rail heights under the wheels is ride.input_csd_spatial's. The
response is S_y = conj(H) S_rr H^T with the vehicle's frequency response H (rails -> outputs).

`wagon_unloading_table` sets side by side, per speed and rail spectrum, the RMS unloading of
the wagon's axle-box springs dQ/Q0 and of its wheels dN/N0 (7-DOF model), and the spring
unloading of the plate alone on h = r (what plate3dof.vehicles computed before the wheelsets).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .params import ParameterError
from .ride import RideSpectrum, TrackSpectrum, _speeds, input_csd_spatial, rail_spectrum, response_spectrum
from .ride import support_positions
from .vehicle_system import VehicleSystem, wagon_system
from .vehicles import KMH

MAX_POINTS = 200_000


def _resolution(vs: VehicleSystem, v: np.ndarray, track: TrackSpectrum, n_points: int | None) -> int:
    """Bands enough to resolve the narrowest resonance inside the band (half-power width
    2 zeta f_n) by 8 bands at the highest speed, never fewer than the track's n_points."""
    if n_points is not None:
        if not (isinstance(n_points, (int, np.integer)) and 1 <= n_points <= MAX_POINTS):
            raise ParameterError("n_points", n_points, f"n_points is an integer in 1..{MAX_POINTS}")
        return int(n_points)
    md = vs.modes()
    if not np.all(md.damping_ratio > 0) or md.real_hz.size and np.any(md.real_hz == 0):
        raise ParameterError("damping", tuple(np.round(md.damping_ratio, 4)),
                             "a stationary random response needs every mode damped")
    width = float(np.min(2 * md.damping_ratio * md.natural_hz))
    need = math.ceil(8 * float(v.max()) * (track.n_max - track.n_min) / width)
    return int(min(MAX_POINTS, max(track.n_points, need)))


def vehicle_response_spectrum(vs: VehicleSystem, track: TrackSpectrum, v,
                              outputs: Sequence[str] = ("w", "Q1", "N1"),
                              n_points: int | None = None) -> RideSpectrum:
    """One-sided output PSDs (1, n_v, n_f, n_out) of the named vehicle outputs at each speed."""
    v = _speeds(v)
    for o in outputs:
        if o not in vs.output_index:
            raise ParameterError("output", o, f"output is one of {', '.join(vs.output_names)}")
    if vs.n_contacts != 4:
        raise ParameterError("carriers", vs.n_contacts, "the track spectra drive four contacts")
    n, dn = track.grid(_resolution(vs, v, track, n_points))
    G = input_csd_spatial(track, support_positions(vs.plate), n)          # (n_f, 4, 4)
    f = v[:, None] * n[None, :]
    H = vs.frequency_response(f.ravel(), outputs).reshape(f.shape + (len(outputs), 4))
    S = np.einsum("vfai,fij,vfaj->vfa", H.conj(), G, H, optimize=True).real / v[:, None, None]
    scale = np.einsum("vfai,fij,vfaj->vfa", np.abs(H), np.abs(G), np.abs(H), optimize=True)
    S[S <= 1e-12 * scale / v[:, None, None]] = 0.0
    return RideSpectrum(tuple(outputs), v, n, dn, S[None], track.name)


def wagon_unloading_table(speeds_kmh: Sequence[float] = (40, 80, 120, 160),
                          spectra: Sequence[str] = ("FRA4", "GERMAN_LOW"),
                          vs: VehicleSystem | None = None) -> list[dict[str, object]]:
    """Per spectrum and speed: the largest RMS over the four wheels of the springs' dQ/Q0
    (vehicle), the wheels' dN/N0 (vehicle) and the springs' dQ/Q0 of the plate alone on h = r."""
    vs = wagon_system() if vs is None else vs
    v = np.asarray(speeds_kmh, dtype=float) * KMH
    J = range(1, 5)
    rows = []
    for name in spectra:
        track = rail_spectrum(name)
        veh = vehicle_response_spectrum(vs, track, v, [f"unload{j}" for j in J] + [f"unloadN{j}" for j in J])
        alone = response_spectrum(vs.plate, track, v, [f"unload{j}" for j in J])
        rq, rn, ra = veh.rms[0, :, :4], veh.rms[0, :, 4:], alone.rms[0]
        for i, kmh in enumerate(speeds_kmh):
            rows.append({"spectrum": track.name, "speed_kmh": float(kmh),
                         "rms_dQ_Q0": float(rq[i].max()), "rms_dN_N0": float(rn[i].max()),
                         "rms_dQ_Q0_plate_alone": float(ra[i].max()),
                         "worst_wheel_N": int(np.argmax(rn[i])) + 1})
    return rows
