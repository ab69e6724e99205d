"""Lift-off in the native plate FMUs (parameter unilateral, issue 19): co-simulation against
the library's exact unilateral stepper (plate3dof.simulate_exact(unilateral=True), itself held
to scipy's solve_ivp with event functions in tests/test_liftoff.py) on the issue's scenarios at
dt 1e-4, 1e-3, 1e-2: every output within 1e-12 of its peak, the logged event times within
1e-12 s; FMI 2 and 3 bit for bit; unilateral = true without lift-off bit for bit the linear
model; model exchange in a solver of this file (solve_ivp on the FMU's derivatives with its
event indicators as event functions, an event iteration at each zero) within 1e-7; FMU states
carry the contact set; the C host (both FMI versions) and its sanitizer build over the
scenarios; fmpy validate clean."""
from __future__ import annotations

import ctypes
import re
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave

from host_support import HostFmu, build_host, read_csv, run_host, sanitized_host, write_inputs
from native_support import FMULogs
from plate3dof import lab_plate, simulate_exact
from plate3dof.fmu_build.native import build_native
from plate3dof.outputs import OUTPUT_NAMES, peak_relative_errors
from plate3dof.liftoff import dipped_joint_rails
from plate3dof.variables import INPUT_NAMES
from plate3dof.vehicle_system import wagon_system
from plate3dof.vehicles import wagon
from support.cache import cached_build
from support.model_exchange import integrate_with_events

VERSIONS = (2, 3)
LEVER = 0.5   # angles count as the displacement 0.5 m away
DTS = (1e-4, 1e-3, 1e-2)
EXTRA = tuple(f"{n}{j}" for n in ("F", "n_liftoff", "t_flight") for j in range(1, 5))
CONTACTS = tuple(f"contact{j}" for j in range(1, 5))
EVENT = re.compile(r"contact event at t = (\S+) s: support (\d) (closes|opens)")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[int, Path]:
    out = tmp_path_factory.mktemp("native")
    built = cached_build("plate-host", lambda d: build_native(d, "plate", VERSIONS,
                                                              platforms="host"), fallback=out)
    return {v: built / f"Plate3dofNative{v}.fmu" for v in VERSIONS}


# ---- the scenarios ------------------------------------------------------------------------------
def drop(dt: float):
    """The lab plate M3 over a drop: support 1 goes 10 mm down at 0.1 s (Q0_1 / k_1 = 6.9 mm):
    it opens at once, flies, lands; the rebound opens support 3."""
    n = int(round(0.4 / dt))
    h = np.zeros((n + 1, 4))
    h[int(round(0.1 / dt)):, 0] = -0.010
    return lab_plate("M3"), h, np.zeros_like(h)


def release(dt: float):
    """M2 at rest on h = 0, the supports then held 20 mm lower from t0 (a pulling jump: no
    impulse): it falls, lands on all four, bounces, settles."""
    n = int(round(0.6 / dt))
    return lab_plate("M2"), np.full((n + 1, 4), -0.02), np.zeros((n + 1, 4))


def wagon_joint(dt: float):
    """The loaded wagon (plate3dof.vehicles.wagon) on its axle-box springs over a dipped joint of
    the left rail at 160 km/h, 50 mm deep over 1 m down and up (static deflections 33-58 mm: the
    plate alone has no stiff wheel-rail contact, so the joint must be deep for a spring to
    open): supports 1, then 2 lift off and land."""
    _, h, dh = dipped_joint_rails(wagon_system(), 160 / 3.6, depth=0.05, dt=dt)
    return wagon(), h, dh


SCENARIOS = {"drop": drop, "release": release, "wagon": wagon_joint}


@lru_cache(maxsize=None)
def library(name: str, dt: float):
    p, h, dh = SCENARIOS[name](dt)
    return simulate_exact(p, h, dh, dt, unilateral=True)


# ---- co-simulation through fmpy ---------------------------------------------------------------
@lru_cache(maxsize=None)
def _unzipped(path: str):
    return extract(path), read_model_description(path)


class Instance:
    """One native plate instance (FMI 2 or 3, CS or ME), logging on."""

    def __init__(self, fmu: Path, version: int, kind: str = "cs"):
        self.version, self.kind = version, kind
        unzip, md = _unzipped(str(fmu))
        ident = (md.coSimulation if kind == "cs" else md.modelExchange).modelIdentifier
        cls = {(2, "cs"): FMU2Slave, (2, "me"): FMU2Model, (3, "cs"): FMU3Slave,
               (3, "me"): FMU3Model}[version, kind]
        self.fmu = cls(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident, instanceName="u")
        self.logs = FMULogs(self.fmu, version)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.real_out = [self.vr[n] for n in (*OUTPUT_NAMES, *EXTRA)]
        self.bool_out = [self.vr[n] for n in CONTACTS]
        self.inputs = [self.vr[n] for n in INPUT_NAMES]

    def set_real(self, vrs, values):
        (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)(vrs, list(values))

    def get_real(self, vrs):
        return (self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)(vrs)

    def start(self, p, unilateral: bool = True, h0=None, dh0=None) -> None:
        f = self.fmu
        if self.version == 2:
            f.setupExperiment(startTime=0.0)
            f.enterInitializationMode()
        else:
            f.enterInitializationMode(startTime=0.0)
        values = p.as_dict()
        self.set_real([self.vr[n] for n in values], [float(v) for v in values.values()])
        f.setBoolean([self.vr["unilateral"]], [unilateral])
        if h0 is not None:
            self.set_inputs(h0, dh0)
        f.exitInitializationMode()

    def set_inputs(self, h, dh) -> None:
        self.set_real(self.inputs, [*map(float, h), *map(float, dh)])

    def outputs(self) -> np.ndarray:
        return np.array([*self.get_real(self.real_out),
                         *map(float, self.fmu.getBoolean(self.bool_out))])

    def events(self) -> list[tuple[float, int, bool]]:
        msgs = ([m for _, _, _, m in self.logs.log.messages] if self.version == 2
                else [m for _, m in self.logs.messages])
        out = []
        for m in msgs:
            g = EVENT.search(m)
            if g:
                out.append((float(g.group(1)), int(g.group(2)) - 1, g.group(3) == "closes"))
        return out

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


NAMES = (*OUTPUT_NAMES, *EXTRA, *CONTACTS)


def cs_run(fmu: Path, version: int, p, h, dh, dt, unilateral: bool = True):
    """Outputs (N, len(NAMES)) at the communication points and the logged events."""
    s = Instance(fmu, version)
    s.start(p, unilateral)
    y = np.empty((len(h), len(NAMES)))
    for k in range(len(h)):
        s.set_inputs(h[k], dh[k])
        y[k] = s.outputs()
        if k < len(h) - 1:
            s.fmu.doStep(k * dt, dt)
    ev = s.events()
    s.close()
    return y, ev


def reference(r) -> np.ndarray:
    return np.column_stack([r[n] for n in NAMES])


def family_errors(y, ref) -> dict[str, float]:
    """Errors relative to the peak of each quantity family (angles at LEVER, as the other FMU
    tests count them; the transmitted forces F_j with the family of Q_j, S_j)."""
    n = len(OUTPUT_NAMES)
    out = peak_relative_errors(y[:, :n], ref[:, :n], LEVER)
    F = [NAMES.index(f"F{j}") for j in range(1, 5)]
    Q = [NAMES.index(f"Q{j}") for j in range(1, 5)]
    out["F"] = float(np.abs(y[:, F] - ref[:, F]).max() / np.abs(ref[:, Q]).max())
    return out


def assert_like_library(y, events, r, what="", tol=1e-12, t_tol=1e-12):
    """Every output within tol of its family's peak, flight times within t_tol s, contacts and
    lift-off counts equal, the events in the library's order at its times to t_tol s."""
    ref = reference(r)
    errors = family_errors(y, ref)
    assert max(errors.values()) <= tol, (what, errors)
    for i, n in enumerate(NAMES):
        err = np.max(np.abs(y[:, i] - ref[:, i]))
        if n.startswith("t_flight"):
            assert err <= t_tol, (what, n, err)
        elif n.startswith(("contact", "n_liftoff")):
            assert err == 0, (what, n, err)
    lib = [(e.t, e.element, e.closing) for e in r.events]
    assert [e[1:] for e in events] == [e[1:] for e in lib], what
    assert max(abs(a[0] - b[0]) for a, b in zip(events, lib)) <= t_tol, what


@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("name", list(SCENARIOS))
def test_cs_equals_library_through_events(fmus, name, dt):
    p, h, dh = SCENARIOS[name](dt)
    r = library(name, dt)
    assert any(not e.closing for e in r.events) and any(e.closing for e in r.events)
    runs = {}
    for v in VERSIONS:
        runs[v] = cs_run(fmus[v], v, p, h, dh, dt)
        assert_like_library(*runs[v], r, f"{name} dt={dt} FMI {v}")
    assert np.array_equal(runs[2][0], runs[3][0]) and runs[2][1] == runs[3][1]


def test_events_inside_steps_do_not_depend_on_the_step(fmus):
    """The drop's events from the FMU at dt 1e-4 and 1e-2 agree to 1e-12 s: located inside
    doStep, not at communication points."""
    ev = {dt: cs_run(fmus[2], 2, *drop(dt), dt)[1] for dt in (1e-4, 1e-2)}
    assert [e[1:] for e in ev[1e-4]] == [e[1:] for e in ev[1e-2]]
    assert max(abs(a[0] - b[0]) for a, b in zip(ev[1e-4], ev[1e-2])) <= 1e-12


@pytest.mark.parametrize("version", VERSIONS)
def test_unilateral_without_lift_off_is_bit_identical_to_linear(fmus, version):
    """Pushing steps small enough that every Q_j stays positive (a pulling jump would lose its
    damper impulse under the unilateral law): unilateral = true gives the linear model's outputs
    bit for bit, and those are the library's linear ones to 1e-12 (its exact tests hold them)."""
    dt = 1e-3
    h = np.zeros((801, 4))
    h[0:, 0] += 0.001
    h[120:, 2] += 0.0015
    h[300:] += 0.0005
    dh = np.zeros_like(h)
    p = lab_plate("M3")
    y_lin, ev_lin = cs_run(fmus[version], version, p, h, dh, dt, unilateral=False)
    y_uni, ev_uni = cs_run(fmus[version], version, p, h, dh, dt, unilateral=True)
    Q = [NAMES.index(f"Q{j}") for j in range(1, 5)]
    assert np.all(y_lin[:, Q] > 0) and not ev_uni and not ev_lin
    assert np.array_equal(y_lin, y_uni)
    ref = simulate_exact(p, h, dh, dt)
    assert max(peak_relative_errors(y_lin[:, :len(OUTPUT_NAMES)], ref.y, LEVER).values()) <= 1e-12


@pytest.mark.parametrize("version", VERSIONS)
def test_linear_model_reports_contact_and_forces(fmus, version):
    """unilateral = false over a drop that would open support 1: the linear model's outputs
    (Q_1 < 0, liftoff flagged), every contact closed, F_j = Q_j, no lift-off counted."""
    p, h, dh = drop(1e-3)
    y, ev = cs_run(fmus[version], version, p, h, dh, 1e-3, unilateral=False)
    i = {n: k for k, n in enumerate(NAMES)}
    ref = simulate_exact(p, h, dh, 1e-3)
    assert max(peak_relative_errors(y[:, :len(OUTPUT_NAMES)], ref.y, LEVER).values()) <= 1e-12
    assert y[:, i["Q1"]].min() < 0 and not ev
    for j in range(1, 5):
        assert np.all(y[:, i[f"contact{j}"]] == 1) and np.all(y[:, i[f"n_liftoff{j}"]] == 0)
        assert np.array_equal(y[:, i[f"F{j}"]], y[:, i[f"Q{j}"]])


# ---- FMU states ---------------------------------------------------------------------------------
@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_state_carries_the_contact_set(fmus, version):
    """A state saved while support 1 flies: the run continued from it (set back in the same
    instance, and serialized into a fresh one) repeats the original bit for bit."""
    dt = 1e-3
    p, h, dh = drop(dt)
    k_save = 104   # support 1 open since 0.1 s
    assert library("drop", dt)["contact1"][k_save] == 0

    def run(inst, k0, k1):
        y = []
        for k in range(k0, k1):
            inst.set_inputs(h[k], dh[k])
            y.append(inst.outputs())
            inst.fmu.doStep(k * dt, dt)
        return np.array(y)

    a = Instance(fmus[version], version)
    a.start(p)
    run(a, 0, k_save)
    state = a.fmu.getFMUState()
    blob = a.fmu.serializeFMUState(state)
    y1 = run(a, k_save, 200)
    assert y1[0, NAMES.index("contact1")] == 0 and y1[-1, NAMES.index("contact1")] == 1
    a.fmu.setFMUState(state)
    assert np.array_equal(run(a, k_save, 200), y1)
    b = Instance(fmus[version], version)
    b.start(p)
    b.fmu.setFMUState(b.fmu.deserializeFMUState(blob))
    assert np.array_equal(run(b, k_save, 200), y1)
    a.close()
    b.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_forged_contact_state_refused(fmus, version):
    """The serialized states before and after support 1 opens differ in its contact flag: a
    state with that flag set to 2 (its checksum fixed up, so only model_check_data can tell) is
    refused with the reason; the instance goes on unchanged."""
    import struct

    dt = 1e-3
    p, h, dh = drop(dt)
    s = Instance(fmus[version], version)
    s.start(p)
    f = s.fmu
    for k in range(100):
        s.set_inputs(h[k], dh[k])
        f.doStep(k * dt, dt)
    st = f.getFMUState()
    before = bytes(f.serializeFMUState(st))
    s.set_inputs(h[100], dh[100])
    f.doStep(100 * dt, dt)       # support 1 opens at 0.1 s
    st2 = f.getFMUState()
    after = bytes(f.serializeFMUState(st2))
    # the 32-bit int closed[0] flips 1 -> 0: a 4-byte little-endian field
    cands = [i for i in range(0, len(before) - 4)
             if before[i:i + 4] == struct.pack("<i", 1) and after[i:i + 4] == struct.pack("<i", 0)]
    assert len(cands) == 1
    header = 4 + 4 + 8 + 4 + 4 + 64   # instance.h: tag, version, size, type, fmiVersion, token
    forged = bytearray(after)
    off = cands[0]
    forged[off:off + 4] = struct.pack("<i", 2)
    # format 3: the checksum covers the header (its checksum field as 0) and the body
    forged[header:header + 8] = bytes(8)
    forged[header:header + 8] = struct.pack("<Q", _fnv1a(bytes(forged)))
    n_before = len(s.logs.errors())
    with pytest.raises(Exception):
        f.deserializeFMUState(bytes(forged))
    msgs = s.logs.errors()[n_before:]
    assert any("contact state of support" in m and "holds 2" in m for m in msgs), msgs
    s.set_inputs(h[101], dh[101])
    f.doStep(101 * dt, dt)       # still usable
    s.close()


def _fnv1a(data: bytes) -> int:
    h = 14695981039346656037
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


# ---- model exchange in a solver of this file ------------------------------------------------------
def me_run(fmu: Path, version: int, p, segments, t_out, h0):
    """Integrate the ME FMU with solve_ivp (DOP853, rtol 1e-12) on piecewise constant inputs
    (segments: (t_start, h) in order, dh = 0), the FMU's event indicators as event functions:
    at each zero the state just past it is handed back, event mode, newDiscreteStates /
    updateDiscreteStates until done, continuous-time mode. Input changes are time events.
    Returns the outputs at t_out and the logged events."""
    s = Instance(fmu, version, "me")
    zero4 = np.zeros(4)
    s.start(p, True, h0, zero4)
    y_out = np.full((len(t_out), len(NAMES)), np.nan)
    ends = [seg[0] for seg in segments[1:]] + [t_out[-1]]
    plan = [(t_seg, t_end, lambda h=h: s.set_inputs(h, zero4))
            for (t_seg, h), t_end in zip(segments, ends)]

    def record(k, _x):
        y_out[k] = s.outputs()

    integrate_with_events(s.fmu, version, 6, 4, plan, t_out, record)
    ev = s.events()
    s.close()
    return y_out, ev


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", ["drop", "release"])
def test_me_with_event_indicators_like_library(fmus, name, version):
    """ME through the FMI API against the library's CS run at dt 1e-3 (the drop and the
    release are input steps that pull, which the CS jump rule passes without impulse, so the
    continuous model sees the same inputs): every output within 1e-7 of its peak, the events
    at the library's times to 1e-8 s."""
    dt = 1e-3
    p, h, dh = SCENARIOS[name](dt)
    t_out = dt * np.arange(len(h))
    change = [0] + [k for k in range(1, len(h)) if np.any(h[k] != h[k - 1])]
    segments = [(t_out[k], h[k]) for k in change]
    # the release starts at rest on h = 0 (start_on_inputs false) with h(t0) 20 mm lower: the
    # initial event iteration opens the supports at t0, as the CS jump at t0 does
    y, ev = me_run(fmus[version], version, p, segments, t_out, h[0])
    r = library(name, dt)
    assert_like_library(y, ev, r, f"ME {name} FMI {version}", tol=1e-7, t_tol=1e-8)


# ---- the C host, its sanitizer build, fmpy validate ----------------------------------------------
@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("host")


def host_case(fmu: HostFmu, work: Path, name: str, dt: float, tag: str):
    """The host's arguments for scenario `name` (every output, the contacts, the events logged)."""
    p, h, dh = SCENARIOS[name](dt)
    inputs = write_inputs(work / f"{tag}_{name}_{dt}.in", np.hstack([h, dh]))
    csv = work / f"{tag}_{name}_{dt}.csv"
    args = fmu.args(dt=dt, steps=len(h) - 1, params={**p.as_dict(), "unilateral": True},
                    inputs=INPUT_NAMES, outputs=(*OUTPUT_NAMES, *EXTRA), bool_outputs=CONTACTS,
                    input_file=inputs, csv=csv)
    return args, csv


def host_events(stderr: str):
    return [(float(g.group(1)), int(g.group(2)) - 1, g.group(3) == "closes")
            for g in map(EVENT.search, stderr.splitlines()) if g]


@pytest.mark.parametrize("version", VERSIONS)
def test_c_host_runs_the_scenarios_like_library(fmus, work, version):
    """plate3dof's C host (no fmpy, no Python in the loop), FMI 2 and FMI 3: the drop, the
    release and the wagon's dipped joint at dt 1e-3 equal the library to 1e-12, events too."""
    exe = build_host(work / "bin")
    fmu = HostFmu.read(fmus[version], work / f"unzipped{version}")
    for name in SCENARIOS:
        args, csv = host_case(fmu, work, name, 1e-3, f"host{version}")
        r = run_host(exe, args)
        assert r.returncode == 0, r.stderr[-3000:]
        _, y = read_csv(csv)
        assert_like_library(y[:, 1:], host_events(r.stderr), library(name, 1e-3), name)


@pytest.mark.needs_tool("gcc")
@pytest.mark.parametrize("version", VERSIONS)
def test_sanitizer_build_clean_over_the_scenarios(fmus, work, version):
    """The FMU's sources and the host built with gcc -fsanitize=address,undefined: every
    scenario at dt 1e-2 and 1e-3 and the host's state check (get/set/serialize bit for bit) with
    lift-off under way exit 0 without a sanitizer report, leak checking on, results equal to the
    library."""
    out = work / f"asan{version}"
    out.mkdir()
    fmu = HostFmu.read(fmus[version], work / f"unzipped{version}")
    lib, exe, env = sanitized_host(fmus[version], out, fmu.model_identifier)
    for name in SCENARIOS:
        for dt in (1e-2, 1e-3):
            args, csv = host_case(fmu, out, name, dt, "asan")
            args[args.index("--lib") + 1] = str(lib)
            runs = {}
            for extra in ([], ["--check", "state"]):
                r = runs[len(extra)] = run_host(exe, [*args, *extra], env=env)
                assert r.returncode == 0, (name, dt, extra, r.stderr[-4000:])
                for marker in ("AddressSanitizer", "LeakSanitizer", "runtime error:"):
                    assert marker not in r.stderr, (name, dt, extra, r.stderr[-4000:])
            _, y = read_csv(csv)
            assert_like_library(y[:, 1:], host_events(runs[0].stderr), library(name, dt), name)


@pytest.mark.parametrize("version", VERSIONS)
def test_fmpy_validate_clean(fmus, version):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmus[version])) == []


@pytest.mark.parametrize("version", VERSIONS)
def test_event_budget_refuses_the_step_and_keeps_the_instance(fmus, version):
    """The Zeno rule's budget: the undamped M5 released 20 mm above its supports bounces on
    (1352 events in 30 s); one 30 s step holds more than 1000, which the library refuses
    (ZenoError) and the FMU refuses with Error and the reason. The instance is as it was: run on
    in 10 ms steps for 1 s it is the library's run of that second (to 1e-12, events to 1e-12 s)."""
    from plate3dof.unilateral import ZenoError

    p = lab_plate("M5", damped=False)
    h = np.full((2, 4), -0.02)
    with pytest.raises(ZenoError):
        simulate_exact(p, h, np.zeros_like(h), 30.0, unilateral=True)
    s = Instance(fmus[version], version)
    s.start(p)
    s.set_inputs(h[0], np.zeros(4))
    n_before = len(s.logs.errors())
    with pytest.raises(Exception):
        s.fmu.doStep(0.0, 30.0)
    msgs = s.logs.errors()[n_before:]
    assert any("more than 1000 contact events" in m and "Zeno" in m for m in msgs), msgs
    dt = 1e-2
    h = np.full((101, 4), -0.02)
    dh = np.zeros_like(h)
    y = np.empty((len(h), len(NAMES)))
    for k in range(len(h)):
        s.set_inputs(h[k], dh[k])
        y[k] = s.outputs()
        if k < len(h) - 1:
            s.fmu.doStep(k * dt, dt)
    events = s.events()
    s.close()
    r = simulate_exact(p, h, dh, dt, unilateral=True)
    assert len(r.events) >= 8
    assert_like_library(y, events, r, "after the refused step")


@pytest.mark.parametrize("version", VERSIONS)
def test_me_directional_derivatives_of_an_open_contact_set(fmus, version):
    """Model exchange with support 1 open (M3, its rail 10 mm down from t0: the initial event
    iteration opens it): the directional derivatives of the accelerations (and of a kinematic
    output) with respect to every state and input equal central differences of the FMU's own
    outputs (the contact set stays while the state moves off the event: it switches only in
    event mode); the open support's input no longer acts (the linear model's would)."""
    p = lab_plate("M3")
    s = Instance(fmus[version], version, "me")
    h0 = np.array([-0.01, 0.0, 0.0, 0.0])
    s.start(p, True, h0, np.zeros(4))
    f = s.fmu
    (f.newDiscreteStates if version == 2 else f.updateDiscreteStates)()
    f.enterContinuousTimeMode()
    x0 = np.array([0.001, 0.002, -0.003, 0.05, -0.1, 0.2])   # a state of the flight
    x = np.zeros(6)
    ptr = x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def put(state):
        x[:] = state
        f.setContinuousStates(ptr, 6)

    put(x0)
    assert f.getBoolean([s.vr["contact1"]]) == [False]
    unknowns = ["ddw", "ddphi_x", "ddphi_y", "ddw1", "ddw3", "ddwA", "Q1", "dw2"]
    knowns = ["w", "phi_x", "phi_y", "dw", "dphi_x", "dphi_y", *INPUT_NAMES]
    uvr = [s.vr[n] for n in unknowns]
    dd = f.getDirectionalDerivative
    u0 = np.concatenate([h0, np.zeros(4)])
    for kn in knowns:
        J = np.array(dd(uvr, [s.vr[kn]], [1.0]))
        eps = 1e-6
        if kn in INPUT_NAMES:
            i = INPUT_NAMES.index(kn)
            up, dn = u0.copy(), u0.copy()
            up[i] += eps
            dn[i] -= eps
            s.set_inputs(up[:4], up[4:]); y_up = np.array(s.get_real(uvr))
            s.set_inputs(dn[:4], dn[4:]); y_dn = np.array(s.get_real(uvr))
            s.set_inputs(u0[:4], u0[4:])
        else:
            i = knowns.index(kn)
            e = np.zeros(6)
            e[i] = eps
            put(x0 + e); y_up = np.array(s.get_real(uvr))
            put(x0 - e); y_dn = np.array(s.get_real(uvr))
            put(x0)
        fd = (y_up - y_dn) / (2 * eps)
        scale = np.abs(fd).max() + 1.0
        assert np.all(np.abs(J - fd) <= 1e-6 * scale), (kn, dict(zip(unknowns, J - fd)))
    # support 1 open: ddw does not depend on h1 (the open support transmits nothing)
    assert dd([s.vr["ddw"]], [s.vr["h1"]], [1.0])[0] == 0.0
    assert dd([s.vr["ddw"]], [s.vr["h2"]], [1.0])[0] != 0.0
    s.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_fmpy_simulate_me_finds_every_contact_event(fmus, version):
    """A host of someone else: fmpy's simulate_fmu on the ME interface (CVode, rtol 1e-10, its own
    event handling) over the release (0.6 s, 12 events). CVode hands the state of a zero with
    Q_j = 0 exactly and reports that zero only once (a component exactly 0 at a restart stays
    inactive), so the event update decides there by the direction Q_j moves in: all 12 events,
    every output within 1e-6 of its family's peak (the strict sign alone missed the landing of
    supports 1 and 4 and ended 12 peaks off)."""
    import fmpy

    p = lab_plate("M2")
    start = {**p.as_dict(), "unilateral": True, **{f"h{j}": -0.02 for j in range(1, 5)}}
    logs = []
    r = fmpy.simulate_fmu(str(fmus[version]), fmi_type="ModelExchange", start_values=start,
                          stop_time=0.6, output_interval=1e-3, relative_tolerance=1e-10,
                          output=[*OUTPUT_NAMES, *EXTRA], record_events=False,
                          debug_logging=True, logger=lambda *a: logs.append(a[-1]))
    lib = library("release", 1e-3)
    assert np.allclose(r["time"], lib.t, rtol=0, atol=1e-12)
    y = np.column_stack([r[n] for n in OUTPUT_NAMES])
    assert max(peak_relative_errors(y, lib.y, LEVER).values()) <= 1e-6
    assert sum(b"contact event" in m for m in logs) == len(lib.events) == 12
    for j in range(1, 5):
        assert np.array_equal(r[f"n_liftoff{j}"], lib[f"n_liftoff{j}"])
        assert np.max(np.abs(r[f"t_flight{j}"] - lib[f"t_flight{j}"])) <= 1e-7
