"""The native source FMUs (Source*Native2/3.fmu, C, no Python inside) and the native SSP packages.

- each native source, FMI 2.0 and 3.0, equals its pythonfmu source FMU (an independent
  implementation: the Python profile inside pythonfmu) over runs with steps and obstacle edges
  on communication points, for every kind and several parameter sets;
- refusals: a bad parameter (status Error at exitInitializationMode and at every step, the
  reason logged: parameter, value, rule), a fixed parameter set after initialization;
- no FMU of a native package carries Python code or needs libpython (archive + ELF NEEDED);
- every variant of paper_matrix_native.ssp and railway_wagon_native.ssp gives the pythonfmu
  package's numbers with the project's SSP runner, and in libcosim (libcosimpy);
- 20 consecutive libcosim executions of the native wagon package in one process: same numbers
  every time, flat memory, normal exit (no child process needed, unlike the pythonfmu one).
"""
from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from plate3dof.fmu_build.native import fmu_file
from plate3dof.cosim.ssp import SSPRunner, list_variants, run_ssp_libcosim
from plate3dof.cosim.ssp_packages import NATIVE, PYTHONFMU, build_ssps, packages
from native_support import FMULogs
from plate3dof.params import ParameterError
from plate3dof.profiles import SOURCES

from test_native_sources import PARAMETER_SETS, source_times

RTOL_SOURCE = 1e-14   # relative to the run's peak of |h| (or |dh|)
RTOL_RANDOM = 1e-12   # iso8608, rail: the C recurrence vs numpy's direct sum (test_native_sources)


def rtol_source(kind: str) -> float:
    return RTOL_RANDOM if kind in ("iso8608", "rail") else RTOL_SOURCE
RTOL_SSP = 1e-12      # relative to the run's peak of each output
ERROR = 3
OUTS = [f"{s}{j}" for s in ("h", "dh") for j in range(1, 5)]


@lru_cache(maxsize=None)
def _unzipped(path: str):
    return extract(path), read_model_description(path)


class Src:
    """One source instance (pythonfmu or native, FMI 2 or 3) driven step by step in fmpy."""

    def __init__(self, path: str, name: str = "src"):
        self.dir, self.md = _unzipped(path)
        self.version = int(self.md.fmiVersion[0])
        cls = FMU2Slave if self.version == 2 else FMU3Slave
        self.fmu = cls(guid=self.md.guid, unzipDirectory=self.dir,
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.logs = FMULogs(self.fmu, self.version)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.out = [self.vars[n].valueReference for n in OUTS]

    def errors(self) -> list[str]:
        return self.logs.errors()

    def set(self, values: dict) -> None:
        for name, value in values.items():
            v = self.vars[name]
            vr = [v.valueReference]
            if v.type == "String":
                self.fmu.setString(vr, [str(value)])
            elif v.type in ("Integer", "Int32"):
                (self.fmu.setInteger if self.version == 2 else self.fmu.setInt32)(vr, [int(value)])
            else:
                (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)(vr, [float(value)])

    def y(self) -> np.ndarray:
        return np.array((self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)(self.out))

    def init(self, values: dict, t0: float) -> None:
        if self.version == 2:
            self.fmu.setupExperiment(startTime=t0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=t0)
        self.set(values)
        self.fmu.exitInitializationMode()

    def run(self, values: dict, times: np.ndarray) -> np.ndarray:
        """Outputs after init at times[0], then after each doStep(t_k, t_k+1 - t_k)."""
        self.init(values, times[0])
        rows = [self.y()]
        for a, b in zip(times[:-1], times[1:]):
            self.fmu.doStep(a, b - a)
            rows.append(self.y())
        return np.array(rows)

    def close(self) -> None:
        try:
            self.fmu.terminate()
        except FMICallException:   # e.g. still in initialization mode after a refusal
            pass
        self.fmu.freeInstance()


def peak_errors(got: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    """Largest deviation of h (columns 0..3) and dh (4..7) relative to ref's peak of each; a
    reference that is 0 throughout (dh of a Heaviside) must be met exactly (else inf)."""
    out = {}
    for cols, what in ((slice(0, 4), "h"), (slice(4, 8), "dh")):
        peak = np.abs(ref[:, cols]).max()
        err = np.abs(got[:, cols] - ref[:, cols]).max()
        out[what] = float(err / peak) if peak > 0 else (0.0 if err == 0 else float("inf"))
    return out


def grid(kind: str) -> list[np.ndarray]:
    """The master's grids (time_points), a start at 0.25 and a last shorter step. The random
    tracks are smooth (no edges to hit) and cost milliseconds an evaluation in pythonfmu: coarser
    grids, but long enough (5 to 10 s) that the run's peak is the track's amplitude: what is
    left between the two is numpy's own summation error of a few 1e-15 of that amplitude (the C
    sum is compensated, tests/test_native_sources.py)."""
    if kind in ("iso8608", "rail"):
        return [source_times(0.0, 10.0, 0.05), source_times(0.25, 5.0, 0.01)]
    return [source_times(0.0, 2.0, 1e-3), source_times(0.25, 3.0, 0.01), source_times(0.0, 1.0, 0.3)]


@pytest.mark.parametrize("version", (2, 3))
@pytest.mark.parametrize("kind", list(SOURCES))
def test_native_source_equals_pythonfmu_source(fmu_dir, kind, version):
    spec = SOURCES[kind]
    py_path = str(fmu_dir / f"{spec.model_name}.fmu")
    nat_path = str(fmu_dir / fmu_file(f"source_{kind}", version))
    for i, values in enumerate(PARAMETER_SETS[kind]):
        for times in grid(kind):
            py, nat = Src(py_path, "py"), Src(nat_path, "native")
            try:
                a = py.run(values, times)
                b = nat.run(values, times)
                assert not nat.errors() and not py.logs.log.problems()
            finally:
                py.close()
                nat.close()
            err = peak_errors(b, a)
            assert max(err.values()) <= rtol_source(kind), (kind, i, err)


@pytest.mark.parametrize("version", (2, 3))
def test_native_sources_validate_and_carry_the_table(fmu_dir, version):
    for kind, spec in SOURCES.items():
        path = str(fmu_dir / fmu_file(f"source_{kind}", version))
        assert validate_fmu(path) == []
        md = read_model_description(path)
        types = {"Float64": "Real", "Int32": "Integer"}
        got = [(v.name, v.causality, types.get(v.type, v.type)) for v in md.modelVariables
               if v.name != "time"]
        assert got == [(v.name, v.causality, v.type) for v in spec.variables]
        starts = {v.name: v.start for v in md.modelVariables}
        for p in spec.parameters:   # start values are the table's (Strings included)
            assert str(starts[p.name]).lower() == str(p.start).lower() or \
                float(starts[p.name]) == float(p.start), p.name


@pytest.mark.parametrize("version", (2, 3))
def test_refusals_logged_and_recoverable(fmu_dir, version):
    src = Src(str(fmu_dir / fmu_file("source_iso8608", version)))
    try:
        if version == 2:
            src.fmu.setupExperiment(startTime=0.0)
            src.fmu.enterInitializationMode()
        else:
            src.fmu.enterInitializationMode(startTime=0.0)
        src.set({"road_class": "Q"})
        with pytest.raises(FMICallException) as e:
            src.fmu.exitInitializationMode()
        assert e.value.status == ERROR
        assert any("parameter road_class = 'Q' breaks the rule: road_class is one of A, B" in m
                   for m in src.errors()), src.errors()
        src.set({"road_class": "D"})      # fixed, but still in initialization mode: allowed
        src.fmu.exitInitializationMode()
        with pytest.raises(FMICallException):   # fixed: refused after initialization
            src.set({"seed": 3})
        assert any("seed is fixed" in m for m in src.errors())
        src.fmu.doStep(0.0, 0.01)
        lib = SOURCES["iso8608"].build({"road_class": "D"})
        y = src.y()
        assert np.allclose(y, np.concatenate([lib.h(0.01), lib.dh(0.01)]), rtol=0, atol=1e-15)
        with pytest.raises(FMICallException):   # a step size <= 0
            src.fmu.doStep(0.01, 0.0)
        assert np.array_equal(src.y(), y)       # nothing moved
        get, put = ("getFMUstate", "setFMUstate") if version == 2 else ("getFMUState", "setFMUState")
        state = getattr(src.fmu, get)()
        src.fmu.doStep(0.01, 0.01)
        getattr(src.fmu, put)(state)
        assert np.array_equal(src.y(), y)
    finally:
        src.close()


def _mm_table(tmp_path) -> str:
    """The shipped example track written in mm (its heights 1000 times too high)."""
    from plate3dof.profiles import example_csv_path, read_table

    d = read_table(example_csv_path())
    path = tmp_path / "track_mm.csv"
    path.write_text("distance,left,right\n" + "\n".join(f"{x},{l * 1e3!r},{r * 1e3!r}" for x, l, r in d.tolist()))
    return str(path)


@pytest.mark.parametrize("version", (2, 3))
def test_implausible_inputs_refused_at_exit_initialization(fmu_dir, tmp_path, version):
    """Issue 34: a CSV in mm gave 1.41 m heights, v = 1e6 m/s ran. Now fmi2Error at
    exitInitializationMode, the reason logged in the library's words (parameter, value, rule)."""
    cases = [("iso8608", {"v": 1e6}, "parameter v = 1000000.0 breaks the rule: v <= 170 m/s"),
             ("csv", {"file": _mm_table(tmp_path)}, "parameter file = 'left = 2.522 at distance 0.0' "
              "breaks the rule: |left| <= 0.2 m"),
             ("harmonic", {"amplitude_left": 5.0}, "parameter amplitude_left = 5.0 breaks the rule"),
             ("obstacles", {"obstacles": "step(x=1, height=30)"}, "parameter height = 30.0 breaks"),
             ("heaviside", {"amplitude": 1.0}, "parameter amplitude = 1.0 breaks the rule: "
              "|amplitude mask1| <= 0.2 m")]
    for kind, values, words in cases:
        with pytest.raises(ParameterError) as py:
            SOURCES[kind].build(values)
        src = Src(str(fmu_dir / fmu_file(f"source_{kind}", version)), name=f"{kind}{version}")
        try:
            with pytest.raises(FMICallException) as e:
                src.init(values, 0.0)
            assert e.value.status == ERROR
            assert any(words in m and str(py.value) in m for m in src.errors()), (kind, src.errors())
            assert np.isnan(src.y()).all()     # no output from a refused profile
        finally:
            src.close()


@pytest.mark.parametrize("version", (2, 3))
def test_short_table_flagged_with_the_library_words(fmu_dir, tmp_path, version):
    """A 10 m table driven for 50 m: a warning at initialization (the run goes on), the text of
    validity.track_length_flags; the first support leaves the table at (10 - lx1) / v."""
    from plate3dof.profiles import example_csv_path, read_table
    from plate3dof.validity import track_length_flags

    d = read_table(example_csv_path())
    path = tmp_path / "short.csv"
    path.write_text("\n".join(f"{x!r},{l!r},{r!r}" for x, l, r in d[d[:, 0] <= 10.0].tolist()))
    values = {"file": str(path), "v": 10.0}
    flags = track_length_flags(SOURCES["csv"].build(values), 0.0, 5.0)
    lx1 = SOURCES["csv"].defaults()["lx1"]
    assert len(flags) == 1 and f"from t = {(10.0 - lx1) / 10.0:.4g} s on" in flags[0].message
    src = Src(str(fmu_dir / fmu_file("source_csv", version)), name=f"short{version}")
    try:
        if version == 2:
            src.fmu.setupExperiment(startTime=0.0, stopTime=5.0)
            src.fmu.enterInitializationMode()
        else:
            src.fmu.enterInitializationMode(startTime=0.0, stopTime=5.0)
        src.set(values)
        src.fmu.exitInitializationMode()
        src.fmu.doStep(0.0, 0.01)
        got = [m for m in src.logs.warnings() if "track_length" in m]
        assert got == [f"results outside the model's validity: {flags[0]}"], src.logs.warnings()
        assert not src.errors()
    finally:
        src.close()


def test_long_obstacle_list_and_bad_text(fmu_dir):
    """A String parameter at the glue's limit: 4095 bytes held, longer refused with the reason."""
    src = Src(str(fmu_dir / fmu_file("source_obstacles", 2)))
    try:
        src.fmu.setupExperiment(startTime=0.0)
        src.fmu.enterInitializationMode()
        with pytest.raises(FMICallException):
            src.set({"obstacles": "step(x=1, height=0.01); " * 200})
        assert any("at most 4095" in m for m in src.errors())
        src.set({"obstacles": "step(x=1, height=0.01, side=up)"})
        with pytest.raises(FMICallException):
            src.fmu.exitInitializationMode()
        assert any("side is one of left, right, both" in m for m in src.errors())
    finally:
        src.close()


# --- the native SSP packages ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def ssps(fmu_dir, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ssp_native")
    build_ssps(fmu_dir, out)
    return out


def _needed(elf: bytes) -> list[str]:
    """DT_NEEDED entries of an ELF shared library (readelf -d, parsed)."""
    import tempfile
    with tempfile.NamedTemporaryFile(suffix=".so") as f:
        f.write(elf)
        f.flush()
        out = subprocess.run(["readelf", "-d", f.name], capture_output=True, text=True, check=True).stdout
    return [line.split("[")[1].split("]")[0] for line in out.splitlines() if "(NEEDED)" in line]


def test_native_packages_are_python_free(ssps):
    allowed = {"libc.so.6", "libm.so.6"}
    for pkg in packages((NATIVE,)):
        with zipfile.ZipFile(ssps / pkg.file_name) as zf:
            fmus = [n for n in zf.namelist() if n.endswith(".fmu")]
            assert fmus
            for name in fmus:
                import io
                with zipfile.ZipFile(io.BytesIO(zf.read(name))) as fmu:
                    names = fmu.namelist()
                    assert not [n for n in names if n.endswith((".py", ".pyc", ".pyd"))], name
                    md = fmu.read("modelDescription.xml").decode()
                    assert 'needsExecutionTool="false"' in md
                    sos = [n for n in names if n.endswith(".so")]
                    assert sos, name
                    for so in sos:
                        data = fmu.read(so)
                        assert b"libpython" not in data and b"Py_Initialize" not in data
                        assert set(_needed(data)) <= allowed, (name, so, _needed(data))


def _deviation(a, b, cols) -> float:
    return max(float(np.abs(a[c] - b[c]).max() / max(np.abs(b[c]).max(), 1e-300)) for c in cols)


PLATE_OUT = [f"plate.{c}" for c in ("w", "phi_x", "phi_y", "dw", "dphi_x", "dphi_y", "ddw",
                                    "w1", "w4", "Q1", "Q2", "Q3", "Q4", "unload1", "unload3")]
SRC_OUT = [f"source.{n}" for n in OUTS]
# Runs cut short to keep the suite's time (the pythonfmu side costs milliseconds a step): the
# paper's Heaviside responses to 0.5 s (3 to 5 periods of every mode), the wagon to 1.2 s (the
# wedge drop of wheel 1 at 5 km/h is at 1.08 s). Full length (2 s each) measured once here: the
# 72 paper variants within 5.5e-13, the 5 wagon variants within 1.3e-14 (docs/native_sources.md).
PAPER_STOP, WAGON_STOP = 0.5, 1.2


@pytest.mark.parametrize("package", ["paper_matrix", "railway_wagon"])
def test_every_native_variant_equals_the_pythonfmu_variant(ssps, package):
    stop = WAGON_STOP if package == "railway_wagon" else PAPER_STOP
    worst = 0.0
    with SSPRunner(ssps / f"{package}.ssp") as rp, SSPRunner(ssps / f"{package}_native.ssp") as rn:
        variants = list_variants(rp.ssp)
        assert variants == list_variants(rn.ssp)
        for v in variants:
            a = rp.run(v, outputs=PLATE_OUT + SRC_OUT, stop_time=stop)
            b = rn.run(v, outputs=PLATE_OUT + SRC_OUT, stop_time=stop)
            assert np.array_equal(a["time"], b["time"])
            d = _deviation(b, a, PLATE_OUT + SRC_OUT)
            assert d <= RTOL_SSP, (v, d)
            worst = max(worst, d)
    print(f"{package}: {len(variants)} variants, worst deviation {worst:.2e}")


LIBCOSIM_VARIANTS = [("paper_matrix", v) for v in ("M0_E3_damped", "M1_E0_undamped", "M2_E1_damped",
                                                    "M3_E4_undamped", "M4_E2_damped", "M5_E5_undamped")] + \
    [("railway_wagon", r) for r in ("wedge_5kmh", "fra4_80kmh", "fra4_120kmh", "german_low_80kmh",
                                     "german_low_120kmh")]


@pytest.mark.parametrize("package,variant", LIBCOSIM_VARIANTS)
def test_native_variant_in_libcosim_equals_pythonfmu_variant(ssps, package, variant):
    """libcosim (C++) runs both packages (each in a child process: the pythonfmu one needs it);
    a sample of the paper matrix (every mass case, every excitation, both dampings) and every
    wagon run. Sources' and plate's outputs agree to 1e-12."""
    stop = WAGON_STOP if package == "railway_wagon" else PAPER_STOP
    a = run_ssp_libcosim(ssps / f"{package}.ssp", variant, outputs=PLATE_OUT + SRC_OUT, stop_time=stop)
    b = run_ssp_libcosim(ssps / f"{package}_native.ssp", variant, outputs=PLATE_OUT + SRC_OUT,
                         stop_time=stop)
    assert np.array_equal(a["time"], b["time"]) and len(a) > 100
    assert _deviation(b, a, PLATE_OUT + SRC_OUT) <= RTOL_SSP


_REPEAT = r'''
import gc, json, sys
import numpy as np
from pathlib import Path
from plate3dof.cosim.ssp import _run_libcosim_here

def rss_kb():
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) for l in f if l.startswith("VmRSS:"))

ssp, n = Path(sys.argv[1]), int(sys.argv[2])
variants = ["wedge_5kmh", "german_low_120kmh"]
first, rss, same = {}, [], True
for i in range(n):
    v = variants[i % 2]
    res, ex = _run_libcosim_here(ssp, v, ["plate.Q1", "plate.w", "source.h1"], 1.0, None)
    del ex
    gc.collect()
    if v in first:
        same = same and bool(np.array_equal(first[v], res))
    else:
        first[v] = res
    rss.append(rss_kb())
print(json.dumps({"rss": rss, "same": same, "peak_Q1": float(np.abs(first[variants[0]]["plate.Q1"]).max())}))
'''


def test_native_wagon_package_20_executions_in_one_process(ssps):
    """20 libcosim executions of railway_wagon_native.ssp created and destroyed in one process
    (alternating two variants, 1 s each): identical numbers, no crash at teardown or at exit
    (return code 0 after normal interpreter shutdown), resident memory flat after warm-up."""
    proc = subprocess.run([sys.executable, "-c", _REPEAT, str(ssps / "railway_wagon_native.ssp"), "20"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert res["same"] and res["peak_Q1"] > 1e4
    rss = res["rss"]
    assert rss[-1] - rss[4] < 4096, rss      # < 4 MB growth over executions 5..20


def test_fmu_state_carries_the_parameters_into_another_instance(fmu_dir):
    """A serialized state of an instance on seed 1 set into one on seed 2: the profile follows
    the restored parameters (it is rebuilt, being no part of the state), the outputs are A's."""
    path = str(fmu_dir / fmu_file("source_rail", 2))
    a, b = Src(path, "a"), Src(path, "b")
    try:
        a.init({"seed": 1, "spectrum": "FRA2", "n_harmonics": 300}, 0.0)
        b.init({"seed": 2, "n_harmonics": 50}, 0.0)
        a.fmu.doStep(0.0, 0.5)
        blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        ya = a.y()
        b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
        assert np.array_equal(b.y(), ya)
        a.fmu.doStep(0.5, 0.25)
        b.fmu.doStep(0.5, 0.25)
        assert np.array_equal(b.y(), a.y())
        lib = SOURCES["rail"].build({"seed": 1, "spectrum": "FRA2", "n_harmonics": 300})
        assert np.allclose(a.y(), np.concatenate([lib.h(0.75), lib.dh(0.75)]), rtol=0,
                           atol=1e-14 * np.abs(lib.h(np.linspace(0, 10, 200))).max())
    finally:
        a.close()
        b.close()
