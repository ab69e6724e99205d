"""The random-track sources per step (issue 16, item 4): sources.c turns each harmonic's phasor
by one step instead of evaluating a cos and a sin per harmonic and support. Held against two
evaluations of the same lines (the Python profile's n and coefficients) independent of the C
code: the direct harmonic sum of plate3dof.profiles.random_track.RandomTrack._eval (numpy, what
the sources computed before), and that sum in extended precision (np.longdouble, 64-bit
mantissa), the exact value to ~1e-16. Over 600 s at a constant step, the times accumulated as
an FMU's glue accumulates them (t + dt, so each step differs from dt in its last bits); and at
variable steps, a jump back in time (an FMU state restored) and a time repeated.

Over 600 s numpy's own sum is off the exact one by up to 4e-12 of dh's peak (it rounds the
argument s w, up to 5e4 rad there, to an ulp of 7e-12); the C recurrence stays within 1e-14 of
the exact sum. So h is held to numpy's sum to 1e-12 of the peak, dh to numpy's sum to its own
deviation from the exact sum plus 1e-13, and both to the exact sum to 1e-13.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plate3dof.fmu_build.native_sources import NativeSource, library
from plate3dof.profiles import SOURCES

RTOL = 1e-12
CASES = {   # the defaults (ISO 8608 class C, FRA 4 at 5 m/s), and the wagon's FRA 4 at 80 km/h
    "iso8608-default": ("iso8608", {}),
    "rail-FRA4-80kmh": ("rail", {"spectrum": "FRA4", "v": 80 / 3.6}),
}


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return library(tmp_path_factory.mktemp("random_steps"))


def accumulated(dts: np.ndarray, t0: float = 0.0) -> np.ndarray:
    """t0, t0 + dt_0, (t0 + dt_0) + dt_1, ...: what the glue's time is after each doStep."""
    return np.concatenate([[t0], t0 + np.cumsum(dts)])


def exact(profile, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """h and dh of a RandomTrack in extended precision: the same lines (n, w = 2 pi n as the
    profile rounds it, coefficients), positions s0 + v t + X_j and arguments s w unrounded."""
    L = np.longdouble
    assert np.finfo(L).eps < 1e-18, "needs an extended long double (x86_64 Linux: 80-bit)"
    veh = profile.vehicle
    w = (2 * np.pi * profile.n).astype(L)
    X = (veh.lx[0], -veh.lx[1], -veh.lx[2], veh.lx[3])   # base.Vehicle.positions' offsets
    h = np.empty((len(t), 4))
    dh = np.empty((len(t), 4))
    for j, side in enumerate((0, 0, 1, 1)):
        cr = profile.coeffs[side].real.astype(L)
        ci = profile.coeffs[side].imag.astype(L)
        for i, ti in enumerate(t):
            a = (L(veh.s0) + L(veh.v) * L(ti) + L(X[j])) * w
            c, s = np.cos(a), np.sin(a)
            h[i, j] = np.sum(c * cr - s * ci)
            dh[i, j] = L(veh.v) * np.sum(-(c * w) * ci - (s * w) * cr)
    return h, dh


def peak_error(ref: np.ndarray, got: np.ndarray) -> float:
    """Largest deviation of each column relative to that column's peak, the worst column."""
    peak = np.abs(ref).max(axis=0)
    assert (peak > 0).all(), "the run must excite every support"
    return float((np.abs(got - ref).max(axis=0) / peak).max())


@pytest.mark.parametrize("case", list(CASES))
def test_600_s_at_a_constant_step_equals_the_direct_sum(lib, case):
    """600 s at 1 ms (600 001 evaluations in order, every one needed by the recurrence); h and
    dh compared with the direct sum at every 100th point and at the last 500."""
    kind, values = CASES[case]
    n = 600_000
    t = accumulated(np.full(n, 1e-3))
    c = NativeSource(lib, kind, values)
    h, dh, _ = c._eval(t)   # (h, dh, ddh)
    idx = np.unique(np.concatenate([np.arange(0, n + 1, 1000), np.arange(n - 100, n + 1)]))
    py = SOURCES[kind].build(values)
    h_np, dh_np = py.h(t[idx]), py.dh(t[idx])
    h_ex, dh_ex = exact(py, t[idx])
    # both against the exact sum (scaled by its peak), and against numpy's, whose own error
    # bounds what can agree with it
    assert peak_error(h_ex, h[idx]) <= 1e-13 and peak_error(dh_ex, dh[idx]) <= 1e-13, case
    assert peak_error(h_np, h[idx]) <= RTOL, case
    assert peak_error(dh_np, dh[idx]) <= peak_error(dh_ex, dh_np) + 1e-13, case
    assert peak_error(dh_ex, dh_np) > 1e-13   # numpy's rounding is real, not a loose bound


@pytest.mark.parametrize("case", list(CASES))
def test_variable_steps_jumps_and_repeats_equal_the_direct_sum(lib, case):
    """Steps drawn between 0.2 ms and 5 ms, runs of a constant step among them, the same time
    twice, a jump back by 3 s and on again: every point within 1e-12 of the peak."""
    kind, values = CASES[case]
    rng = np.random.default_rng(7)
    dts = np.concatenate([rng.uniform(2e-4, 5e-3, 2000), np.full(3000, 2e-3),
                          rng.choice([1e-3, 2e-3], 2000), np.full(1000, 1e-3)])
    t = accumulated(dts, 0.25)
    t = np.concatenate([t[:4000], t[3999:4000], t[4000:6000] - 3.0, t[6000:]])
    c = NativeSource(lib, kind, values)
    py = SOURCES[kind].build(values)
    h, dh, _ = c._eval(t)   # (h, dh, ddh)
    assert peak_error(py.h(t), h) <= RTOL, case
    assert peak_error(py.dh(t), dh) <= RTOL, case
    # a time given twice in a row gives the same outputs twice
    assert np.array_equal(h[3999], h[4000]) and np.array_equal(dh[3999], dh[4000])


def test_same_times_same_numbers_in_fresh_sources(lib):
    """Two sources made alike and fed the same times give the same bits (the recurrence is a
    cache: its state follows from the times given since the source was made)."""
    t = accumulated(np.full(5000, 1e-3))
    a = NativeSource(lib, "rail", {"spectrum": "FRA4"})._eval(t)
    b = NativeSource(lib, "rail", {"spectrum": "FRA4"})._eval(t)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def kernel_width(lib, source) -> int:
    """The width of the lines kernel the C source chose when it was made (4: AVX)."""
    import ctypes

    f = lib.lib.source_kernel_width
    f.argtypes, f.restype = [ctypes.c_void_p], ctypes.c_int
    return f(source._buf)


def cpu_has_avx() -> bool:
    """AVX as the Linux kernel reports it (and enables it: the flag is cleared without OS support)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        pytest.skip("needs /proc/cpuinfo (Linux) to know whether the CPU has AVX")
    return any(ln.startswith("flags") and "avx" in ln.split(":", 1)[1].split()
               for ln in text.splitlines())


def test_every_kernel_gives_the_same_bits(lib, tmp_path):
    """sources.c's three kernels of the per-step sums do the same operations per lane: the AVX
    one (four lines an instruction, chosen at run time on CPUs that have it), the two-wide
    vector one (SSE2 or NEON: the baseline binaries, -DSOURCES_NO_AVX here) and the plain C one
    (-DSOURCES_SCALAR, what another compiler builds from the FMU's sources): the same bits,
    over runs long enough to cross several re-anchorings."""
    from plate3dof.fmu_build.native_sources import NativeLibrary, compile_library

    libs = {"default": lib,
            "two-wide": NativeLibrary(compile_library(tmp_path / "v2", ["-DSOURCES_NO_AVX"])),
            "plain": NativeLibrary(compile_library(tmp_path / "plain", ["-DSOURCES_SCALAR"]))}
    widths = {"default": 4 if cpu_has_avx() else 2, "two-wide": 2, "plain": 1}
    t = accumulated(np.full(3000, 1e-3))
    for kind, values in {**CASES, "K not a multiple of 4": ("rail", {"n_harmonics": 1021})}.values():
        runs = {}
        for name, library_ in libs.items():
            src = NativeSource(library_, kind, values)
            assert kernel_width(library_, src) == widths[name], (kind, name)
            runs[name] = src._eval(t)
        for name in ("two-wide", "plain"):
            assert np.array_equal(runs[name][0], runs["default"][0]), (kind, name)
            assert np.array_equal(runs[name][1], runs["default"][1]), (kind, name)


def stepped(kind: str, values: dict, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Python profile's stepper, one time per call (as a pythonfmu source evaluates)."""
    st = SOURCES[kind].build(values).stepper()
    out = [st.h_dh(x) for x in t]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


@pytest.mark.parametrize("case", list(CASES))
def test_python_stepper_over_60_s_equals_the_direct_sum(case):
    """The Python phasor recurrence (profiles.random_track.PhasorStepper): 60 s at
    1 ms, every call in order, against the extended-precision sum and numpy's direct sum."""
    kind, values = CASES[case]
    n = 60_000
    t = accumulated(np.full(n, 1e-3))
    h, dh = stepped(kind, values, t)
    idx = np.unique(np.concatenate([np.arange(0, n + 1, 250), np.arange(n - 100, n + 1)]))
    py = SOURCES[kind].build(values)
    h_ex, dh_ex = exact(py, t[idx])
    assert peak_error(h_ex, h[idx]) <= 1e-13 and peak_error(dh_ex, dh[idx]) <= 1e-13, case
    assert peak_error(py.h(t[idx]), h[idx]) <= RTOL and peak_error(py.dh(t[idx]), dh[idx]) <= RTOL


@pytest.mark.parametrize("case", list(CASES))
def test_python_stepper_at_variable_steps_jumps_and_repeats(case):
    """The C test's times (variable steps, constant runs, a repeat, a jump back by 3 s):
    every point within 1e-12 of the peak of the direct sum; a repeated time, the same bits."""
    kind, values = CASES[case]
    rng = np.random.default_rng(7)
    dts = np.concatenate([rng.uniform(2e-4, 5e-3, 500), np.full(1000, 2e-3),
                          rng.choice([1e-3, 2e-3], 500), np.full(300, 1e-3)])
    t = accumulated(dts, 0.25)
    t = np.concatenate([t[:1500], t[1499:1500], t[1500:2000] - 3.0, t[2000:]])
    h, dh = stepped(kind, values, t)
    py = SOURCES[kind].build(values)
    assert peak_error(py.h(t), h) <= RTOL and peak_error(py.dh(t), dh) <= RTOL, case
    assert np.array_equal(h[1499], h[1500]) and np.array_equal(dh[1499], dh[1500])


def test_other_profiles_step_as_they_evaluate():
    """Every other kind's stepper is the profile itself: h_dh, the same bits as h and dh."""
    for kind in ("heaviside", "obstacles", "harmonic", "csv"):
        p = SOURCES[kind].build({})
        assert p.stepper() is p, kind


@pytest.mark.parametrize("kind", ["heaviside", "obstacles", "harmonic", "iso8608", "rail", "csv"])
def test_python_h_dh_in_one_pass_is_h_and_dh(kind):
    """Profile.h_dh, what the pythonfmu sources call per step (one cos and sin per harmonic
    for both outputs of a random track): bit for bit h(t) and dh(t) evaluated apart, at a
    scalar time (one step) and at an array of times (a 10 s drive)."""
    from plate3dof.profiles import SOURCES

    p = SOURCES[kind].build({})
    for t in (0.0, 0.37, 7.125, np.linspace(0.0, 10.0, 257)):
        h, dh = p.h_dh(t)
        assert np.array_equal(h, p.h(t)) and np.array_equal(dh, p.dh(t)), (kind, t)
        assert np.shape(h) == np.shape(t) + (4,)
