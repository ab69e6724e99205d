"""Track profiles (pure library): geometry, shapes, exact rates, spectra and their units.

Independent references: hand-computed values of the published formulas, finite differences and
quadrature for the rates, Welch estimates (scipy.signal) for the random profiles.
"""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import coherence, welch

from plate3dof.params import ParameterError
from plate3dof.profiles import (CSV, HEAVISIDE, ISO8608, LEFT, RAIL, RIGHT, SOURCES,
                                HarmonicTrack, MeasuredTrack, ObstacleCourse,
                                Vehicle, example_csv_path, exponential_coherence, format_obstacles,
                                iso8608_psd, parse_obstacles, rail_psd, rail_track,
                                read_table)
from plate3dof.profiles import spectra
from plate3dof.scenarios import EXCITATION_CASES
from plate3dof.variables import PLATE_VARIABLES, by_name

LAB = Vehicle(v=5.0, lx=(0.45, 0.45, 0.45, 0.45), ly=(0.25, 0.25, 0.25, 0.25))
ODD = Vehicle(v=7.5, lx=(0.5, 0.3, 0.35, 0.45), ly=(0.25, 0.2, 0.3, 0.22), s0=-1.0)


# --- vehicle geometry -----------------------------------------------------------------------
def test_support_positions_follow_model_md():
    # P1 = (lx1, .), P2 = (-lx2, .), P3 = (-lx3, .), P4 = (lx4, .)
    assert ODD.X.tolist() == [0.5, -0.3, -0.35, 0.45]
    s = ODD.positions(np.array([0.0, 2.0]))
    assert np.allclose(s[1], -1.0 + 15.0 + np.array([0.5, -0.3, -0.35, 0.45]), rtol=0, atol=1e-14)
    assert ODD.delay(1, 2) == pytest.approx(0.8 / 7.5)
    assert ODD.track_width == pytest.approx((0.25 + 0.2 + 0.3 + 0.22) / 2)


@pytest.mark.parametrize("field,value,name", [("v", -1.0, "v"), ("lx", (0.4, 0.0, 0.4, 0.4), "lx2"),
                                              ("ly", (0.2, 0.2, 0.2, -0.1), "ly4")])
def test_bad_vehicle_names_the_parameter(field, value, name):
    kw = dict(v=1.0, lx=(0.4,) * 4, ly=(0.2,) * 4)
    kw[field] = value
    with pytest.raises(ParameterError) as e:
        Vehicle(**kw)
    assert e.value.parameter == name


def test_track_profile_maps_sides_and_rates():
    """h_j = z_side(s_j), dh_j = v z'_side(s_j): left supports 1, 2, right 3, 4."""
    prof = HarmonicTrack(ODD, wavelength=(3.0, 1.7), amplitude=(0.01, 0.004), phase=(0.3, -1.0))
    t = np.linspace(0, 2, 41)
    s = ODD.positions(t)
    zl = 0.01 * np.sin(2 * np.pi * s / 3.0 + 0.3)
    zr = 0.004 * np.sin(2 * np.pi * s / 1.7 - 1.0)
    expect = np.where([True, True, False, False], zl, zr)
    assert np.allclose(prof.h(t), expect, rtol=0, atol=1e-15)
    eps = 1e-6   # central difference, an independent rate
    fd = (prof.h(t + eps) - prof.h(t - eps)) / (2 * eps)
    assert np.allclose(prof.dh(t), fd, rtol=0, atol=1e-8 * np.abs(fd).max())


# --- Heaviside ------------------------------------------------------------------------------
@pytest.mark.parametrize("idx,case", list(enumerate(EXCITATION_CASES)))
def test_heaviside_cases_are_the_papers(idx, case):
    p = HEAVISIDE.build({"case": idx, "amplitude": 0.02, "t_step": 0.1})
    t = np.array([0.0, 0.1 - 1e-9, 0.1, 0.3])
    h = p.h(t)
    assert np.all(h[:2] == 0)
    assert np.all(h[2:] == 0.02 * np.array(EXCITATION_CASES[case]))   # right-continuous at t_step
    assert np.all(p.dh(t) == 0)


def test_heaviside_free_mask_and_tolerance():
    p = HEAVISIDE.build({"case": -1, "mask1": 0.5, "mask2": 0.0, "mask3": -1.0, "mask4": 2.0,
                         "amplitude": 1.0, "t_step": 0.8})
    # 0.7 + 0.1 is one ulp below 0.8: a master's t + dt must still hit the step
    assert (0.7 + 0.1) < 0.8
    assert p.h(0.7 + 0.1).tolist() == [0.5, 0.0, -1.0, 2.0]
    with pytest.raises(ParameterError) as e:
        HEAVISIDE.build({"case": 6})
    assert e.value.parameter == "case"
    with pytest.raises(ParameterError) as e:
        HEAVISIDE.build({"cas": 1})
    assert e.value.parameter == "cas"


# --- travelling obstacles -------------------------------------------------------------------
COURSE = ("wedge(x=1.0, height=0.03, length=0.5); step(x=2.5, height=-0.02, side=left); "
          "ramp(x=3, height=0.01, length=0.2, side=right); bump(x=4, height=0.02, length=0.6); "
          "pothole(x=5.5, depth=0.015, length=0.3)")


def test_obstacle_shapes_at_hand_points():
    obs = parse_obstacles(COURSE)
    c = ObstacleCourse(LAB, obs)
    z = lambda side, s: float(c.z(side, np.array(s)))
    assert z(LEFT, 0.99) == 0 and z(LEFT, 1.25) == pytest.approx(0.015)
    assert z(LEFT, 1.5) == 0.0                       # the jump down from the wedge
    assert z(LEFT, 2.5) == -0.02 and z(RIGHT, 2.5) == 0.0
    assert z(RIGHT, 3.1) == pytest.approx(0.005) and z(RIGHT, 3.5) == pytest.approx(0.01)
    assert z(RIGHT, 4.3) == pytest.approx(0.01 + 0.02)   # bump top on the ramp's plateau
    assert z(LEFT, 5.6) == pytest.approx(-0.02 - 0.015)
    assert z(LEFT, 5.8) == pytest.approx(-0.02)
    assert parse_obstacles(format_obstacles(obs)) == obs


def test_obstacle_rates_integrate_back():
    """dh integrates to h over the smooth parts (ramp, wedge face, bump)."""
    c = ObstacleCourse.parse(LAB, "ramp(x=1, height=0.04, length=0.3); bump(x=2, height=0.02, length=0.6)")
    t1, t2 = (0.9 - 0.45) / 5.0, (2.7 - 0.45) / 5.0   # support 1 from before the ramp past the bump
    kinks = [(x - 0.45) / 5.0 for x in (1.0, 1.3, 2.0, 2.6)]
    integral = quad(lambda t: c.dh(t)[0], t1, t2, points=kinks, epsabs=1e-13, limit=200)[0]
    assert integral == pytest.approx(c.h(t2)[0] - c.h(t1)[0], abs=1e-11)


def test_rear_supports_see_the_front_signal_delayed():
    c = ObstacleCourse.parse(ODD, COURSE)
    t = np.linspace(0.0, 1.5, 3001) + 1e-4   # off the edges
    for front, rear in ((1, 2), (4, 3)):
        d = ODD.delay(front, rear)
        assert np.allclose(c.h(t + d)[:, rear - 1], c.h(t)[:, front - 1], rtol=0, atol=1e-12)
        assert np.allclose(c.dh(t + d)[:, rear - 1], c.dh(t)[:, front - 1], rtol=0, atol=1e-10)


@pytest.mark.parametrize("text,rule", [("wedge(x=1, height=0.1)", "missing"),
                                       ("hill(x=1, height=1)", "kind"),
                                       ("bump(x=1, height=0.1, length=-2)", "bump.length"),
                                       ("step(x=1, height=a)", "numbers"),
                                       ("step(x=1, height=0.1, side=middle)", "side")])
def test_bad_obstacles_are_named(text, rule):
    with pytest.raises(ParameterError) as e:
        parse_obstacles(text)
    assert rule in str(e.value)


# --- spectra and their units ----------------------------------------------------------------
def test_iso_classes_and_formula():
    assert spectra.ISO_CLASSES["A"] == pytest.approx(16e-6)
    assert spectra.ISO_CLASSES["C"] == pytest.approx(256e-6)
    assert spectra.ISO_CLASSES["H"] == pytest.approx(262144e-6)
    assert iso8608_psd(0.1, "C") == pytest.approx(256e-6)
    assert iso8608_psd(1.0, "C") == pytest.approx(2.56e-6)      # (1/0.1)^-2 = 1/100
    assert iso8608_psd(0.05, "e") == pytest.approx(4 * 4096e-6)     # (0.05/0.1)^-2 = 4
    with pytest.raises(ParameterError):
        iso8608_psd(1.0, "I")


def test_unit_conversions_fra_and_per_cycle():
    # FRA class 1 at Omega = Omega_c: Sv = k Av / (2 Wc^2) = 0.25 * 1.2107 / (2 * 0.8245^2)
    #   = 0.22262 cm^2/(rad/m) = 2.2262e-5 m^2/(rad/m); per cycle/m: 2 pi * that = 1.3988e-4 m^3
    Wc = 0.8245
    assert spectra.fra_vertical_cm2(Wc, 1) == pytest.approx(0.22262, rel=1e-4)
    assert spectra.fra_vertical(Wc, 1) == pytest.approx(2.2262e-5, rel=1e-4)
    Gv, _ = rail_psd("FRA1")
    assert Gv(Wc / (2 * np.pi)) == pytest.approx(1.3988e-4, rel=1e-4)
    # German low at Wc: Av / (2 (Wc^2 + Wr^2)) = 4.032e-7 / 1.360779 = 2.9630e-7 m^2/(rad/m)
    assert spectra.german_vertical(0.8246, "low") == pytest.approx(2.9630e-7, rel=1e-4)
    # the per-cycle conversion keeps the variance: int G dn = int S dOmega
    S = lambda W: spectra.german_vertical(W, "high")
    var_omega = quad(S, 0.05, 5.0)[0]
    var_n = quad(spectra.per_cycle(S), 0.05 / (2 * np.pi), 5.0 / (2 * np.pi))[0]
    assert var_n == pytest.approx(var_omega, rel=1e-10)
    # cross-level as height difference = (2 b)^2 x the angle spectrum, b = 0.75 m
    assert spectra.german_crosslevel(1.0, "low") == pytest.approx(2.25 * spectra.german_crosslevel_angle(1.0, "low"))
    with pytest.raises(ParameterError) as e:
        rail_psd("FRA7")
    assert e.value.parameter == "spectrum"


def _spatial_samples(track, samples_per_period_min: float):
    """Sample grid and Welch settings: segments of half the synthesis period 1/dn hopping by
    1/8 of it over 11/8 periods. The cross terms between harmonics then cancel exactly and the
    estimate has no random scatter, so the factor 1.5 of the issue holds with a wide margin."""
    dn = track.n[1] - track.n[0]
    period = 1.0 / dn
    Ps = 8 * int(np.ceil(samples_per_period_min / 8))
    ds = period / Ps
    nper, hop = Ps // 2, Ps // 8
    s = ds * np.arange(nper + 7 * hop)
    return s, ds, dict(fs=1.0 / ds, nperseg=nper, noverlap=nper - hop)


def test_iso8608_psd_and_coherence():
    road = ISO8608.build({"road_class": "C", "seed": 11, "coherence_decay": 1.5,
                          "ly1": 0.4, "ly2": 0.4, "ly3": 0.4, "ly4": 0.4})
    dn = road.n[1] - road.n[0]
    s, ds, kw = _spatial_samples(road, (1 / dn) / 0.125)   # ds ~ 0.125 m: Nyquist 4 > 2.83
    zl, zr = road.z(LEFT, s), road.z(RIGHT, s)
    n, Pl = welch(zl, **kw)
    _, Pr = welch(zr, **kw)
    _, C = coherence(zl, zr, **kw)
    band = (n >= 0.05) & (n <= 2.0)
    ref = iso8608_psd(n[band], "C")
    for P in (Pl, Pr):
        ratio = P[band] / ref
        assert ratio.min() > 1 / 1.5 and ratio.max() < 1.5
        assert abs(np.mean(np.log(ratio))) < 0.05
    gamma2 = exponential_coherence(n[band], 0.8, 1.5) ** 2   # coherence() is magnitude squared
    assert gamma2.min() < 0.1 and gamma2.max() > 0.8          # the band sees the model vary
    assert np.abs(C[band] - gamma2).max() < 0.05


def test_iso8608_seed_reproducible():
    t = np.linspace(0, 3, 200)
    a = ISO8608.build({"seed": 5}).h(t)
    b = ISO8608.build({"seed": 5}).h(t)
    c = ISO8608.build({"seed": 6}).h(t)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.array_equal(ISO8608.build({"seed": 5}).dh(t), ISO8608.build({"seed": 5}).dh(t))


@pytest.mark.parametrize("spectrum", ["FRA4", "GERMAN_LOW"])
def test_rail_psd_over_claimed_band(spectrum):
    """Centreline (mean of the rails) against Sv, difference against Sc, a rail against
    Sv + Sc/4, over the synthesised band minus three Welch bins at each edge (the estimator's
    kernel straddles the edges)."""
    track = RAIL.build({"spectrum": spectrum, "seed": 3})
    n_min, n_max = track.band
    dn = track.n[1] - track.n[0]
    s, ds, kw = _spatial_samples(track, (1 / dn) / 0.5)   # ds ~ 0.5 m: Nyquist ~1 > 0.656
    zl, zr = track.z(LEFT, s), track.z(RIGHT, s)
    n, Pv = welch((zl + zr) / 2, **kw)
    _, Pc = welch(zl - zr, **kw)
    _, Pl = welch(zl, **kw)
    res = n[1] - n[0]
    band = (n >= n_min + 3 * res) & (n <= n_max - 3 * res)
    Gv, Gc = rail_psd(spectrum)
    for P, G in ((Pv, Gv), (Pc, Gc), (Pl, lambda x: Gv(x) + Gc(x) / 4)):   # rail: Sv + Sc/4
        ratio = P[band] / G(n[band])
        assert ratio.min() > 1 / 1.5 and ratio.max() < 1.5, (ratio.min(), ratio.max())


def test_fra_variance_matches_published_formula_in_cm2():
    """End-to-end unit check: the centreline variance in m^2 equals the band integral of the
    published cm^2/(rad/m) formula, int k Av Wc^2/(W^2 (W^2+Wc^2)) dW
    = k Av [-1/W - atan(W/Wc)/Wc], times 1e-4."""
    track = rail_track(LAB, "FRA2", seed=1)
    n_min, n_max = track.band
    W1, W2 = 2 * np.pi * n_min, 2 * np.pi * n_max
    F = lambda W: -1 / W - np.arctan(W / 0.8245) / 0.8245
    var_cm2 = 0.25 * 1.0181 * (F(W2) - F(W1))
    s = np.linspace(0, 1 / (track.n[1] - track.n[0]), 20001)[:-1]   # one period
    zv = (track.z(LEFT, s) + track.z(RIGHT, s)) / 2
    assert np.var(zv) == pytest.approx(var_cm2 * 1e-4, rel=0.02)


# --- measured table -------------------------------------------------------------------------
def test_csv_profile_reproduces_table_and_rate_integrates():
    table = read_table(example_csv_path())
    raw = np.loadtxt(example_csv_path(), delimiter=",", comments="#", skiprows=4)
    assert np.array_equal(table, raw)
    prof = CSV.build({"v": 4.0, "s0": 0.0})
    X1, X3 = prof.vehicle.X[0], prof.vehicle.X[2]
    s = table[5:400, 0]
    h1 = prof.h((s - X1) / 4.0)[:, 0]
    h3 = prof.h((s - X3) / 4.0)[:, 2]
    assert np.allclose(h1, table[5:400, 1], rtol=0, atol=1e-15)
    assert np.allclose(h3, table[5:400, 2], rtol=0, atol=1e-15)
    # dh is the derivative of the C1 interpolant: Simpson on each knot interval is exact for
    # the quadratic derivative of a cubic, so the sum equals h(end) - h(start)
    knots_t = (table[10:60, 0] - X1) / 4.0
    mids = (knots_t[:-1] + knots_t[1:]) / 2
    w = np.diff(knots_t) / 6
    d = lambda t: prof.dh(t)[:, 0]
    integral = np.sum(w * (d(knots_t[:-1]) + 4 * d(mids) + d(knots_t[1:])))
    h = prof.h(knots_t[[0, -1]])[:, 0]
    assert integral == pytest.approx(h[1] - h[0], abs=1e-12)
    # beyond the table: held, flat
    far = prof.h(np.array([-100.0, 1e4]))
    assert np.allclose(far[:, 0], [table[0, 1], table[-1, 1]]) and np.all(prof.dh(np.array([1e4])) == 0)


def test_csv_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("distance,left,right\n0,0,0\n1,0.1,0\n0.5,0,0\n")
    with pytest.raises(ParameterError) as e:
        CSV.build({"file": str(bad)})
    assert e.value.parameter == "file" and "increasing" in str(e.value)
    with pytest.raises(ParameterError) as e:
        CSV.build({"file": str(tmp_path / "missing.csv")})
    assert "exist" in str(e.value)
    with pytest.raises(ParameterError):
        MeasuredTrack(LAB, np.array([[0.0, 0.0, 0.0]]))


# --- the variable tables --------------------------------------------------------------------
@pytest.mark.parametrize("name", list(SOURCES))
def test_source_tables(name):
    spec = SOURCES[name]
    names = [v.name for v in spec.variables]
    assert len(names) == len(set(names))
    outs = [v for v in spec.variables if v.causality == "output"]
    assert [v.name for v in outs] == [f"{s}{j}" for s in ("h", "dh", "ddh") for j in range(1, 5)]
    assert [v.unit for v in outs] == ["m"] * 4 + ["m/s"] * 4 + ["m/s2"] * 4
    assert "after doStep(t, dt) they are the values at t + dt" in spec.description
    plate = by_name(PLATE_VARIABLES)
    for v in spec.parameters:          # a name shared with the plate means the same thing
        if v.name in plate:
            assert v.unit == plate[v.name].unit and v.start == plate[v.name].start
    spec.build()                       # the defaults make a valid profile


@pytest.mark.parametrize("name,params", [("iso8608", {"v": 12.0, "seed": 2}),
                                         ("rail", {"v": 40.0, "spectrum": "GERMAN_HIGH"}),
                                         ("csv", {"v": 3.0}), ("harmonic", {"v": 9.0})])
def test_rates_are_derivatives(name, params):
    """dh against a central difference of h (an independent rate), at random times."""
    prof = SOURCES[name].build(params)
    t = np.sort(np.random.default_rng(0).uniform(0.1, 5.0, 60))
    eps = 1e-6
    fd = (prof.h(t + eps) - prof.h(t - eps)) / (2 * eps)
    dh = prof.dh(t)
    assert np.abs(dh).max() > 0
    assert np.allclose(dh, fd, rtol=0, atol=2e-6 * np.abs(dh).max())


@pytest.mark.parametrize("name,params", [("iso8608", {"v": 12.0, "seed": 2}),
                                         ("rail", {"v": 40.0, "spectrum": "GERMAN_HIGH"}),
                                         ("csv", {"v": 3.0}), ("harmonic", {"v": 9.0}),
                                         ("obstacles", {"v": 2.0, "obstacles":
                                                        "bump(x=1, height=0.02, length=3); "
                                                        "ramp(x=0.5, height=0.01, length=8)"}),
                                         ("heaviside", {"t_step": 0.5})])
def test_second_derivatives_are_derivatives(name, params):
    """ddh (issue 27: what a wheelset holds as r + dr tau + ddr tau^2 / 2) against a central
    difference of the exact rate dh (independent of ddh's formula), at random times away from
    a profile's kinks (the PCHIP's samples are 0.5 m apart in the example table: the
    difference straddling one is excluded by the gap test below)."""
    prof = SOURCES[name].build(params)
    t = np.sort(np.random.default_rng(1).uniform(0.1, 5.0, 200))
    eps = 1e-6
    fd = (prof.dh(t + eps) - prof.dh(t - eps)) / (2 * eps)
    one_sided = (prof.dh(t + eps) - prof.dh(t)) / eps      # equal to fd off a kink
    dd = prof.ddh(t)
    scale = max(np.abs(dd).max(), np.abs(fd).max())
    smooth = np.abs(fd - one_sided) < 1e-3 * max(scale, 1e-12)
    assert smooth.sum() > 100
    if name == "heaviside":
        assert np.array_equal(dd, np.zeros_like(dd)) and np.abs(fd).max() == 0
        return
    assert scale > 0
    assert np.allclose(dd[smooth], fd[smooth], rtol=0, atol=1e-6 * scale), \
        np.abs(dd - fd)[smooth].max() / scale
