"""The native C core (fmu_src/native/plate_model.c) against the library it mirrors.

Each test compares the C numbers with an independent value: the library's PlateModel /
OutputMap / ExactStepper (numpy, LAPACK, scipy.linalg.expm), a long-double Taylor exponential,
the conservation of the static load, or Python's own validation messages.
"""
from __future__ import annotations

import math
import re
from decimal import Decimal, getcontext
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings, strategies as st

from native_support import EXTENDED, expm_long_double, native_core
from plate3dof import ExactStepper, PlateModel, PlateParams, simulate_exact, time_grid
from plate3dof.outputs import OUTPUT_INDEX, OUTPUT_NAMES, OutputMap, lift_off, peak_relative_errors
from plate3dof.params import PARAMETER_NAMES, ParameterError
from plate3dof.scenarios import MASS_CASES, lab_plate, paper_matrix
from plate3dof.stepper import Discretisation
from test_properties import plates

LEVER = 0.5                 # m: angles count as LEVER * angle in the peak-relative errors
XA, YA = 0.3, -0.1          # general point A, from T: exercises the wA rows
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module")
def core():
    return native_core()


def rel(a, b) -> float:
    """max |a - b| / max |b| (absolute where b is all 0)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.abs(b).max()
    return float(np.abs(a - b).max() / (scale if scale > 0 else 1.0))


# --- model and output matrices ---------------------------------------------------------------
def assert_matrices_equal(core, p: PlateParams, rtol: float) -> None:
    n, mdl = core.build(p, XA, YA), PlateModel(p)
    for name in ("G", "M", "K", "B"):   # summed support by support in both: bit for bit
        assert np.array_equal(getattr(n, name), getattr(mdl, name)), name
    # Minv (LU in C, LAPACK in numpy) and everything built on it: to rounding
    for name in ("Minv", "A", "Bh", "Br"):
        assert rel(getattr(n, name), getattr(mdl, name)) <= rtol, name
    assert rel(n.q_s, mdl.static_deflection) <= rtol
    assert rel(n.Q0, mdl.static_loads) <= rtol
    for name, got, ref in zip(("C", "Dh", "Dr", "y0"), (n.C, n.Dh, n.Dr, n.y0),
                              OutputMap(mdl, XA, YA).matrices):
        assert got.shape == ref.shape, name
        assert np.array_equal(got == 0, ref == 0), f"{name}: zero pattern"   # decoupling exact
        for i in range(len(ref)):   # row by row: each output's own scale
            tol = rtol
            if OUTPUT_NAMES[i][:-1] in ("unload", "Q"):   # Q0_j, -1/Q0_j: a light support's
                q0 = abs(mdl.static_loads[int(OUTPUT_NAMES[i][-1]) - 1])   # Q0_j is a small difference
                tol *= max(1.0, p.m * p.g / q0) if q0 > 0 else 1.0
            assert rel(got[i], ref[i]) <= tol, (name, i)


@pytest.mark.parametrize("mass", list(MASS_CASES))
@pytest.mark.parametrize("damped", [True, False])
def test_matrices_equal_library_on_lab_plate(core, mass, damped):
    assert_matrices_equal(core, lab_plate(mass, damped), 1e-14)


@SETTINGS
@given(plates())
def test_matrices_equal_library_on_random_plates(p):
    # M (Dxy up to 0.9 sqrt(Jx Jy)) and K (stiffnesses 1:3000) may be ill-conditioned: the
    # rounding of Minv, q_s and Q0 grows with their condition numbers
    mdl = PlateModel(p)
    cond = max(np.linalg.cond(mdl.M), np.linalg.cond(mdl.K))
    assert_matrices_equal(native_core(), p, 1e-15 * max(cond, 10.0))


def test_static_loads_carry_the_weight(core):
    """Independent of the library: the static loads sum to m g and balance the moments about T."""
    for mass in MASS_CASES:
        p = lab_plate(mass)
        n = core.build(p)
        W = p.m * p.g
        assert abs(n.Q0.sum() - W) <= 1e-13 * W
        assert abs(n.Q0 @ n.x) <= 1e-13 * W and abs(n.Q0 @ n.y) <= 1e-13 * W


# --- the matrix exponential -------------------------------------------------------------------
def augmented(mdl: PlateModel, dt: float) -> np.ndarray:
    Z = np.zeros((12, 12))
    Z[:6, :6], Z[3:6, 6:9], Z[6:9, 9:12] = mdl.A, mdl.Minv, np.eye(3)
    return Z * dt


DTS = [1e-4, 1e-3, 1e-2, 5e-2, 0.5]


@pytest.mark.parametrize("dt", DTS)
def test_discretisation_equals_scipy_and_long_double(core, dt):
    for mass in MASS_CASES:
        for damped in (True, False):
            p = lab_plate(mass, damped)
            mdl, n = PlateModel(p), core.build(p)
            got = n.phi_gammas(dt)
            lib = Discretisation(mdl, dt)
            ref = (lib.Phi, lib.Gamma0, lib.Gamma1)
            # scipy's own error reaches ~6e-13 at dt = 0.5 (undamped, measured against the long
            # double reference below); the C core stays within 1e-13 of that reference
            tol = 1e-13 if dt <= 5e-2 else 1e-12
            for g, r, name in zip(got, ref, ("Phi", "Gamma0", "Gamma1")):
                assert rel(g, r) <= tol, (mass, damped, name)
            if EXTENDED:   # x86: the long-double reference is 11 bits better than double
                E = expm_long_double(augmented(mdl, dt))
                for g, r in zip(got, (E[:6, :6], E[:6, 6:9], E[:6, 9:12])):
                    assert rel(g, r.astype(float)) <= 1e-13, (mass, damped)


@SETTINGS
@given(plates(), st.sampled_from([1e-3, 1e-2, 5e-2]))
def test_discretisation_equals_scipy_on_random_plates(p, dt):
    got = native_core().build(p).phi_gammas(dt)
    lib = Discretisation(PlateModel(p), dt)
    for g, r in zip(got, (lib.Phi, lib.Gamma0, lib.Gamma1)):
        assert rel(g, r) <= 1e-11


# --- stepping: the paper matrix ---------------------------------------------------------------
def symmetric_zeros(p: PlateParams, h: np.ndarray) -> list[str]:
    """The rotations a mirror symmetry of plate and input keeps exactly 0 (from the parameters,
    not from any run): roll if the plate and h are symmetric about x, pitch if about y."""
    out = []
    if p.ey == 0 and p.Dxy == 0 and np.all(p.ly == p.ly[0]) and np.all(p.k[[0, 1]] == p.k[[3, 2]]) \
            and np.all(p.b[[0, 1]] == p.b[[3, 2]]) and p.lx1 == p.lx4 and p.lx2 == p.lx3 \
            and h[0] == h[3] and h[1] == h[2]:
        out += ["phi_x", "dphi_x", "ddphi_x"]
    if p.ex == 0 and p.Dxy == 0 and np.all(p.lx == p.lx[0]) and np.all(p.k[[0, 3]] == p.k[[1, 2]]) \
            and np.all(p.b[[0, 3]] == p.b[[1, 2]]) and p.ly1 == p.ly2 and p.ly3 == p.ly4 \
            and h[0] == h[1] and h[2] == h[3]:
        out += ["phi_y", "dphi_y", "ddphi_y"]
    return out


@pytest.mark.parametrize("dt", [1e-3, 1e-2, 5e-2])
def test_paper_matrix_steps_equal_exact_stepper(core, dt):
    t = time_grid(1.0, dt)
    worst, exact_zero_runs = 0.0, 0
    for sc in paper_matrix():
        p, ex = sc.params, sc.excitation
        h, dh = ex.h(t), ex.dh(t)
        ref = simulate_exact(p, h, dh, dt, xA=XA, yA=YA).y
        y = core.build(p, XA, YA).run(h, dh, dt)
        err = max(peak_relative_errors(y, ref, LEVER).values())
        assert err <= 1e-12, sc.name
        worst = max(worst, err)
        zeros = symmetric_zeros(p, h[-1])
        for name in zeros:
            assert np.all(y[:, OUTPUT_INDEX[name]] == 0), (sc.name, name)
        exact_zero_runs += bool(zeros)
        assert np.array_equal([core.build(p).liftoff(r) for r in y[::10]], lift_off(y[::10]))
    # per damping: M0 under E0, E1, E2; M1 (ex = 0) under E0, E2; M2 (ey = 0) under E0, E1
    assert exact_zero_runs == 14
    print(f"dt {dt}: worst peak-relative error {worst:.2e}")


# --- validation ---------------------------------------------------------------------------------
FREQUENCY_MESSAGE = re.compile(r"(.* = )\((\S+), (\S+), (\S+)\)( breaks the rule: .* \(here f3/f1 = )"
                               r"(\S+)(\): .*)")


def assert_same_message(c_msg: str, py_msg: str) -> None:
    """The C message is the library's. The frequency rule's numbers come from two eigensolvers
    (Jacobi here, LAPACK's dsyevd in numpy): the text outside them must be equal, and each
    eigenvalue lam = (2 pi f)^2 equal to 1e-12 relative, or, where numpy cannot resolve it,
    within Weyl's bound 1e-12 * lam3 (an eigensolver's error is eps * ||C||, not eps * lam:
    lx1 = 1e9 gives f1 = 4.434 Hz here, 0.0 in numpy, for f3 = 1.2e10 Hz)."""
    c, py = FREQUENCY_MESSAGE.fullmatch(c_msg), FREQUENCY_MESSAGE.fullmatch(py_msg)
    if py is None or c is None:
        assert c_msg == py_msg
        return
    assert [c[i] for i in (1, 5, 7)] == [py[i] for i in (1, 5, 7)]
    fc, fp = (np.array([float(m[i]) for i in (2, 3, 4)]) for m in (c, py))
    if not np.all(np.isfinite(fp)):
        assert c_msg == py_msg   # a failed Cholesky or an overflow: (inf, inf, inf) in both
        return
    lam_c, lam_p = fc ** 2, fp ** 2
    close = np.abs(lam_c - lam_p) <= 1e-12 * lam_p
    rc, rp = float(c[6]), float(py[6])
    # Weyl's bound on the matrix each side forms (eps * ||C|| = eps * lam3) holds for ordinary
    # vectors; the ones this rule refuses can span dozens of orders, and there the two forms of
    # Minv K round apart without bound (measured: 7.7e-12 of lam3 with Jy 3.4e24, 7.8e-10 with
    # 3.4e49, 7.8e-8 beyond): then the verdict (f3/f1 > 1e6 on both sides) and the text decide
    weyl = np.abs(lam_c - lam_p) <= 1e-12 * lam_p[2]
    assert np.all(close | weyl) or (rc > 1e6 and rp > 1e6), (fc, fp)
    if close[0]:   # f1 = 0 in both: f3/f1 = inf in both (or the verdict, as above)
        assert rc == rp or abs(rc - rp) <= 1e-12 * rp or (rc > 1e6 and rp > 1e6)
    else:   # numpy's f1 is rounding noise: both refuse for it, each its own f3/f1
        assert rc > 1e6 and rp > 1e6
        assert rc == (fc[2] / fc[0] if fc[0] > 0 else math.inf)


BASE = lab_plate("M5").as_dict()
BAD = [
    dict(m=math.nan), dict(Jx=math.inf), dict(Jy=-math.inf), dict(Dxy=math.nan), dict(g=math.inf),
    dict(ex=math.nan, m=-1.0),                          # finiteness of all comes first
    dict(m=0.0), dict(m=-48.4), dict(Jx=0.0), dict(Jy=-1e-300),
    dict(Dxy=5.0), dict(Dxy=-5.0), dict(Jx=1.0, Jy=4.0, Dxy=2.0),    # Jx Jy = Dxy^2 exactly
    dict(lx1=0.0), dict(lx3=-0.45), dict(ly2=0.0), dict(ly4=-1e-5),
    dict(k2=-1.0), dict(b4=-150.0), dict(k3=-0.0001, lx4=0.0),       # lx4 is checked first
    dict(g=-9.81), dict(g=-1e16),
    dict(k1=0.0, k2=0.0), dict(k1=0.0, k2=0.0, k3=0.0, k4=0.0),
    dict(k1=1e-5, k2=1e-6), dict(k2=0.0, k3=1.9e-5),    # below 1e-9 of 2e4 a k_j carries nothing
    dict(k4=0.0, lx1=1.0, lx2=0.5, lx3=2.0, ly1=2.0, ly2=0.5, ly3=1.0),   # P1 P2 P3 on y = x + 1
    dict(k1=0.0, lx2=2.0, ly2=1.0, lx3=0.5, ly3=0.5, lx4=1.0, ly4=2.0),   # P2 P3 P4 on y = -x - 1
    dict(k4=0.0, lx1=1.0, lx2=0.5, lx3=2.0, ly1=2.0 + 1e-12, ly2=0.5, ly3=1.0),  # off by 1e-12
    # ill-conditioned: refused by the natural frequencies' span, f3/f1 > 1e6
    dict(m=1e-30), dict(m=1e-300), dict(lx1=1e9),
    dict(Dxy=math.sqrt(BASE["Jx"] * BASE["Jy"]) * (1 - 1e-15)),   # Jx*Jy - Dxy^2 a rounding error
    dict(Jx=7.495079702195432, Jy=4.694441075687379, Dxy=5.931712233372162),  # Cholesky fails
    dict(ly1=1e-7, ly2=1e-7, ly3=1e-7, ly4=1e-7),   # long thin, not on one line: roll f1 3.5e-6 Hz
    dict(k4=0.0, lx1=1.0, lx2=0.5, lx3=2.0, ly1=2.0 + 1e-6, ly2=0.5, ly3=1.0),  # 1e-6 off the line
]


@pytest.mark.parametrize("changes", BAD, ids=lambda c: ",".join(c))
def test_bad_parameters_give_pythons_message(core, changes):
    vals = {**BASE, **changes}
    with pytest.raises(ParameterError) as e:
        PlateParams(**vals)
    code, msg = core.validate([vals[n] for n in PARAMETER_NAMES])
    assert code != 0
    assert_same_message(msg, str(e.value))
    with pytest.raises(ValueError) as built:
        core.build([vals[n] for n in PARAMETER_NAMES])
    assert str(built.value) == msg


def exact_frequencies(v: dict[str, float]) -> list[float]:
    """Natural frequencies [Hz] of the double parameter values v, independent of any float
    eigensolver: det(K - lam M) = c0 + c1 lam + c2 lam^2 + c3 lam^3 in exact rationals, its
    three positive roots separated by the roots of its derivative and bisected (geometric
    means) in 80-digit Decimal."""
    getcontext().prec = 80
    Fr = lambda name: Fraction(v[name])
    X = [Fr("lx1"), -Fr("lx2"), -Fr("lx3"), Fr("lx4")]
    Y = [Fr("ly1"), Fr("ly2"), -Fr("ly3"), -Fr("ly4")]
    g = [(Fraction(1), Fr("ey") - Y[j], X[j] - Fr("ex")) for j in range(4)]
    K = [[sum(Fr(f"k{j + 1}") * g[j][a] * g[j][b] for j in range(4)) for b in range(3)]
         for a in range(3)]
    M = [[Fr("m"), 0, 0], [0, Fr("Jx"), -Fr("Dxy")], [0, -Fr("Dxy"), Fr("Jy")]]

    def det(lam):
        A = [[K[i][j] - lam * M[i][j] for j in range(3)] for i in range(3)]
        return (A[0][0] * (A[1][1] * A[2][2] - A[1][2] * A[2][1])
                - A[0][1] * (A[1][0] * A[2][2] - A[1][2] * A[2][0])
                + A[0][2] * (A[1][0] * A[2][1] - A[1][1] * A[2][0]))
    d = [det(Fraction(i)) for i in range(4)]   # the cubic through 4 points, exactly
    c3 = (d[3] - 3 * d[2] + 3 * d[1] - d[0]) / 6
    c2 = (d[2] - 2 * d[1] + d[0]) / 2 - 3 * c3
    c = [Decimal(x.numerator) / Decimal(x.denominator) for x in (d[0], d[1] - d[0] - c2 - c3, c2, c3)]
    poly = lambda x: ((c[3] * x + c[2]) * x + c[1]) * x + c[0]
    r = ((2 * c[2]) ** 2 - 12 * c[3] * c[1]).sqrt()
    q = -(2 * c[2] + (r if c[2] > 0 else -r)) / 2       # the stable quadratic formula
    a, b = sorted([q / (3 * c[3]), c[1] / q])
    top = 1 + max(abs(c[i] / c[3]) for i in range(3))
    roots = []
    for lo, hi in ((Decimal(0), a), (a, b), (b, top)):
        plo = poly(lo)
        for _ in range(3000):
            mid = (lo * hi).sqrt() if lo > 0 else hi / 2 ** 20
            if hi - lo <= hi * Decimal("1e-40") or mid in (lo, hi):
                break
            if (poly(mid) > 0) == (plo > 0):
                lo, plo = mid, poly(mid)
            else:
                hi = mid
        roots.append(float(((lo + hi) / 2).sqrt() / (2 * Decimal(math.pi))))
    return roots


@pytest.mark.parametrize("changes", [dict(m=1e-30), dict(lx1=1e9)], ids=["m", "lx1"])
def test_frequency_message_numbers_are_exact_roots(core, changes):
    """Where numpy's eigvalsh loses f1 (lx1 = 1e9: it prints 0.0) the Jacobi values are the
    roots of det(K - lam M) of the given doubles; 2 pi as a double costs 1e-16."""
    vals = {**BASE, **changes}
    c = FREQUENCY_MESSAGE.fullmatch(core.validate([vals[n] for n in PARAMETER_NAMES])[1])
    f = [float(c[i]) for i in (2, 3, 4)]
    assert np.allclose(f, exact_frequencies(vals), rtol=1e-13, atol=0)


@pytest.mark.parametrize("changes", [
    dict(k4=0.0, lx1=1.0, lx2=0.5, lx3=2.0, ly1=2.0 + 1e-4, ly2=0.5, ly3=1.0),  # 1e-4 off the line
    dict(lx1=500.0, lx2=500.0, lx3=500.0, lx4=500.0),    # a 1 km long plate, 0.5 m wide
    dict(ly1=1e-4, ly2=1e-4, ly3=1e-4, ly4=1e-4)],       # 0.2 mm wide: f3/f1 ~ 3e3
    ids=["nearly_collinear", "long", "thin"])
def test_nearly_collinear_or_long_thin_supports_are_valid(core, changes):
    """Valid in both: 2 * area / (longest side)^2 far above FLAT_TRIANGLE, f3/f1 below 1e6."""
    vals = {**BASE, **changes}
    PlateParams(**vals)
    assert core.validate([vals[n] for n in PARAMETER_NAMES]) == (0, "")


@pytest.mark.parametrize("name", ["xA", "yA"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_general_point_must_be_finite(core, name, value):
    pt = {"xA": 0.1, "yA": 0.2, name: value}
    code, msg = core.validate([BASE[n] for n in PARAMETER_NAMES], pt["xA"], pt["yA"])
    assert code != 0 and msg == f"parameter {name} = {value!r} breaks the rule: must be finite"


def test_valid_parameters_give_empty_message(core):
    assert core.validate([BASE[n] for n in PARAMETER_NAMES], 0.1, -0.2) == (0, "")


@st.composite
def parameter_vectors(draw):
    """Lab values each scaled by 10^e (e in [-2, 2], [-12, 12] or [-160, 160]), then up to two
    of them replaced by 0, a negative, NaN, inf, the smallest subnormal or 1e300."""
    out = {}
    for name, v in BASE.items():
        span = draw(st.sampled_from([2.0] * 4 + [12.0] * 2 + [160.0]))
        out[name] = (v if v != 0 else 0.1) * 10.0 ** draw(st.floats(-span, span))
    for name in draw(st.lists(st.sampled_from(PARAMETER_NAMES), max_size=2)):
        out[name] = draw(st.sampled_from([0.0, -1.0, -1e-300, math.nan, math.inf, -math.inf,
                                          5e-324, 1e300]))
    return out


def library_is_finite(p: PlateParams) -> bool:
    """Whether the library itself gets a finite model (its matrices, statics) from p."""
    mdl = PlateModel(p)
    with np.errstate(all="ignore"):
        try:
            mats = [mdl.Minv, mdl.K, mdl.B, mdl.A, mdl.Bh, mdl.Br, mdl.static_deflection,
                    mdl.static_loads, *OutputMap(mdl).matrices]
        except np.linalg.LinAlgError:
            return False
    return all(np.all(np.isfinite(a)) for a in mats)


@settings(max_examples=400, deadline=None)
@given(parameter_vectors())
def test_random_vectors_same_verdict_and_finite_outputs(vals):
    """C and Python agree on valid/invalid with the same message. A set Python accepts but
    cannot compute (its matrices overflow, K singular in doubles) C refuses cleanly; every other
    valid set runs to finite outputs, or a step refuses cleanly when the state overflows."""
    core = native_core()
    try:
        p = PlateParams(**vals)
        py = None
    except ParameterError as e:
        py = str(e)
    event("invalid" if py else "valid")
    vec = [vals[n] for n in PARAMETER_NAMES]
    code, msg = core.validate(vec)
    assert (code != 0) == (py is not None)
    if py is not None:
        assert_same_message(msg, py)
        return
    try:
        n = core.build(vec)
    except ArithmeticError as e:
        assert "non-finite" in str(e)
        # the library cannot compute it either: inf/nan, or a K singular to working precision
        # (e.g. T 1e84 m from the supports: the rank test in the frame of C passes)
        assert not library_is_finite(p) or np.linalg.cond(PlateModel(p).K) > 1e15
        event("valid, refused by build: not finite in doubles")
        return
    h = np.tile([1e-3, 0.0, -1e-3, 2e-3], (6, 1))
    try:
        y = n.run(h, np.zeros_like(h), 1e-3)
    except ArithmeticError:   # the exponential, an output or the state overflowed: refused
        event("valid, refused at run time: overflow")
        return
    event("valid, finite outputs" if np.all(np.isfinite(y)) else "valid, NON-FINITE outputs")
    assert np.all(np.isfinite(y))


# --- model exchange and statics ------------------------------------------------------------------
@SETTINGS
@given(plates(), st.lists(st.floats(-1, 1), min_size=14, max_size=14))
def test_derivatives_equal_state_space(p, v):
    mdl = PlateModel(p)
    s, h, dh = np.array(v[:6]), np.array(v[6:10]), np.array(v[10:])
    ref = mdl.A @ s + mdl.Bh @ h + mdl.Br @ dh
    scale = np.abs(mdl.A) @ np.abs(s) + np.abs(mdl.Bh) @ np.abs(h) + np.abs(mdl.Br) @ np.abs(dh)
    got = native_core().build(p).derivatives(s, h, dh)
    cond = np.linalg.cond(mdl.M)
    assert np.all(np.abs(got - ref) <= 1e-15 * max(cond, 10.0) * scale)


@SETTINGS
@given(plates(), st.lists(st.floats(-1, 1), min_size=14, max_size=14))
def test_outputs_equal_output_map(p, v):
    """plate_outputs evaluates the outputs from their meaning (g_j . q, S_j from delta_j, ...),
    not through the output map y = C s + Dh h + Dr dh + y0 that the core also builds (and that
    test_matrices_equal_library_* hold equal to the library's): equal to rounding. The bound is
    the rounding bound of either form: the map's |C| |s| + |Dh| |h| + |Dr| |dh| + |y0|, and
    for the support and point-A accelerations |g| . (the accelerations' own bound)."""
    n = native_core().build(p, XA, YA)
    s, h, dh = np.array(v[:6]), np.array(v[6:10]), np.array(v[10:])
    ref = n.C @ s + n.Dh @ h + n.Dr @ dh + n.y0
    scale = np.abs(n.C) @ np.abs(s) + np.abs(n.Dh) @ np.abs(h) + np.abs(n.Dr) @ np.abs(dh) + np.abs(n.y0)
    acc = np.abs(n.A[3:]) @ np.abs(s) + np.abs(n.Bh[3:]) @ np.abs(h) + np.abs(n.Br[3:]) @ np.abs(dh)
    for j in range(4):
        scale[OUTPUT_INDEX[f"ddw{j + 1}"]] += np.abs(n.G[:, j]) @ acc
    scale[OUTPUT_INDEX["ddwA"]] += np.abs([1.0, -YA, XA]) @ acc
    got = n.outputs(s, h, dh)
    # each form rounds at most 16 times along a row, by at most u = 2^-53 of the bound each time
    assert np.all(np.abs(got - ref) <= 2 * 16 * 2.0 ** -53 * scale), np.abs(got - ref) / np.where(scale > 0, scale, 1)


# heights below 1e-200 m are taken as 0: near the subnormal range a double has no relative
# precision left, so no relative bound can hold there (hypothesis finds h = 5e-324)
HEIGHTS = st.floats(-0.1, 0.1).map(lambda x: 0.0 if abs(x) < 1e-200 else x)


@SETTINGS
@given(plates(), st.lists(HEIGHTS, min_size=4, max_size=4))
def test_equilibrium_equals_library(p, h):
    mdl = PlateModel(p)
    n = native_core().build(p)
    got = n.equilibrium(h)
    assert np.all(got[3:] == 0)
    assert rel(got, mdl.equilibrium(np.array(h))) <= 1e-15 * max(np.linalg.cond(mdl.K), 10.0)
    # independent of the library: at rest on h nothing accelerates (K q = G k h)
    sd = n.derivatives(got, h, np.zeros(4))
    scale = np.abs(mdl.A[3:]) @ np.abs(got) + np.abs(mdl.Bh[3:]) @ np.abs(h)
    assert np.all(np.abs(sd[3:]) <= 1e-14 * max(np.linalg.cond(mdl.M), 10.0) * scale)
