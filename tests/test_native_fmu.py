"""The native plate FMUs (Plate3dofNative2.fmu, Plate3dofNative3.fmu; C, no Python inside) in
fmpy: modelDescription validity, the FMI state machine and every error path (status, logged
reason, state untouched, recovery), FMU state, many instances, exact directional and adjoint
derivatives, model exchange against the library.

References are independent of the C code: the library's matrices (PlateModel, OutputMap), its
exact stepper (simulate_exact), solve_ivp (simulate_ivp), finite differences of the FMU's own
outputs, and undisturbed runs of the same FMU. The exactness of co-simulation over the paper's
72 runs is in tests/test_native_core.py and tests/test_native_fmu_exact.py, not repeated here."""
from __future__ import annotations

import ctypes
import math
import zipfile
from xml.etree import ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3LogMessageCallback
from fmpy.validation import validate_fmu

from plate3dof import lab_plate
from native_support import FMULogs
from support.tools import require_tool
from plate3dof.model import PlateModel
from plate3dof.outputs import OUTPUT_NAMES, OutputMap
from plate3dof.scenarios import excitation_case
from plate3dof.simulate import simulate_exact, simulate_ivp, time_grid
from plate3dof.variables import INPUT_NAMES

ERROR = 3
DT = 1e-3
STATES = OUTPUT_NAMES[:6]
DERIVATIVES = OUTPUT_NAMES[3:9]
P5 = lab_plate("M5")   # general mass asymmetry, damped
EX = excitation_case("E3", amplitude=0.01)
T = time_grid(0.05, DT)


@lru_cache(maxsize=None)
def _unzipped(path: str):
    return extract(path), read_model_description(path)


def fmu_path(fmu_dir: Path, version: int, model: str = "Plate3dofNative") -> str:
    return str(fmu_dir / f"{model}{version}.fmu")


class Native:
    """One instance of a native plate FMU (FMI 2 or 3, CS or ME) with its own message log."""

    def __init__(self, fmu_dir: Path, version: int = 2, kind: str = "cs", name: str = "plate",
                 model: str = "Plate3dofNative"):
        self.version, self.kind = version, kind
        self.dir, self.md = _unzipped(fmu_path(fmu_dir, version, model))
        ident = (self.md.coSimulation if kind == "cs" else self.md.modelExchange).modelIdentifier
        cls = {(2, "cs"): FMU2Slave, (2, "me"): FMU2Model, (3, "cs"): FMU3Slave,
               (3, "me"): FMU3Model}[version, kind]
        self.fmu = cls(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=ident,
                       instanceName=name)
        self.logs = FMULogs(self.fmu, version)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.vr = {n: v.valueReference for n, v in self.vars.items()}
        self.inputs = [self.vr[n] for n in INPUT_NAMES]
        self.outputs = [self.vr[n] for n in OUTPUT_NAMES]
        self.t = 0.0

    # -- messages and statuses --
    def errors(self) -> list[str]:
        return self.logs.errors()

    def raw(self, name: str, *args) -> int:
        """Call an FMI function of the binary directly (fmpy binds only its interface's)."""
        lib = ctypes.CDLL(self.fmu.dll._name)   # own function objects: fmpy's keep their types
        f = getattr(lib, f"fmi{self.version}{name}")
        f.restype = ctypes.c_int
        return f(ctypes.c_void_p(self.fmu.component), *args)

    def status(self, call, *args) -> int:
        """Call an fmpy method; the FMI status it returned (fmpy raises above Warning)."""
        try:
            call(*args)
        except FMICallException as e:
            return e.status
        return 0

    # -- values --
    def get(self, vrs):
        return self.fmu.getReal(vrs) if self.version == 2 else self.fmu.getFloat64(vrs)

    def set(self, vrs, values):
        values = [float(v) for v in values]
        return self.fmu.setReal(vrs, values) if self.version == 2 else self.fmu.setFloat64(vrs, values)

    def set_params(self, params: dict) -> None:
        for n, v in params.items():
            if self.vars[n].type == "Boolean":
                self.fmu.setBoolean([self.vr[n]], [bool(v)])
            else:
                self.set([self.vr[n]], [v])

    def set_inputs(self, h, dh) -> None:
        self.set(self.inputs, [*h, *dh])

    def y(self) -> np.ndarray:
        return np.array(self.get(self.outputs))

    # -- life cycle --
    def enter_init(self, t0: float = 0.0) -> None:
        if self.version == 2:
            self.fmu.setupExperiment(startTime=t0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=t0)
        self.t = t0

    def init(self, params: dict | None = None, h0=(0.0,) * 4, dh0=(0.0,) * 4) -> None:
        self.enter_init()
        self.set_params(params or {})
        self.set_inputs(h0, dh0)
        self.fmu.exitInitializationMode()

    def do_step(self, dt: float, t: float | None = None) -> None:
        self.fmu.doStep(self.t if t is None else t, dt)

    def step(self, dt: float) -> None:
        self.do_step(dt)
        self.t += dt

    def run(self, h, dh, dt: float = DT, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Inputs h[k], dh[k] at the k-th point; the outputs there (right-continuous)."""
        stop = len(h) if stop is None else stop
        out = np.empty((stop - start, len(OUTPUT_NAMES)))
        for k in range(start, stop):
            self.set_inputs(h[k], dh[k])
            out[k - start] = self.y()
            if k < len(h) - 1:
                self.step(dt)
        return out

    def reset(self) -> None:
        self.fmu.reset()
        self.t = 0.0

    def close(self) -> None:
        self.fmu.freeInstance()


def library(p, h, dh, dt=DT) -> np.ndarray:
    r = simulate_exact(p, h, dh, dt=dt)
    return np.column_stack([r[n] for n in OUTPUT_NAMES])


def undisturbed(fmu_dir, version, params, h, dh) -> np.ndarray:
    ref = Native(fmu_dir, version, name="reference")
    ref.init(params)
    y = ref.run(h, dh)
    ref.close()
    return y


VERSIONS = pytest.mark.parametrize("version", [2, 3])


# ---- the FMUs as files -------------------------------------------------------------------------

@VERSIONS
def test_fmpy_validate_clean(fmu_dir, version):
    assert validate_fmu(fmu_path(fmu_dir, version)) == []


@VERSIONS
def test_model_description_from_the_table(fmu_dir, version):
    _, md = _unzipped(fmu_path(fmu_dir, version))
    names = [v.name for v in md.modelVariables if v.causality != "independent"]
    from plate3dof.variables import PLATE_VARIABLES
    assert names == [v.name for v in PLATE_VARIABLES]
    assert md.coSimulation and md.modelExchange
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    with zipfile.ZipFile(fmu_path(fmu_dir, version)) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    for kind in ("CoSimulation", "ModelExchange"):   # fmpy does not read FMI 3's flag names
        caps = root.find(kind).attrib
        if version == 2:
            assert caps["providesDirectionalDerivative"] == "true"
        else:
            assert caps["providesDirectionalDerivatives"] == caps["providesAdjointDerivatives"] == "true"
        assert caps["canBeInstantiatedOnlyOncePerProcess"] == "false"
    # the four supports' contact indicators z1..z4 (lift-off, issue 19; FMI 3: EventIndicator)
    assert md.numberOfEventIndicators == 4
    if version == 3:
        with zipfile.ZipFile(fmu_path(fmu_dir, version)) as z:
            ms = ET.fromstring(z.read("modelDescription.xml")).find("ModelStructure")
        vr_of = {x.name: x.valueReference for x in md.modelVariables}
        assert [int(e.get("valueReference")) for e in ms.findall("EventIndicator")] == \
            [vr_of[f"z{j}"] for j in range(1, 5)]
    v = {x.name: x for x in md.modelVariables}
    # each derivative points at its state: der(w) = dw, der(dw) = ddw
    for s, d in zip(STATES, DERIVATIVES):
        assert v[d].derivative is v[s]
    assert [u.variable.name for u in md.derivatives] == list(DERIVATIVES)
    assert v["k1"].unit == "N/m" and v["dh1"].unit == "m/s" and v["ddw"].unit == "m/s2"
    # output dependencies: the union of CS (the jump rule: dw depends on h) and ME (states)
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert {"h1", "h2", "h3", "h4"} <= deps["dw"] and "dw" in deps["dw"]
    assert deps["w"] == {"w"}
    assert {"dh1", "w", "phi_y", "dphi_x"} <= deps["ddw"]
    with zipfile.ZipFile(fmu_path(fmu_dir, version)) as z:
        names = set(z.namelist())
    assert {"sources/config.h", "sources/model.c", "sources/plate_model.c", "sources/instance.c",
            f"sources/fmi{version}Functions.c"} <= names
    if version == 3:
        assert "sources/buildDescription.xml" in names


def test_build_is_deterministic(tmp_path, monkeypatch):
    """Two builds, the second compiled afresh in another folder (its own build/native-src and
    zig object cache, so nothing comes from the first): the same bytes."""
    from plate3dof.fmu_build.native import build_native
    a = build_native(tmp_path / "a", fmi_versions=(2,), platforms="host")["Plate3dofNative2"]
    monkeypatch.setenv("PLATE3DOF_BUILD", str(tmp_path / "build"))
    monkeypatch.setenv("ZIG_LOCAL_CACHE_DIR", str(tmp_path / "zig-local"))
    b = build_native(tmp_path / "b", fmi_versions=(2,), platforms="host")["Plate3dofNative2"]
    assert (tmp_path / "build" / "native-src").is_dir()
    assert a.read_bytes() == b.read_bytes()


def test_models_built_in_one_pool_equal_their_own_builds(tmp_path):
    """build_natives (several models' compiles in one pool, sharing one folder of the objects
    that need no config.h) gives each FMU the bytes of that model built alone; a source model
    (sources.c shared) and the plate (none shared) together."""
    from plate3dof.fmu_build.native import build_native, build_natives
    together = build_natives(tmp_path / "one", ("plate", "source_rail"), platforms="host")
    alone = {**build_native(tmp_path / "a", "plate", platforms="host"),
             **build_native(tmp_path / "b", "source_rail", platforms="host")}
    assert sorted(together) == sorted(alone) == ["Plate3dofNative2", "Plate3dofNative3",
                                                 "SourceRailNative2", "SourceRailNative3"]
    for ident, path in together.items():
        assert path.read_bytes() == alone[ident].read_bytes(), ident


# ---- co-simulation: a run, and FMI 2 against FMI 3 ----------------------------------------------

def test_cs_fmi2_equals_fmi3_and_library(fmu_dir):
    h, dh = EX.h(T), EX.dh(T)
    y = {}
    for version in (2, 3):
        s = Native(fmu_dir, version)
        s.init(P5.as_dict())
        y[version] = s.run(h, dh)
        s.close()
    assert np.array_equal(y[2], y[3])   # same C code, same bits
    ref = library(P5, h, dh)
    assert np.max(np.abs(y[2] - ref)) <= 1e-12 * np.max(np.abs(ref))


# ---- the state machine: illegal sequences ------------------------------------------------------

@VERSIONS
def test_illegal_calls_refused_logged_and_harmless(fmu_dir, version):
    s = Native(fmu_dir, version)
    out = s.outputs[:3]
    # before initialization: no step, no reads, no exit
    assert s.status(s.do_step, DT) == ERROR
    assert s.status(s.get, out) == ERROR
    assert s.status(s.fmu.exitInitializationMode) == ERROR
    assert any("not allowed in state instantiated" in m for m in s.errors())
    s.enter_init()
    assert s.status(s.do_step, DT) == ERROR   # not in initialization mode either
    s.fmu.exitInitializationMode()
    n = len(s.errors())
    # wrong variables, wrong types, wrong causality
    assert s.status(s.get, [9999]) == ERROR
    assert s.status(s.set, [s.vr["w"]], [1.0]) == ERROR            # an output
    assert s.status(s.set, [s.vr["Q0_1"]], [1.0]) == ERROR         # a calculated parameter
    assert s.status(s.fmu.getBoolean, [s.vr["w"]]) == ERROR        # a Real read as Boolean
    assert s.status(s.set, [s.vr["liftoff"]], [1.0]) == ERROR      # a Boolean set as Real
    assert s.status(s.fmu.setBoolean, [s.vr["start_on_inputs"]], [True]) == ERROR   # fixed
    assert s.raw("EnterContinuousTimeMode") == ERROR               # ME only
    assert s.status(s.fmu.exitInitializationMode) == ERROR         # twice
    errors = s.errors()[n:]
    assert len(errors) == 8
    for text in ("unknown value reference 9999", "w is not a parameter or an input",
                 "Q0_1 is not a parameter or an input", "w (value reference",
                 "is a Boolean, not a Real", "start_on_inputs is fixed", "only for model exchange",
                 "not allowed in state step mode"):
        assert any(text in m for m in errors), text
    # nothing was harmed: the run equals the library's
    h, dh = EX.h(T), EX.dh(T)
    y = s.run(h, dh)
    assert np.max(np.abs(y - library(lab_plate("M0"), h, dh))) <= 1e-12 * np.max(np.abs(y))
    s.fmu.terminate()
    assert s.status(s.do_step, DT) == ERROR   # terminated
    s.close()


def test_null_pointers_and_arrays_answer_error(fmu_dir):
    s = Native(fmu_dir, 2)
    dll = ctypes.CDLL(s.fmu.dll._name)   # own function objects: fmpy's keep their argtypes
    for f in ("fmi2DoStep",):
        fn = getattr(dll, f)
        fn.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        fn.restype = ctypes.c_int
        assert fn(None, 0.0, DT, 1) == ERROR
    get = dll.fmi2GetReal
    get.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
    get.restype = ctypes.c_int
    assert get(None, None, 3, None) == ERROR
    s.init()
    assert get(s.fmu.component, None, 3, None) == ERROR
    assert any("NULL array with 3 elements" in m for m in s.errors())
    assert get(s.fmu.component, None, 0, None) == 0   # nothing asked, nothing wrong
    s.close()


def test_me_state_machine(fmu_dir):
    s = Native(fmu_dir, 2, "me")
    s.init(P5.as_dict())
    assert s.raw("DoStep", ctypes.c_double(0.0), ctypes.c_double(DT), 1) == ERROR   # ME: no step
    assert any("cannot step" in m for m in s.errors())
    s.fmu.enterContinuousTimeMode()
    # tunable parameters change only in event mode
    assert s.status(s.set, [s.vr["k1"]], [3e4]) == ERROR
    assert any("only in event mode" in m for m in s.errors())
    s.fmu.enterEventMode()
    s.set([s.vr["k1"]], [3e4])
    dx = (ctypes.c_double * 5)()
    assert s.status(s.fmu.getDerivatives, dx, 5) == ERROR   # 5 of 6 states
    s.close()


# ---- error paths: status, logged reason, state untouched, recovery ------------------------------

@VERSIONS
@pytest.mark.parametrize("bad, text", [
    ({"m": 0.0}, ["m = 0.0", "m > 0"]),
    ({"k2": -1.0}, ["k2 = -1.0", "k2 >= 0"]),
    ({"Dxy": 3.0}, ["Dxy = 3.0", "Jx*Jy > Dxy^2"]),
    ({"xA": math.nan}, ["xA", "nan", "finite"]),
])
def test_invalid_parameter_refused_at_exit_initialization(fmu_dir, version, bad, text):
    h, dh = EX.h(T), EX.dh(T)
    ref = undisturbed(fmu_dir, version, P5.as_dict(), h, dh)
    s = Native(fmu_dir, version)
    s.enter_init()
    s.set_params({**P5.as_dict(), **bad})
    assert s.status(s.fmu.exitInitializationMode) == ERROR
    msg = s.errors()[-1]
    assert all(t in msg for t in text), msg
    assert np.isnan(s.get([s.vr["Q0_1"]])[0]) and np.isnan(s.get([s.vr["w"]])[0])
    # fixed in initialization mode: starts and runs as if nothing happened
    s.set_params({**P5.as_dict(), "xA": 0.0})
    s.fmu.exitInitializationMode()
    assert np.array_equal(s.run(h, dh), ref)
    s.close()


@VERSIONS
def test_invalid_tunable_parameter_refused_at_do_step(fmu_dir, version):
    h, dh = EX.h(T), EX.dh(T)
    ref = undisturbed(fmu_dir, version, P5.as_dict(), h, dh)
    s = Native(fmu_dir, version)
    s.init(P5.as_dict())
    y1 = s.run(h, dh, stop=20)
    s.set([s.vr["Jx"]], [-1.0])
    assert s.status(s.do_step, DT) == ERROR
    assert "parameter Jx = -1.0 breaks the rule: Jx > 0" in s.errors()[-1]
    assert s.status(s.do_step, DT) == ERROR   # every step until fixed
    s.set([s.vr["Jx"]], [P5.Jx])
    y2 = s.run(h, dh, start=20)
    assert np.array_equal(np.vstack([y1, y2]), ref)
    s.close()


@VERSIONS
@pytest.mark.parametrize("what", ["nan_input", "inf_input", "dt_zero", "dt_negative", "dt_nan"])
def test_bad_input_or_step_refused_state_untouched(fmu_dir, version, what):
    h, dh = EX.h(T), EX.dh(T)
    ref = undisturbed(fmu_dir, version, P5.as_dict(), h, dh)
    s = Native(fmu_dir, version)
    s.init(P5.as_dict())
    k = 20
    y1 = s.run(h, dh, stop=k)          # stops after the step from k-1, inputs of k not set yet
    s.set_inputs(h[k], dh[k])
    if what.endswith("input"):
        bad = math.nan if what == "nan_input" else -math.inf
        s.set([s.vr["dh3"]], [bad])
        assert s.status(s.do_step, DT) == ERROR
        assert f"input dh3 = {bad:.17g} breaks the rule: inputs must be finite" in s.errors()[-1]
    else:
        dt = {"dt_zero": 0.0, "dt_negative": -DT, "dt_nan": math.nan}[what]
        assert s.status(s.do_step, dt) == ERROR
        assert "step size > 0 and finite" in s.errors()[-1]
    y2 = s.run(h, dh, start=k)
    assert np.array_equal(np.vstack([y1, y2]), ref)
    s.close()


@VERSIONS
def test_usable_after_reset(fmu_dir, version):
    h, dh = EX.h(T), EX.dh(T)
    s = Native(fmu_dir, version)
    s.enter_init()
    s.set_params({"m": -1.0})
    assert s.status(s.fmu.exitInitializationMode) == ERROR
    s.reset()
    s.init(P5.as_dict())
    y = s.run(h, dh)
    ref = library(P5, h, dh)
    assert np.max(np.abs(y - ref)) <= 1e-12 * np.max(np.abs(ref))
    s.reset()     # reset restores the defaults (lab plate M0)
    s.init()
    assert np.array_equal(s.run(h, dh), undisturbed(fmu_dir, version, {}, h, dh))
    s.close()


# ---- FMU state ---------------------------------------------------------------------------------

@VERSIONS
def test_fmu_state_bit_identical(fmu_dir, version):
    h, dh = EX.h(T), EX.dh(T)
    s = Native(fmu_dir, version)
    s.init(P5.as_dict())
    s.run(h, dh, stop=10)
    t10 = s.t
    state = s.fmu.getFMUState()
    blob = s.fmu.serializeFMUState(state)
    ahead = s.run(h, dh, start=10)
    # restore into the same instance (after a parameter change that the state undoes)
    s.set([s.vr["k1"]], [9e4])
    s.fmu.setFMUState(state)
    s.t = t10
    assert np.array_equal(s.run(h, dh, start=10), ahead)
    s.fmu.freeFMUState(state)
    # deserialize into a fresh instance
    fresh = Native(fmu_dir, version, name="fresh")
    fresh.init()
    st2 = fresh.fmu.deserializeFMUState(blob)
    fresh.fmu.setFMUState(st2)
    fresh.t = t10
    assert np.array_equal(fresh.run(h, dh, start=10), ahead)
    assert fresh.get([fresh.vr["k1"]])[0] == P5.k1   # the parameters came with the state
    # a corrupt or foreign blob is refused
    with pytest.raises(FMICallException):
        fresh.fmu.deserializeFMUState(blob[:-8])
    bad = bytearray(blob)
    bad[0] ^= 0xFF
    with pytest.raises(FMICallException):
        fresh.fmu.deserializeFMUState(bytes(bad))
    assert any("expected" in m or "not an FMU state" in m for m in fresh.errors())
    s.close()
    fresh.close()


def test_hundred_instances_independent(fmu_dir):
    h, dh = EX.h(T), EX.dh(T)
    n = 100
    k1 = np.linspace(1.5e4, 3e4, n)
    plates = [P5.replace(k1=float(k)) for k in k1]
    inst = [Native(fmu_dir, 2, name=f"plate{i}") for i in range(n)]
    for s, p in zip(inst, plates):
        s.init(p.as_dict())
    ys = np.empty((n, len(T), len(OUTPUT_NAMES)))
    for k in range(len(T)):          # interleaved: every instance steps before the next point
        for i, s in enumerate(inst):
            s.set_inputs(h[k], dh[k])
            ys[i, k] = s.y()
            if k < len(T) - 1:
                s.step(DT)
    for i in (0, 37, 99):
        ref = library(plates[i], h, dh)
        assert np.max(np.abs(ys[i] - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert len({ys[i, -1, 0] for i in range(n)}) == n   # each its own plate
    for s in inst:
        s.close()


# ---- directional and adjoint derivatives -------------------------------------------------------

def _jacobian(s: Native, unknowns, knowns) -> np.ndarray:
    J = np.empty((len(unknowns), len(knowns)))
    for j, k in enumerate(knowns):
        J[:, j] = s.fmu.getDirectionalDerivative(unknowns, [k], [1.0])
    return J


@VERSIONS
def test_cs_directional_derivatives(fmu_dir, version):
    p = P5
    s = Native(fmu_dir, version)
    xA, yA = 0.1, -0.05
    s.init({**p.as_dict(), "xA": xA, "yA": yA})
    h, dh = EX.h(T), EX.dh(T)
    s.run(h, dh, stop=15)
    u0 = np.array([*h[15], *dh[15]]) + np.array([0.001, 0, -0.002, 0, 0.01, 0, 0, 0.02])
    s.set(s.inputs, u0)
    J = _jacobian(s, s.outputs, s.inputs)
    # library: a jump J of h moves the state by Br J (the jump rule), so dy/dh = C Br + Dh
    mdl = PlateModel(p)
    C, Dh, Dr, _ = OutputMap(mdl, xA, yA).matrices
    ref = np.hstack([C @ mdl.Br + Dh, Dr])
    assert np.allclose(J, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    # finite differences of the FMU's own outputs (the model is linear: central differences exact
    # up to rounding)
    y0 = s.y()
    fd = np.empty_like(J)
    for j in range(8):
        e = 1e-4 * np.eye(8)[j]
        s.set(s.inputs, u0 + e)
        yp = s.y()
        s.set(s.inputs, u0 - e)
        fd[:, j] = (yp - s.y()) / 2e-4
    s.set(s.inputs, u0)
    assert np.array_equal(s.y(), y0)
    assert np.allclose(J, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    if version == 3:   # adjoint = transpose
        seed = np.linspace(-1, 1, len(s.outputs))
        adj = s.fmu.getAdjointDerivative(s.outputs, s.inputs, list(seed), len(s.inputs))
        assert np.allclose(adj, J.T @ seed, rtol=1e-12, atol=1e-12 * np.abs(J).max())
    # a state is no known in co-simulation
    assert s.status(s.fmu.getDirectionalDerivative, [s.vr["ddw"]], [s.vr["w"]], [1.0]) == ERROR
    s.close()


@VERSIONS
def test_me_directional_derivatives(fmu_dir, version):
    p = P5
    s = Native(fmu_dir, version, "me")
    s.init(p.as_dict())
    mdl = PlateModel(p)
    C, Dh, Dr, _ = OutputMap(mdl).matrices
    states = [s.vr[n] for n in STATES]
    ders = [s.vr[n] for n in DERIVATIVES]
    knowns = states + s.inputs
    Jd = _jacobian(s, ders, knowns)
    assert np.allclose(Jd, np.hstack([mdl.A, mdl.Bh, mdl.Br]), rtol=1e-12,
                       atol=1e-12 * np.abs(mdl.A).max())
    Jy = _jacobian(s, s.outputs, knowns)
    ref = np.hstack([C, Dh, Dr])
    assert np.allclose(Jy, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    if version == 3:
        seed = np.linspace(-1, 1, len(ders))
        adj = s.fmu.getAdjointDerivative(ders, knowns, list(seed), len(knowns))
        assert np.allclose(adj, Jd.T @ seed, rtol=1e-12, atol=1e-12 * np.abs(Jd).max())
    s.close()


# ---- model exchange with CVode against solve_ivp -----------------------------------------------

AMP = np.array([0.01, 0.006, -0.004, 0.008])
PHASE = np.array([0.0, 0.7, 1.9, 2.6])
OMEGA = 2 * np.pi * np.array([3.0, 4.5, 6.0, 11.0])


def h_harmonic(t):
    return AMP * np.sin(OMEGA * np.asarray(t)[..., None] + PHASE)


def dh_harmonic(t):
    return AMP * OMEGA * np.cos(OMEGA * np.asarray(t)[..., None] + PHASE)


@VERSIONS
def test_me_cvode_agrees_with_solve_ivp(fmu_dir, version):
    """fmpy's CVode on the ME interface, the inputs h(t), dh(t) set at every right-hand-side
    evaluation (fmpy's simulate_fmu would hold them over its output interval: the FMU's
    event indicators stay constant with unilateral = false, so fmpy applies inputs only between
    solver steps)."""
    from fmpy.sundials import CVodeSolver

    p = P5
    s = Native(fmu_dir, version, "me")
    s.init(p.as_dict(), h0=h_harmonic(0.0), dh0=dh_harmonic(0.0))
    if version == 2:
        while s.fmu.newDiscreteStates()[0]:
            pass
    else:
        s.fmu.updateDiscreteStates()
    s.fmu.enterContinuousTimeMode()
    fmu = s.fmu

    def set_time(t):
        fmu.setTime(t)
        s.set_inputs(h_harmonic(t), dh_harmonic(t))

    get_dx = fmu.getDerivatives if version == 2 else fmu.getContinuousStateDerivatives
    solver = CVodeSolver(nx=6, nz=0, get_x=fmu.getContinuousStates, set_x=fmu.setContinuousStates,
                         get_dx=get_dx, get_z=lambda z, nz: None,
                         get_nominals=fmu.getNominalsOfContinuousStates, set_time=set_time,
                         input=None, startTime=0.0, relativeTolerance=1e-11, maxNumSteps=100000)
    t = time_grid(1.0, 0.01)
    y = np.empty((len(t), len(OUTPUT_NAMES)))
    set_time(0.0)
    y[0] = s.y()
    for k in range(1, len(t)):
        _, _, tk = solver.step(t[k - 1], t[k])   # the states at t[k] are set in the FMU
        assert tk == t[k]
        set_time(t[k])
        y[k] = s.y()
    ref = simulate_ivp(p, (h_harmonic, dh_harmonic), t, rtol=1e-12, atol=1e-15)
    ref = np.column_stack([ref[n] for n in OUTPUT_NAMES])
    rel = np.abs(y - ref).max(axis=0) / np.abs(ref).max(axis=0)
    assert rel.max() <= 1e-7, dict(zip(OUTPUT_NAMES, rel))
    del solver
    s.close()


# ---- the all-platform build and the copy FMU -----------------------------------------------------

ELF_MACHINE = {"x86_64": 62, "aarch64": 183}
MACHO_CPU = {"x86_64": 0x01000007, "aarch64": 0x0100000C}


def _binary_kind(data: bytes) -> tuple[str, str]:
    """(format, architecture) from the file's own header, read here independently of the build."""
    if data[:4] == b"\x7fELF":
        machine = int.from_bytes(data[18:20], "little")
        return "elf", {v: k for k, v in ELF_MACHINE.items()}[machine]
    if data[:2] == b"MZ":
        pe = int.from_bytes(data[0x3C:0x40], "little")
        assert data[pe:pe + 4] == b"PE\0\0"
        assert int.from_bytes(data[pe + 4:pe + 6], "little") == 0x8664
        return "pe", "x86_64"
    if data[:4] == b"\xcf\xfa\xed\xfe":   # MH_MAGIC_64, little-endian
        cpu = int.from_bytes(data[4:8], "little")
        return "macho", {v: k for k, v in MACHO_CPU.items()}[cpu]
    raise AssertionError(f"unknown binary format {data[:8]!r}")


def _fat_slices(data: bytes) -> dict[str, bytes]:
    assert data[:4] == b"\xca\xfe\xba\xbe"
    n = int.from_bytes(data[4:8], "big")
    out = {}
    for i in range(n):
        cpu, _, offset, size, align = (int.from_bytes(data[8 + 20 * i + 4 * k:12 + 20 * i + 4 * k], "big")
                                       for k in range(5))
        assert offset % (1 << align) == 0
        kind = _binary_kind(data[offset:offset + size])
        assert kind == ("macho", {v: k for k, v in MACHO_CPU.items()}[cpu])
        out[kind[1]] = data[offset:offset + size]
    return out


def _exports(path: Path) -> set[str]:
    """Exported FMI symbols, as llvm-objdump (LLVM's, independent of zig) lists them."""
    import re
    import subprocess
    text = subprocess.run(["llvm-objdump", "-p" if path.suffix == ".dll" else "-T", str(path)]
                          if path.suffix != ".dylib" else ["llvm-nm", "-g", "--defined-only", str(path)],
                          capture_output=True, text=True, check=True).stdout
    return set(re.findall(r"\b_?(fmi[23][A-Za-z0-9]+)\b", text))


def _header_functions(version: int) -> set[str]:
    import re
    from plate3dof.fmu_build.toolchain import fmi_headers_dir
    text = (fmi_headers_dir() / f"fmi{version}Functions.h").read_text()
    return set(re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+);", text))


def test_all_platforms_build(tmp_path):
    """The default build: every platform's binary in the folders FMI 2 and FMI 3 define, of the
    right format and architecture, exporting every function of the standard's header."""
    import shutil
    from plate3dof.fmu_build.native import build_native
    fmus = build_native(tmp_path, platforms="all")
    folders = {2: {"linux64": [("elf", "x86_64")], "aarch64-linux": [("elf", "aarch64")],
                   "win64": [("pe", "x86_64")], "darwin64": [("macho", "x86_64"), ("macho", "aarch64")]},
               3: {"x86_64-linux": [("elf", "x86_64")], "aarch64-linux": [("elf", "aarch64")],
                   "x86_64-windows": [("pe", "x86_64")], "x86_64-darwin": [("macho", "x86_64")],
                   "aarch64-darwin": [("macho", "aarch64")]}}
    have_tools = shutil.which("llvm-objdump") and shutil.which("llvm-nm")
    for version in (2, 3):
        path = fmus[f"Plate3dofNative{version}"]
        assert validate_fmu(str(path)) == []
        ident = f"Plate3dofNative{version}"
        with zipfile.ZipFile(path) as z:
            bins = {n.split("/")[1]: n for n in z.namelist() if n.startswith("binaries/")}
            assert set(bins) == set(folders[version])
            for folder, kinds in folders[version].items():
                name = bins[folder]
                assert name.rsplit("/", 1)[1].startswith(ident + ".")
                data = z.read(name)
                if data[:4] == b"\xca\xfe\xba\xbe":
                    got = sorted(("macho", a) for a in _fat_slices(data))
                else:
                    got = [_binary_kind(data)]
                assert got == sorted(kinds), folder
                if have_tools:
                    f = tmp_path / folder / name.rsplit("/", 1)[1]
                    f.parent.mkdir(exist_ok=True)
                    f.write_bytes(data)
                    assert _exports(f) >= _header_functions(version), folder


def test_copy_fmu(tmp_path):
    """The benchmark's copy FMU: the plate's variables, output i = input i mod 8, no physics."""
    from plate3dof.fmu_build.native import build_native
    build_native(tmp_path, model="copy", platforms="host")
    u = np.arange(1.0, 9.0)
    for version in (2, 3):
        assert validate_fmu(fmu_path(tmp_path, version, "Plate3dofCopy")) == []
        s = Native(tmp_path, version, name="copy", model="Plate3dofCopy")
        assert s.md.modelExchange is None
        s.init()
        for k in range(3):
            s.set_inputs(u[:4] + k, u[4:] + k)
            assert np.array_equal(s.y(), (u + k)[np.arange(len(OUTPUT_NAMES)) % 8])
            s.step(DT)
        s.close()


@pytest.mark.needs_tool("gcc")
@VERSIONS
def test_rebuild_from_shipped_sources(fmu_dir, tmp_path, version):
    """The files the FMU lists (FMI 2 SourceFiles, FMI 3 buildDescription.xml), compiled with
    the system compiler and nothing but the sources folder, give an FMU that runs as the library."""
    from plate3dof.fmu_build.toolchain import host_platform
    src = tmp_path / "src"
    with zipfile.ZipFile(fmu_path(fmu_dir, version)) as z:
        files = {n: z.read(n) for n in z.namelist()}
        md = ET.fromstring(files["modelDescription.xml"])
    for name, data in files.items():
        if name.startswith("sources/"):
            (src / name[len("sources/"):]).parent.mkdir(parents=True, exist_ok=True)
            (src / name[len("sources/"):]).write_bytes(data)
    if version == 2:
        listed = [f.get("name") for f in md.find("CoSimulation/SourceFiles")]
        assert listed == [f.get("name") for f in md.find("ModelExchange/SourceFiles")]
    else:
        bd = ET.fromstring(files["sources/buildDescription.xml"])
        listed = [f.get("name") for f in bd.iter("SourceFile")]
    cc = require_tool("gcc")
    out = tmp_path / "lib.so"
    import subprocess
    subprocess.run([cc, "-O2", "-std=c11", "-shared", "-fPIC", "-fvisibility=hidden", "-I.",
                    *listed, "-o", str(out), "-lm"], cwd=src, check=True, capture_output=True)
    folder = "linux64" if version == 2 else "x86_64-linux"
    assert host_platform() == "x86_64-linux"
    ident = f"Plate3dofNative{version}"
    files[f"binaries/{folder}/{ident}.so"] = out.read_bytes()
    rebuilt = tmp_path / "rebuilt"
    rebuilt.mkdir()
    with zipfile.ZipFile(rebuilt / f"{ident}.fmu", "w") as z:
        for name, data in files.items():
            z.writestr(name, data)
    s = Native(rebuilt, version)
    s.init(P5.as_dict())
    h, dh = EX.h(T), EX.dh(T)
    y = s.run(h, dh)
    ref = library(P5, h, dh)
    assert np.max(np.abs(y - ref)) <= 1e-12 * np.max(np.abs(ref))
    s.close()


def test_without_ziglang_host_only_with_the_system_compiler(tmp_path, monkeypatch):
    """No ziglang: the default build warns which platforms are missing and builds the host's
    with the system compiler; asking for another platform says what is missing."""
    from plate3dof.fmu_build import native, toolchain
    monkeypatch.setattr(toolchain, "have_zig", lambda: False)
    with pytest.warns(UserWarning, match="ziglang package is not installed.*aarch64-linux"):
        fmus = native.build_native(tmp_path, fmi_versions=(2,))
    with zipfile.ZipFile(fmus["Plate3dofNative2"]) as z:
        assert [n for n in z.namelist() if n.startswith("binaries/")] == \
            ["binaries/linux64/Plate3dofNative2.so"]
    s = Native(tmp_path, 2)
    s.init(P5.as_dict())
    h, dh = EX.h(T), EX.dh(T)
    ref = library(P5, h, dh)
    assert np.max(np.abs(s.run(h, dh) - ref)) <= 1e-12 * np.max(np.abs(ref))
    s.close()
    with pytest.raises(RuntimeError, match="aarch64-linux binary: the ziglang package is not installed"):
        native.build_native(tmp_path / "x", fmi_versions=(2,), platforms=["aarch64-linux"])
