"""The C sources (fmu_src/native/sources.c, through ctypes) against the Python profiles of
plate3dof.profiles: h and dh for every source kind and several parameter sets, at the times a
source FMU sees (communication points t_k + dt, steps and edges placed exactly on them), the
random tracks' lines and numpy's random generator reproduced in C, scipy's PCHIP on tables of
every shape, and the refusals (same parameter, value and rule as the Python ParameterError)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import plate3dof
from plate3dof.cosim.master import time_points
from plate3dof.fmu_build.native_sources import (NativeSource, NativeSourceError, library,
                                               parameter_values, source_tables_header)
from plate3dof.params import ParameterError
from plate3dof.profiles import SOURCES, example_csv_path
from plate3dof.profiles.measured import MeasuredTrack
from plate3dof.profiles.base import Vehicle
from support.tools import require_tool

RTOL = 1e-14          # relative to the run's peak of |h| (or |dh|)
# iso8608, rail: per step a phasor recurrence (sources.c, issue 16), against numpy's direct sum
# whose own rounding of the argument s w is ~1e-13 of the peak (docs/native_sources.md)
RANDOM, RTOL_RANDOM = ("iso8608", "rail"), 1e-12
RESOURCES = str(example_csv_path().parent)

# Kinds whose C code uses only + - * / (and comparisons): IEEE arithmetic in the same order
# gives the same bits. The others call cos/sin/pow/exp/acos, which numpy may take from another
# implementation (SIMD) than the C library: rounding-level differences are allowed there.
BITWISE = ("heaviside", "csv")

V = 2.0        # obstacle speed: support 1 (lx1 = 0.45) meets x = 1.05 at t = 0.3, support 2 at 0.75
PARAMETER_SETS: dict[str, list[dict]] = {
    "heaviside": [{}, {"case": 4, "amplitude": 0.03, "t_step": 0.35},
                  {"case": -1, "mask1": 0.3, "mask2": 0.0, "mask3": -2.0, "mask4": 1e-3, "t_step": 0.1},
                  {"case": 5, "amplitude": -0.02, "t_step": 1.0}],
    "obstacles": [{},
                  {"v": 3.0, "obstacles": "bump(x=1.0, height=0.02, length=0.5); step(x=1.6, height=-0.01, side=right)"},
                  {"v": V, "obstacles": "wedge(x=1.05, height=0.03, length=0.1, side=left); "
                                        "ramp(x=1.05, height=0.01, length=0.3, side=right); "
                                        "pothole(x=1.45, depth=0.02, length=0.2); step(x=1.05, height=0.005)"},
                  {"v": 0.5, "s0": -0.2, "lx1": 0.6, "ly4": 0.3,
                   "obstacles": " BUMP ( x = 0.8 , height = 0.01 , length = 0.25 , side = Left ) ;; "}],
    "harmonic": [{}, {"v": 8.0, "wavelength_left": 1.3, "phase_right": 0.7},
                 {"v": 40.0, "s0": 100.0, "wavelength_right": 0.31, "amplitude_left": -0.002}],
    "iso8608": [{}, {"v": 15.0, "road_class": "B", "seed": 4, "n_harmonics": 500},
                {"v": 30.0, "road_class": " h ", "seed": 123456, "waviness": 2.5, "coherence_decay": 0.0},
                {"v": 5.0, "road_class": "A", "seed": 2**31 - 1, "n_min": 0.05, "n_max": 10.0,
                 "n_harmonics": 3000, "coherence_decay": 3.0}],
    "rail": [{}, {"v": 25.0, "spectrum": "FRA6", "seed": 9, "n_harmonics": 700},
             {"v": 33.3, "spectrum": "german_low", "seed": 1}, {"spectrum": "GERMAN-HIGH", "seed": 2},
             {"v": 44.4, "spectrum": "FRA1", "seed": 0, "n_harmonics": 1}],
    "csv": [{}, {"v": 6.0, "s0": 12.0}, {"v": 0.0, "s0": 3.3}, {"v": 30.0, "s0": -5.0}],
}


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return library(tmp_path_factory.mktemp("native_sources"))


def source_times(t0: float, stop: float, dt: float) -> np.ndarray:
    """The times a source FMU evaluates: t0 after initialization, then t_k + dt_k after each
    doStep(t_k, dt_k) on the master's grid (plate3dof.cosim.master.time_points)."""
    tp = time_points(t0, stop, dt)
    return np.concatenate([[t0], tp[:-1] + np.diff(tp)])


def assert_same(py, c, t, kind: str, label: str = "", scale_t=None) -> None:
    """h, dh and ddh equal to RTOL of the run's peak; scale_t: times whose peak sets the scale
    too (the random tracks: a 10 s drive, so that a short window's small excursion does not make
    numpy's own summation error of a few 1e-15 of the track's amplitude look large)."""
    for what in ("h", "dh", "ddh"):
        a, b = getattr(py, what)(t), getattr(c, what)(t)
        if kind in BITWISE:
            assert np.array_equal(a, b), (kind, label, what, np.abs(a - b).max())
        peak = np.abs(a).max()
        if scale_t is not None:
            peak = max(peak, np.abs(getattr(py, what)(scale_t)).max())
        rtol = RTOL_RANDOM if kind in RANDOM else RTOL
        assert np.abs(a - b).max() <= rtol * peak, (kind, label, what, np.abs(a - b).max() / peak)


@pytest.mark.parametrize("kind", list(SOURCES))
def test_every_kind_equals_the_python_profile(lib, kind):
    for i, values in enumerate(PARAMETER_SETS[kind]):
        py = SOURCES[kind].build(values)
        c = NativeSource(lib, kind, values, resources=RESOURCES)
        # the random tracks cost ~1 ms an evaluation (thousands of harmonics): shorter runs
        fine = (0.0, 0.1 if kind in ("iso8608", "rail") else 2.0, 1e-3)
        drive = source_times(0.0, 10.0, 0.05) if kind in ("iso8608", "rail") else None
        for t0, stop, dt in (fine, (0.0, 10.0, 0.05), (0.25, 3.0, 0.01), (0.0, 1.0, 0.3)):
            assert_same(py, c, source_times(t0, stop, dt), kind, f"set {i}, dt {dt}", drive)


def test_steps_and_edges_on_communication_points(lib):
    """Steps placed exactly on communication points land on the same side in C as in Python,
    on the master's grid and on libcosim's integer-nanosecond grid (and an ulp either side)."""
    cases = [("heaviside", {"t_step": 0.35, "case": 0}), ("heaviside", {"t_step": 0.3, "case": 3}),
             ("obstacles", PARAMETER_SETS["obstacles"][2])]
    for kind, values in cases:
        py, c = SOURCES[kind].build(values), NativeSource(lib, kind, values)
        for dt in (0.05, 0.01, 1e-3):
            t = source_times(0.0, 1.0, dt)
            ns = np.arange(0, 1_000_000_001, int(round(dt * 1e9))) / 1e9
            for grid in (t, ns, np.nextafter(t, 0), np.nextafter(t, 2)):
                assert_same(py, c, grid, kind, f"dt {dt}")


def test_obstacle_edges_met_on_the_grid(lib):
    """The wedge/ramp/step of set 2 start at x = 1.05: support 1 meets it at t = 0.3 exactly on
    the grid of dt = 0.05 (t = 0.25 + 0.05), where Python's reached() already counts it."""
    values = PARAMETER_SETS["obstacles"][2]
    c, py = NativeSource(lib, "obstacles", values), SOURCES["obstacles"].build(values)
    t = 0.25 + 0.05
    assert np.array_equal(c.h(t), py.h(t))
    h, dh = c.h(t), c.dh(t)
    assert h[0] == pytest.approx(0.005, abs=1e-15)   # the step (both sides), the wedge's foot
    assert h[3] == pytest.approx(0.005, abs=1e-15)   # right front: the step, the ramp's foot
    assert dh[0] == pytest.approx(V * 0.03 / 0.1)    # on the wedge: v height / length
    assert dh[3] == pytest.approx(V * 0.01 / 0.3)    # on the ramp
    assert h[1] == 0.0 and dh[1] == 0.0              # support 2 meets x = 1.05 only at 0.75
    t2 = 0.7 + 0.05
    assert c.h(t2)[1] == pytest.approx(0.005, abs=1e-15) and c.dh(t2)[1] == pytest.approx(V * 0.3)


def test_random_lines_are_the_python_lines(lib):
    for kind in ("iso8608", "rail"):
        for values in PARAMETER_SETS[kind]:
            py, c = SOURCES[kind].build(values), NativeSource(lib, kind, values)
            n, C = c.lines()
            assert np.array_equal(n, py.n)
            assert np.abs(C - py.coeffs).max() <= 2e-15 * np.abs(py.coeffs).max()


@settings(max_examples=60, deadline=None)
@given(seed=st.one_of(st.integers(0, 2**31 - 1), st.integers(0, 2**64 - 1)),
       n=st.integers(1, 40), low=st.floats(-10, 10), width=st.floats(1e-3, 10))
def test_numpy_default_rng_reproduced(lib, seed, n, low, width):
    expect = np.random.default_rng(seed).uniform(low, low + width, n)
    assert np.array_equal(lib.uniform(seed, low, low + width, n), expect)


def test_rng_known_seeds(lib):
    for seed in (0, 1, 4, 9, 2**32 - 1, 2**32, 2**63 + 12345):
        assert np.array_equal(lib.uniform(seed, 0.0, 2 * np.pi, 4096),
                              np.random.default_rng(seed).uniform(0.0, 2 * np.pi, 4096))


# --- tables (PCHIP) ----------------------------------------------------------------------------
def _write(tmp_path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_bytes(text.encode())
    return str(p)


def test_csv_formats(lib, tmp_path):
    """Header, comments, blank lines, CRLF and lone CR, spaces around fields: read as
    measured.read_table reads them."""
    rows = [(0.0, 0.0, 0.01), (0.5, 0.004, 0.0), (1.25, -0.002, 0.003), (2.0, 0.0, 0.0), (3.0, 0.01, 0.01)]
    body = [f"{a!r}, {b!r} ,{c!r}" for a, b, c in rows]
    files = {
        "plain.csv": "\n".join(body) + "\n",
        "header.csv": "# a comment\n\ndistance,left,right\n" + "\n".join(body),
        "crlf.csv": "distance,left,right\r\n" + "\r\n".join(body) + "\r\n",
        "cr.csv": "# c\r" + "\r".join(body),
        "inline.csv": "s,l,r\n" + "\n".join(b + "   # note" for b in body) + "\n\n# end\n",
    }
    for name, text in files.items():
        path = _write(tmp_path, name, text)
        values = {"v": 1.5, "s0": -0.5, "file": path}
        py, c = SOURCES["csv"].build(values), NativeSource(lib, "csv", values)
        assert_same(py, c, source_times(0.0, 3.0, 1e-3), "csv", name)


tables = st.integers(2, 12).flatmap(lambda n: st.tuples(
    st.lists(st.floats(1e-3, 5.0), min_size=n - 1, max_size=n - 1),
    st.lists(st.one_of(st.just(0.0), st.floats(-0.05, 0.05)), min_size=n, max_size=n),
    st.lists(st.one_of(st.just(0.01), st.floats(-0.05, 0.05)), min_size=n, max_size=n),
    st.floats(-3.0, 3.0)))


@pytest.mark.filterwarnings("ignore:overflow encountered")   # scipy, on subnormal slopes
@settings(max_examples=80, deadline=None)
@given(table=tables)
def test_pchip_is_scipy_bit_for_bit(lib, tmp_path_factory, table):
    """Random tables (2 to 12 rows: the linear two-point case, flat stretches, sign changes,
    uneven spacing) at the knots, between them, beyond both ends and exactly on the ends."""
    steps, left, right, x0 = table
    x = x0 + np.concatenate([[0.0], np.cumsum(steps)])
    data = np.column_stack([x, left, right])
    path = tmp_path_factory.mktemp("pchip") / "t.csv"
    path.write_text("distance,left,right\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in data))
    veh = {"v": 1.0, "s0": 0.0, "lx1": 1.0, "lx2": 1.0, "lx3": 1.0, "lx4": 1.0}
    py = MeasuredTrack(Vehicle.from_values({**SOURCES["csv"].defaults(), **veh}), data)
    c = NativeSource(lib, "csv", {**veh, "file": str(path)})
    # support j at s = t + X_j, X = (1, -1, -1, 1): sample around every knot and both ends
    s = np.concatenate([x, (x[1:] + x[:-1]) / 2, np.nextafter(x, -np.inf), np.nextafter(x, np.inf),
                        [x[0] - 1.0, x[-1] + 1.0], np.linspace(x[0] - 0.5, x[-1] + 0.5, 50)])
    for X in (1.0, -1.0):
        t = s - X
        for what in ("h", "dh"):
            assert np.array_equal(getattr(c, what)(t), getattr(py, what)(t)), what


def test_csv_held_beyond_the_ends(lib, tmp_path):
    path = _write(tmp_path, "t.csv", "0,0.1,0.2\n1,0.3,-0.1\n2,0.2,0.0\n")
    c = NativeSource(lib, "csv", {"v": 1.0, "s0": 0.0, "file": path})
    t = np.array([-10.0, 10.0])            # far before and after the table (support 1 at t + 0.45)
    assert np.array_equal(c.h(t)[:, [0, 3]], [[0.1, 0.2], [0.2, 0.0]])
    assert np.array_equal(c.dh(t), np.zeros((2, 4)))


# --- refusals ----------------------------------------------------------------------------------
BAD = [
    ("heaviside", {"case": 7}), ("heaviside", {"case": -2}), ("heaviside", {"case": -1, "mask2": math.nan}),
    ("heaviside", {"amplitude": math.inf}), ("heaviside", {"t_step": math.nan}),
    ("obstacles", {"v": -1.0}), ("obstacles", {"v": math.nan}), ("obstacles", {"lx2": 0.0}),
    ("obstacles", {"ly3": -0.1}), ("obstacles", {"s0": math.inf}),
    ("obstacles", {"obstacles": "hole(x=1)"}), ("obstacles", {"obstacles": "step x=1"}),
    ("obstacles", {"obstacles": "step(x=1, height=a)"}), ("obstacles", {"obstacles": "step(x=1, 2)"}),
    ("obstacles", {"obstacles": "bump(x=1, height=0.1, length=0)"}),
    ("obstacles", {"obstacles": "wedge(x=nan, height=0.1, length=1)"}),
    ("obstacles", {"obstacles": "step(x=1, height=inf)"}),
    ("obstacles", {"obstacles": "step(x=1, height=0.1, side=up)"}),
    ("obstacles", {"obstacles": "ramp(x=1, height=0.1, length=1, width=2)"}),
    ("obstacles", {"obstacles": "pothole(x=1, height=0.1, length=1)"}),
    ("obstacles", {"obstacles": "step(x=1)"}),
    ("harmonic", {"wavelength_left": 0.0}), ("harmonic", {"amplitude_right": math.nan}),
    ("harmonic", {"phase_left": math.inf}),
    ("iso8608", {"road_class": "Q"}), ("iso8608", {"road_class": "AB"}), ("iso8608", {"seed": -1}),
    ("iso8608", {"n_harmonics": 0}), ("iso8608", {"n_harmonics": 100_001}), ("iso8608", {"n_min": 0.0}),
    ("iso8608", {"n_max": 0.005}), ("iso8608", {"waviness": math.nan}),
    ("iso8608", {"coherence_decay": -1.0}),
    ("rail", {"spectrum": "FRA7"}), ("rail", {"spectrum": ""}), ("rail", {"seed": -3}),
    ("rail", {"n_harmonics": 0}), ("rail", {"n_max": math.inf}),
    ("csv", {"file": "/nonexistent/track.csv"}),
]


@pytest.mark.parametrize("kind,values", BAD, ids=[f"{k}-{list(v.items())[0]}" for k, v in BAD])
def test_refusals_name_parameter_value_and_rule(lib, kind, values):
    with pytest.raises(ParameterError) as py:
        SOURCES[kind].build(values)
    with pytest.raises(NativeSourceError) as c:
        NativeSource(lib, kind, values)
    msg = str(c.value)
    assert msg.startswith(f"parameter {py.value.parameter} = "), (msg, str(py.value))
    if kind != "obstacles" or py.value.parameter != "obstacles":
        assert msg == str(py.value)    # the same text, value printed as Python's repr
    assert "breaks the rule" in msg


@pytest.mark.parametrize("text,rule", [
    ("1,2\n3,4\n", "at least two rows"), ("0,1,2\n", "at least two rows"),
    ("0,1,2\n0,2,3\n", "strictly increasing"), ("0,1,2\n1,nan,3\n", "finite"),
    ("0,1,2\n1,2\n", "three numbers"), ("h\n0,1,2\n1,x,3\n", "three numbers")])
def test_bad_tables_refused(lib, tmp_path, text, rule):
    path = _write(tmp_path, "bad.csv", text)
    with pytest.raises(ParameterError, match=rule):
        SOURCES["csv"].build({"file": path})
    with pytest.raises(NativeSourceError, match=rule) as c:
        NativeSource(lib, "csv", {"file": path})
    assert str(c.value).startswith("parameter file = ")


def test_example_table_needs_the_resources_folder(lib):
    with pytest.raises(NativeSourceError, match="parameter file = '' .*resources"):
        NativeSource(lib, "csv", {})


def test_header_follows_the_tables():
    """The parameter order the C code reads is each SourceSpec's table order."""
    text = source_tables_header()
    for name, spec in SOURCES.items():
        for i, p in enumerate(spec.parameters):
            assert f"    {name.upper()}_{p.name} = {i}," in text
    assert parameter_values(SOURCES["rail"], {"seed": 5})[[p.name for p in SOURCES["rail"].parameters].index("seed")] == 5


_SANITIZED = r'''
import os, sys, tempfile
import numpy as np
from plate3dof.fmu_build.native_sources import NativeLibrary, NativeSource, NativeSourceError
from test_native_sources import BAD, PARAMETER_SETS, RESOURCES
lib = NativeLibrary(sys.argv[1])
t = np.linspace(-1, 12, 300)
n = 0
for kind, sets in PARAMETER_SETS.items():
    for v in sets:
        c = NativeSource(lib, kind, v, resources=RESOURCES)
        c.h(t), c.dh(t)
        n += 1
for kind, v in BAD:
    try:
        NativeSource(lib, kind, v)
    except NativeSourceError:
        n += 1
d = tempfile.mkdtemp()
for i, text in enumerate(["1,2\n3,4\n", "0,1,2\n", "x\n\n#c\r\n0,1,2\r1,2,3\r\n2,3,4", "", "#only\n",
                          "0,1,2,3\n1,2,3,4\n", "0," * 300 + "\n", "0,1,2\n1,2,3\n" * 2000]):
    p = os.path.join(d, f"{i}.csv")
    open(p, "w").write(text)
    try:
        NativeSource(lib, "csv", {"file": p}).h(t)
    except NativeSourceError:
        pass
    n += 1
print("ran", n)
'''


@pytest.mark.needs_tool("gcc")
def test_sanitizer_build_runs_every_case_clean(tmp_path):
    """sources.c built with AddressSanitizer and UndefinedBehaviorSanitizer (system gcc) through
    every parameter set, every refusal and odd tables: no report (a report aborts the process)."""
    import shutil
    import subprocess
    import sys

    from plate3dof.fmu_build.native_sources import NATIVE_DIR, SOURCES_C, write_tables

    gcc = require_tool("gcc")
    write_tables(tmp_path)
    lib = tmp_path / "libsan.so"
    subprocess.run([gcc, "-std=c11", "-O1", "-g", "-ffp-contract=off", "-fno-omit-frame-pointer",
                    "-fsanitize=address,undefined", "-fno-sanitize-recover=undefined", "-shared",
                    "-fPIC", f"-I{tmp_path}", f"-I{NATIVE_DIR}", str(SOURCES_C), "-o", str(lib), "-lm"],
                   check=True)
    preload = ":".join(subprocess.run([gcc, f"-print-file-name={n}"], capture_output=True, text=True,
                                      check=True).stdout.strip() for n in ("libasan.so", "libubsan.so"))
    env = {**__import__("os").environ, "LD_PRELOAD": preload, "ASAN_OPTIONS": "detect_leaks=0",
           # this process's plate3dof first: sys.path may start with the resources folder of a
           # pythonfmu FMU run earlier in the session (its script puts it there), whose bundled
           # plate3dof has no fmu_src
           "PYTHONPATH": __import__("os").pathsep.join([str(Path(plate3dof.__file__).parents[1]),
                                                        *sys.path])}
    r = subprocess.run([sys.executable, "-c", _SANITIZED, str(lib)], capture_output=True, text=True,
                       env=env, timeout=600, cwd=str(Path(__file__).parent))
    assert r.returncode == 0 and "ran" in r.stdout, r.stderr[-3000:]
    assert "runtime error" not in r.stderr and "AddressSanitizer" not in r.stderr
