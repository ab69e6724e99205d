"""Ride analysis of the vehicle model: the spectral RMS against a time-domain run of the
project's random rail source (another method), and the rigid-wheelset limit against the plate
alone's spectral path (plate3dof.ride)."""
import numpy as np
import pytest

from plate3dof.profiles import SOURCES
from plate3dof.ride import rail_spectrum, response_spectrum, sample_track, source_values, track_spectrum
from plate3dof.vehicle_ride import vehicle_response_spectrum, wagon_unloading_table
from plate3dof.vehicle_system import rail_vehicle, simulate_vehicle, wagon_system
from plate3dof.vehicles import wagon, wagon_wheelsets


def test_spectral_rms_matches_a_time_domain_run():
    """The harmonic rail source (256 harmonics on the spectrum's own grid) run through the
    exact stepper over one full period 1/(v dn) after settling: its RMS is the spectral sum."""
    vs = wagon_system()
    v, K = 80 / 3.6, 256
    vals = source_values("rail", vs.plate, v, {"spectrum": "FRA4", "n_harmonics": K, "seed": 3})
    track = track_spectrum("rail", vals)
    names = ["unload1", "unload3", "unloadN1", "unloadN3", "w", "N2"]
    spec = vehicle_response_spectrum(vs, track, v, names, n_points=K)
    period = 1 / (v * (track.n_max - track.n_min) / K)
    dt, settle = 5e-4, 5.0
    n = int(round((settle + period) / dt))
    r, dr = sample_track(SOURCES["rail"].build(vals), 0.0, dt, n + 1)
    res = simulate_vehicle(vs, r, dr, dt, on_inputs=True)
    sel = (res.t >= settle) & (res.t < settle + period)
    N0 = vs.static_contact_loads
    for i, nm in enumerate(names):
        y = res[nm][sel] - (N0[1] if nm == "N2" else 0.0)
        assert np.sqrt(np.mean(y ** 2)) == pytest.approx(spec.rms[0, 0, i], rel=1e-2), nm


def test_rigid_light_wheelsets_with_contacts_under_the_springs_give_the_plate_alone():
    """e0 = ly (contacts right under the springs), k_c -> inf, m_ws -> 0: the vehicle's
    dQ/Q0 spectrum tends to plate3dof.ride's for the plate alone on h = r."""
    p = wagon()
    track = rail_spectrum("GERMAN_LOW")
    v = np.array([80, 160]) / 3.6
    names = [f"unload{j}" for j in range(1, 5)]
    alone = response_spectrum(p, track, v, names, n_points=4096).rms[0]
    errs = []
    for a in (1, 2):
        f, r = (ws.replace(e0=p.ly1) for ws in wagon_wheelsets(p, k_c=1e9 * 10 ** a, m_ws=1400 / 10 ** a,
                                                              J_ws=800 / 10 ** a))
        veh = vehicle_response_spectrum(rail_vehicle(p, f, r), track, v, names, n_points=4096).rms[0]
        errs.append(np.max(np.abs(veh / alone - 1)))
    assert errs[1] < 1e-3 and errs[0] / errs[1] > 5, errs


def test_wagon_table_rows():
    rows = wagon_unloading_table(speeds_kmh=(80,), spectra=("FRA4",))
    assert len(rows) == 1 and rows[0]["spectrum"] == "FRA4"
    # the vehicle's spring unloading against the plate alone on h = r: the axle boxes at +-1 m
    # follow the rails' cross level at +-0.75 m magnified by 1 / 0.75, the centreline not (Sv
    # and Sc independent), so in the rigid-wheelset limit the variance grows by a factor in
    # (1, 16/9), the RMS in (1, 4/3); the test above shows the wheelsets' own dynamics change
    # the spring unloading by about 1e-3 only
    ratio = rows[0]["rms_dQ_Q0"] / rows[0]["rms_dQ_Q0_plate_alone"]
    assert 1.0 < ratio < 4 / 3
