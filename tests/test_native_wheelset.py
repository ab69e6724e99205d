"""The native wheelset FMU (fmu_src/native/wheelset, issue 18) against independent solutions.

The independent values: the closed form of the spec's equations (fmu_src/native/wheelset/
reference.py: two damped oscillators, cos/sin/exp per step, no matrix exponential), itself
checked here against solve_ivp on the spec's per-wheel force equations as the spec writes them;
the two equations of statics solved by numpy; finite differences for the directional
derivatives; CVode (fmpy) for model exchange.
"""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from support.fmu_instance import FMUInstance
from plate3dof.linear_system import FOHStepper, march
from plate3dof.params import ParameterError
from plate3dof.wheelset import WheelsetModel, WheelsetParams
from plate3dof.wheelset_variables import (WHEELSET_INPUTS, WHEELSET_ME_DEPENDS, WHEELSET_OUTPUTS,
                                          WHEELSET_VARIABLES, wagon_front_wheelset)

ROOT = Path(__file__).resolve().parents[1]
MODEL_DIR = ROOT / "fmu_src" / "native" / "wheelset"
ERROR = 3


def _reference_module():
    spec = importlib.util.spec_from_file_location("wheelset_reference", MODEL_DIR / "reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


REF = _reference_module()
P0 = wagon_front_wheelset()
# an asymmetric wheelset (y_L != y_R, other inertia and contact) so that no term hides behind
# a symmetric zero
P1 = dict(m_ws=1200.0, J_ws=610.0, e0=0.76, y_L=1.05, y_R=0.95, k_c=6e8, b_c=8e4, g=9.81,
          Q0_L=90e3, Q0_R=70e3)
STATES = ("z", "theta", "dz", "dtheta")
DERIVS = ("dz", "dtheta", "ddz", "ddtheta")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[int, str]:
    from plate3dof.fmu_build.native import build_native

    out = tmp_path_factory.mktemp("wheelset")
    built = build_native(out, model="wheelset", platforms="host")
    return {2: str(built["Plate3dofWheelset2"]), 3: str(built["Plate3dofWheelset3"])}


class Wheelset(FMUInstance):
    """One instance of the wheelset FMU (FMI 2 or 3, CS or ME) with its own message log."""

    def __init__(self, path: str, version: int, kind: str = "cs"):
        super().__init__(path, version, kind, instance_name="ws")
        self.inputs = [self.vr[n] for n in WHEELSET_INPUTS]
        self.outputs = [self.vr[n] for n in WHEELSET_OUTPUTS]
        self.t = 0.0

    def lost(self) -> bool:
        return bool(self.fmu.getBoolean([self.vr["contact_lost"]])[0])

    def enter_init(self, params: dict | None = None, start_on_inputs: bool = False) -> None:
        self.enter_initialization(params, start_on_inputs=start_on_inputs)

    def init(self, params: dict | None = None, u0=None, start_on_inputs: bool = False) -> None:
        self.enter_init(params, start_on_inputs)
        if u0 is not None:
            self.set(WHEELSET_INPUTS, u0)
        self.fmu.exitInitializationMode()
        if self.kind == "me":
            self.fmu.enterContinuousTimeMode()

    def step(self, dt: float) -> None:
        self.fmu.doStep(self.t, dt)
        self.t += dt

    def run(self, u: np.ndarray, dt: float, params: dict | None = None,
            start_on_inputs: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Rows of u set at t_k (row 0 in initialization), outputs read, then doStep: the
        host convention. Returns (outputs, contact_lost)."""
        self.init(params, u[0], start_on_inputs)
        ys, lost = [], []
        for k, row in enumerate(u):
            self.set(WHEELSET_INPUTS, row)
            ys.append(self.get(WHEELSET_OUTPUTS))
            lost.append(self.lost())
            if k < len(u) - 1:
                self.step(dt)
        return np.array(ys), np.array(lost)


    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def input_rows(u: dict[str, np.ndarray]) -> np.ndarray:
    return np.column_stack([u[n] for n in WHEELSET_INPUTS])


def peak_errors(y: np.ndarray, ref: dict[str, np.ndarray]) -> dict[str, float]:
    """max |error| / max |reference| per output (exact 0 demanded where the reference is 0)."""
    out = {}
    for i, n in enumerate(WHEELSET_OUTPUTS):
        peak = np.max(np.abs(ref[n]))
        err = np.max(np.abs(y[:, i] - ref[n]))
        out[n] = err / peak if peak > 0 else err
    return out


# ---- the independent solution itself ---------------------------------------------------------

def spec_rhs(p: dict, r, dr, Q):
    """The spec's equations as written: per-wheel Kelvin forces, the rail pushing up at +-e0,
    the springs pushing down at +y_L, -y_R; the moment of an upward force F at y is -y F."""
    m, J, e0, k, b = p["m_ws"], p["J_ws"], p["e0"], p["k_c"], p["b_c"]
    dQ = (Q[0] - p["Q0_L"], Q[1] - p["Q0_R"])

    def f(tau, s):
        z, th, dz, dth = s
        uL, uR, duL, duR = z - e0 * th, z + e0 * th, dz - e0 * dth, dz + e0 * dth
        nL = k * (r[0] + dr[0] * tau - uL) + b * (dr[0] - duL)
        nR = k * (r[1] + dr[1] * tau - uR) + b * (dr[1] - duR)
        zdd = (nL + nR - dQ[0] - dQ[1]) / m
        thdd = (-e0 * nL + e0 * nR + p["y_L"] * dQ[0] - p["y_R"] * dQ[1]) / J
        return [dz, dth, zdd, thdd]
    return f


def test_the_closed_form_solves_the_spec_equations():
    """reference.py's closed form (separated oscillators) against solve_ivp on the spec's
    coupled per-wheel equations, step by step with the damper impulses b_c J at the wheels:
    every state within 1e-9 of its peak over the reference scenario."""
    for p in (P0, P1):
        u = REF.scenario(p, dt=1e-3, steps=80)
        ref = REF.closed_form(p, u, 1e-3)
        s, r_end = np.zeros(4), np.zeros(2)
        got = []
        for i in range(len(u["r_L"])):
            r = np.array([u["r_L"][i], u["r_R"][i]])
            dr = np.array([u["dr_L"][i], u["dr_R"][i]])
            J = r - r_end          # impulse b_c J up at each wheel: virtual work as above
            s[2] += p["b_c"] * (J[0] + J[1]) / p["m_ws"]
            s[3] += p["e0"] * p["b_c"] * (J[1] - J[0]) / p["J_ws"]
            got.append(s.copy())
            sol = solve_ivp(spec_rhs(p, r, dr, (u["Q_L"][i], u["Q_R"][i])), (0, 1e-3), s,
                            method="DOP853", rtol=1e-13, atol=1e-18)
            s, r_end = sol.y[:, -1], r + dr * 1e-3
        got = np.array(got)
        for c, n in enumerate(STATES):
            assert np.max(np.abs(got[:, c] - ref[n])) <= 1e-9 * np.max(np.abs(ref[n])), n


def test_the_reference_csv_is_the_closed_form_of_today():
    """fmu_src/native/wheelset/wheelset_ref.csv is what reference.py computes now (not stale)."""
    assert REF.CSV.read_text() == REF.reference_text()


# ---- co-simulation ------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_cs_reference_csv_within_1e_12_of_the_peak(fmus, version):
    """The FMU's exact step on the reference scenario (ramps, a rail step, a sampled sine that
    misses the hold every step, spring-force steps and swings): every output within 1e-12 of
    its peak of the closed form, the contact flag where the closed form has it."""
    header, data = REF.read_reference()
    col = {n: i for i, n in enumerate(header)}
    u = data[:, [col[n] for n in WHEELSET_INPUTS]]
    ws = Wheelset(fmus[version], version)
    y, lost = ws.run(u, REF.DT)
    ref = {n: data[:, col[n]] for n in WHEELSET_OUTPUTS}
    errs = peak_errors(y, ref)
    assert max(errs.values()) <= 1e-12, errs
    assert np.array_equal(lost, data[:, col["contact_lost"]] == 1.0)
    assert lost.any() and not lost.all()   # the scenario does lose contact, and regain it


@pytest.mark.parametrize("dt", [2.5e-4, 4e-3])
def test_cs_asymmetric_wheelset_other_step_sizes(fmus, dt):
    """Another parameter set (y_L != y_R) at other step sizes: within 1e-12 of the peak."""
    steps = int(round(0.2 / dt))
    u = REF.scenario(P1, dt=dt, steps=steps)
    ref = REF.closed_form(P1, u, dt)
    ws = Wheelset(fmus[2], 2)
    y, _ = ws.run(input_rows(u), dt, params=P1)
    errs = peak_errors(y, ref)
    assert max(errs.values()) <= 1e-12, errs


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_fmi2_and_fmi3_give_the_same_bits(fmus, kind):
    u = input_rows(REF.scenario(P1, dt=1e-3, steps=60))
    if kind == "cs":
        y = [Wheelset(fmus[v], v).run(u, 1e-3, params=P1)[0] for v in (2, 3)]
        assert np.array_equal(y[0], y[1])
    else:
        xs = np.random.default_rng(1).normal(size=(20, 4)) * 1e-3
        out = {}
        for v in (2, 3):
            ws = Wheelset(fmus[v], v, "me")
            ws.init(P1, u[0])
            rows = []
            for k in range(20):
                ws.set_states(xs[k])
                ws.set(WHEELSET_INPUTS, u[k])
                rows.append(np.concatenate([ws.state_derivatives(), ws.get(WHEELSET_OUTPUTS)]))
            out[v] = np.array(rows)
        assert np.array_equal(out[2], out[3])


# ---- statics -----------------------------------------------------------------------------

@pytest.mark.parametrize("p", [P0, P1])
def test_static_wheel_loads_solve_the_two_equations(fmus, p):
    """N0_L, N0_R of the FMU = numpy's solution of N0_L + N0_R = Q0_L + Q0_R + m_ws g,
    e0 (N0_L - N0_R) = y_L Q0_L - y_R Q0_R; at rest (inputs Q = Q0, r = 0) every output stays
    at its static value: no motion, N = N0."""
    A = np.array([[1.0, 1.0], [p["e0"], -p["e0"]]])
    rhs = np.array([p["Q0_L"] + p["Q0_R"] + p["m_ws"] * p["g"],
                    p["y_L"] * p["Q0_L"] - p["y_R"] * p["Q0_R"]])
    N0 = np.linalg.solve(A, rhs)
    for v in (2, 3):
        ws = Wheelset(fmus[v], v)
        u = np.tile([p["Q0_L"], p["Q0_R"], 0, 0, 0, 0], (30, 1))
        y, lost = ws.run(u, 1e-3, params=p)
        assert np.allclose(ws.get(["N0_L", "N0_R"]), N0, rtol=1e-15, atol=0)
        i = {n: c for c, n in enumerate(WHEELSET_OUTPUTS)}
        assert np.allclose(y[:, i["N_L"]], N0[0], rtol=1e-15) and not lost.any()
        assert np.allclose(y[:, i["N_R"]], N0[1], rtol=1e-15)
        assert np.all(y[:, [i[n] for n in ("z", "theta", "h_L", "h_R", "dh_L")]] == 0)


def test_start_on_inputs_starts_at_rest_on_the_initial_inputs(fmus):
    """start_on_inputs: at rest in equilibrium on r, Q of t0, no jump: the wheels stand on the
    rail (u_L = r_L, u_R = r_R when Q = Q0: z = (r_L + r_R) / 2, theta = (r_R - r_L) / (2 e0)),
    and with other Q the wheel loads carry them (N_L + N_R = Q_L + Q_R + m_ws g, moments
    balanced), unchanged over the steps."""
    p = P1
    for Q in ((p["Q0_L"], p["Q0_R"]), (p["Q0_L"] + 3e4, p["Q0_R"] - 1e4)):
        u = np.tile([*Q, 2e-3, -1e-3, 0, 0], (40, 1))
        ws = Wheelset(fmus[2], 2)
        y, _ = ws.run(u, 1e-3, params=p, start_on_inputs=True)
        i = {n: c for c, n in enumerate(WHEELSET_OUTPUTS)}
        NL, NR = y[:, i["N_L"]], y[:, i["N_R"]]
        total = Q[0] + Q[1] + p["m_ws"] * p["g"]
        assert np.allclose(NL + NR, total, rtol=1e-13, atol=0)
        assert np.allclose(p["e0"] * (NL - NR), p["y_L"] * Q[0] - p["y_R"] * Q[1],
                           rtol=1e-9, atol=1e-9 * total)
        # at rest: each output within 1e-12 of its own scale (rail height 3 mm, times the
        # bounce frequency per time derivative; the total load for forces; 1 for unloading)
        w = math.sqrt(2 * p["k_c"] / p["m_ws"])
        scale = {"z": 3e-3, "theta": 3e-3, "h_L": 3e-3, "h_R": 3e-3, "dz": 3e-3 * w,
                 "dtheta": 3e-3 * w, "dh_L": 3e-3 * w, "dh_R": 3e-3 * w, "ddz": 3e-3 * w * w,
                 "ddtheta": 3e-3 * w * w, "N_L": total, "N_R": total, "unload_L": 1.0,
                 "unload_R": 1.0}
        for c, n in enumerate(WHEELSET_OUTPUTS):
            assert np.max(np.abs(y[:, c] - y[0, c])) <= 1e-12 * scale[n], n
            if n[0] == "d":
                assert np.max(np.abs(y[:, c])) <= 1e-12 * scale[n], n
        if Q == (p["Q0_L"], p["Q0_R"]):
            assert np.isclose(y[0, i["z"]], 0.5e-3, rtol=1e-13)
            assert np.isclose(y[0, i["theta"]], -3e-3 / (2 * p["e0"]), rtol=1e-13)


def test_start_on_inputs_rides_the_initial_ramp(fmus):
    """With rail rates at t0 the FMU starts riding the ramp r + dr t: no transient, so the
    wheelset moves exactly linearly (h = h0 + dh0 t, dh constant, no acceleration) and the
    wheel loads stay what the ramp needs."""
    p = P1
    t = np.arange(60) * 1e-3
    rL, rR, drL, drR = 1e-3, -2e-3, 0.02, 0.05
    u = np.column_stack([np.full_like(t, p["Q0_L"] + 1e4), np.full_like(t, p["Q0_R"]),
                         rL + drL * t, rR + drR * t, np.full_like(t, drL), np.full_like(t, drR)])
    ws = Wheelset(fmus[2], 2)
    y, _ = ws.run(u, 1e-3, params=p, start_on_inputs=True)
    i = {n: c for c, n in enumerate(WHEELSET_OUTPUTS)}
    for pos, vel in (("z", "dz"), ("theta", "dtheta"), ("h_L", "dh_L"), ("h_R", "dh_R")):
        assert np.allclose(y[:, i[pos]], y[0, i[pos]] + y[0, i[vel]] * t, rtol=0, atol=1e-14)
        assert np.allclose(y[:, i[vel]], y[0, i[vel]], rtol=1e-12, atol=0)
    # the wheels follow the rails' rates: du_L = dr_L, du_R = dr_R
    assert np.isclose(y[0, i["dz"]] - p["e0"] * y[0, i["dtheta"]], drL, rtol=1e-12)
    assert np.isclose(y[0, i["dz"]] + p["e0"] * y[0, i["dtheta"]], drR, rtol=1e-12)
    assert np.max(np.abs(y[:, [i["ddz"], i["ddtheta"]]])) <= 1e-9
    for n in ("N_L", "N_R"):
        assert np.allclose(y[:, i[n]], y[0, i[n]], rtol=1e-12, atol=0)


# ---- the library's wheelset (plate3dof.wheelset, plate3dof.linear_system) --------------------

def library_run(p: dict, u: np.ndarray, dt: float, start_on_inputs: bool = False) -> np.ndarray:
    """The library's exact FOH stepper on plate3dof.wheelset.WheelsetModel: outputs in the
    FMU's order, with the forces held (dQ = 0) as the FMU holds them."""
    model = WheelsetModel(WheelsetParams(**p))
    Q, r, dr = u[:, 0:2], u[:, 2:4], u[:, 4:6]
    uu = model.inputs(Q, r)
    du = model.input_rates(np.zeros_like(Q), dr)
    stepper = FOHStepper(model.system)
    if start_on_inputs:
        stepper.set_state(stepper.on_inputs(uu[0], du[0]))
    s = march(stepper, uu, du, dt)
    sd = np.array([model.system.derivative(s[k], uu[k], du[k]) for k in range(len(s))])
    o = model.outputs(s, r, dr)
    cols = dict(z=s[:, 0], theta=s[:, 1], dz=s[:, 2], dtheta=s[:, 3], ddz=sd[:, 2],
                ddtheta=sd[:, 3], h_L=o["h"][:, 0], h_R=o["h"][:, 1], dh_L=o["dh"][:, 0],
                dh_R=o["dh"][:, 1], N_L=o["N"][:, 0], N_R=o["N"][:, 1],
                unload_L=o["unload"][:, 0], unload_R=o["unload"][:, 1])
    return np.column_stack([cols[n] for n in WHEELSET_OUTPUTS]), o["lift_off"].any(axis=1)


@pytest.mark.parametrize("p", [P0, P1])
@pytest.mark.parametrize("start_on_inputs", [False, True])
def test_cs_equals_the_library_wheelset(fmus, p, start_on_inputs):
    """The FMU and the library's WheelsetModel under its exact stepper (the same method,
    another implementation: numpy and scipy's expm) on the reference scenario, from both
    initial states: every output within 1e-13 of its peak, the flag the library's lift_off."""
    u = input_rows(REF.scenario(p, dt=1e-3, steps=200))
    y_lib, lost_lib = library_run(p, u, 1e-3, start_on_inputs)
    y, lost = Wheelset(fmus[3], 3).run(u, 1e-3, params=p, start_on_inputs=start_on_inputs)
    errs = peak_errors(y, {n: y_lib[:, c] for c, n in enumerate(WHEELSET_OUTPUTS)})
    assert max(errs.values()) <= 1e-13, errs
    assert np.array_equal(lost, lost_lib)


# ---- model exchange --------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_me_through_fmpy_cvode_follows_the_closed_form(fmus, version):
    """Model exchange through fmpy's simulate_fmu (CVode, rtol 1e-12) on a spring-force step
    (no rail jump, so the continuous model and the closed form are the same problem): z, theta,
    h, N within 1e-6 of their peaks."""
    p = P0
    Q = (p["Q0_L"] + 2e4, p["Q0_R"] - 1e4)
    start = {"Q_L": Q[0], "Q_R": Q[1]}
    res = simulate_fmu(fmus[version], fmi_type="ModelExchange", stop_time=0.05,
                       output_interval=1e-4, relative_tolerance=1e-12, start_values=start,
                       output=["z", "theta", "h_L", "h_R", "N_L", "N_R"])
    n = len(res)
    u = dict(Q_L=np.full(n, Q[0]), Q_R=np.full(n, Q[1]), r_L=np.zeros(n), r_R=np.zeros(n),
             dr_L=np.zeros(n), dr_R=np.zeros(n))
    assert np.allclose(res["time"], np.arange(n) * 1e-4, atol=1e-12)
    ref = REF.closed_form(p, u, 1e-4)
    for name in ("z", "theta", "h_L", "h_R", "N_L", "N_R"):
        scale = np.max(np.abs(ref[name] - (ref[name][0] if name.startswith("N") else 0)))
        assert np.max(np.abs(res[name] - ref[name])) <= 1e-6 * scale, name


@pytest.mark.parametrize("version", [2, 3])
def test_me_derivatives_are_the_spec_equations(fmus, version):
    """At random states and inputs the state derivatives are the spec's right-hand side."""
    rng = np.random.default_rng(2)
    ws = Wheelset(fmus[version], version, "me")
    ws.init(P1)
    for _ in range(10):
        x = rng.normal(size=4) * [1e-3, 1e-3, 0.1, 0.1]
        u = [P1["Q0_L"] + rng.normal() * 1e4, P1["Q0_R"] + rng.normal() * 1e4,
             *rng.normal(size=2) * 1e-3, *rng.normal(size=2) * 0.1]
        ws.set_states(x)
        ws.set(WHEELSET_INPUTS, u)
        want = spec_rhs(P1, u[2:4], u[4:6], u[0:2])(0.0, x)
        got = ws.state_derivatives()
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


# ---- directional derivatives -------------------------------------------------------------------

def _md_dependencies(md) -> dict[str, set[str]]:
    return {u.variable.name: {d.name for d in (u.dependencies or [])} for u in md.outputs}


@pytest.mark.parametrize("version", [2, 3])
def test_cs_directional_derivatives_are_finite_differences(fmus, version):
    """CS: d output / d input (the jump rule included) against the change of the outputs when
    one input is changed at a communication point (exact for this affine model up to rounding),
    and the nonzero pattern = the modelDescription's dependencies."""
    u = input_rows(REF.scenario(P1, dt=1e-3, steps=30))
    ws = Wheelset(fmus[version], version)
    ws.run(u, 1e-3, params=P1)
    deps = _md_dependencies(ws.md)
    base = ws.get(WHEELSET_OUTPUTS)
    for j, name in enumerate(WHEELSET_INPUTS):
        d = 1e-3 if name.startswith("r") else 1e-2 if name.startswith("dr") else 1e3
        row = u[-1].copy()
        row[j] += d
        ws.set(WHEELSET_INPUTS, row)
        fd = (ws.get(WHEELSET_OUTPUTS) - base) / d
        ws.set(WHEELSET_INPUTS, u[-1])
        seed = np.zeros(len(WHEELSET_INPUTS))
        seed[j] = 1.0
        dd = ws.derivative(WHEELSET_OUTPUTS, WHEELSET_INPUTS, seed)
        for i, out in enumerate(WHEELSET_OUTPUTS):
            assert abs(dd[i] - fd[i]) <= 1e-7 * max(abs(fd[i]), 1e-300) + 1e-9 * abs(base[i]) / d, \
                (out, name, dd[i], fd[i])
            assert (dd[i] != 0) == (name in deps[out]), (out, name, dd[i])


@pytest.mark.parametrize("version", [2, 3])
def test_me_directional_derivatives_are_finite_differences(fmus, version):
    """ME: d (derivatives, outputs) / d (states, inputs) against finite differences, and the
    nonzero pattern = the table's model-exchange dependencies."""
    ws = Wheelset(fmus[version], version, "me")
    ws.init(P1)
    x = np.array([1e-4, -2e-4, 0.01, -0.02])
    u = np.array([P1["Q0_L"] + 5e3, P1["Q0_R"] - 3e3, 1e-3, -5e-4, 0.02, 0.01])
    ws.set_states(x)
    ws.set(WHEELSET_INPUTS, u)
    base = ws.get(WHEELSET_OUTPUTS)
    knowns = (*STATES, *WHEELSET_INPUTS)
    for j, name in enumerate(knowns):
        d = {"z": 1e-4, "theta": 1e-4, "dz": 1e-2, "dtheta": 1e-2}.get(name) or \
            (1e-3 if name.startswith("r") else 1e-2 if name.startswith("dr") else 1e3)
        xx, uu = x.copy(), u.copy()
        (xx if j < 4 else uu)[j if j < 4 else j - 4] += d
        ws.set_states(xx)
        ws.set(WHEELSET_INPUTS, uu)
        fd = (ws.get(WHEELSET_OUTPUTS) - base) / d
        ws.set_states(x)
        ws.set(WHEELSET_INPUTS, u)
        seed = np.zeros(len(knowns))
        seed[j] = 1.0
        dd = ws.derivative(WHEELSET_OUTPUTS, knowns, seed)
        for i, out in enumerate(WHEELSET_OUTPUTS):
            assert abs(dd[i] - fd[i]) <= 1e-7 * abs(fd[i]) + 1e-9 * abs(base[i]) / d, \
                (out, name, dd[i], fd[i])
            assert (dd[i] != 0) == (name in WHEELSET_ME_DEPENDS[out]), (out, name, dd[i])


# ---- FMU state ----------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
def test_fmu_state_get_set_serialize_repeat_the_same_bits(fmus, version):
    u = input_rows(REF.scenario(P0, dt=1e-3, steps=120))
    ws = Wheelset(fmus[version], version)
    ws.run(u[:60], 1e-3)
    ws.step(1e-3)
    f = ws.fmu
    get, set_, ser, deser = ((f.getFMUstate, f.setFMUstate, f.serializeFMUstate,
                              f.deSerializeFMUstate) if version == 2 else
                             (f.getFMUState, f.setFMUState, f.serializeFMUState,
                              f.deserializeFMUState))
    blob = ser(get())
    t0 = ws.t

    def rest() -> np.ndarray:
        ws.t = t0
        ys = []
        for row in u[60:]:
            ws.set(WHEELSET_INPUTS, row)
            ys.append(ws.get(WHEELSET_OUTPUTS))
            ws.step(1e-3)
        return np.array(ys)
    first = rest()
    set_(deser(blob))
    assert np.array_equal(rest(), first)
    assert np.abs(first).max() > 0


# ---- bad parameters ------------------------------------------------------------------------

BAD = [("m_ws", -1.0), ("J_ws", 0.0), ("e0", math.inf), ("y_L", 0.0), ("y_R", -0.5),
       ("k_c", 0.0), ("b_c", -1.0), ("g", -9.81), ("Q0_R", math.nan)]


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name,value", BAD)
def test_bad_parameters_give_fmi_error_with_the_libraries_reason(fmus, version, name, value):
    """exitInitializationMode refuses with fmiError and logs the library's own message
    (plate3dof.wheelset.WheelsetParams raises the same ParameterError text: parameter, value,
    rule); the instance stays usable: with the parameter fixed it starts."""
    with pytest.raises(ParameterError) as lib:
        WheelsetParams(**{**P0, name: value})
    ws = Wheelset(fmus[version], version)
    ws.enter_init({name: value})
    with pytest.raises(FMICallException) as e:
        ws.fmu.exitInitializationMode()
    assert e.value.status == ERROR
    assert any(str(lib.value) in m for m in ws.logs.errors()), (str(lib.value), ws.logs.errors())
    assert np.isnan(ws.get(["N0_L", "N0_R"])).all()
    ws.set([name], [P0[name]])
    ws.fmu.exitInitializationMode()
    assert np.allclose(ws.get(["N0_L", "N0_R"]), REF.static_wheel_loads(P0), rtol=1e-15)


def test_a_wheel_in_tension_at_rest_is_accepted_and_flagged(fmus):
    """As in the library, Q0 may have any sign: a spring load that leaves N0_R < 0 is no error;
    the right wheel then pulls on the rail from the start (contact_lost)."""
    p = {**P0, "Q0_R": -3e5}
    WheelsetParams(**p)   # the library accepts it
    ws = Wheelset(fmus[2], 2)
    u = np.tile([p["Q0_L"], p["Q0_R"], 0, 0, 0, 0], (3, 1))
    y, lost = ws.run(u, 1e-3, params=p)
    N0_R = ws.get(["N0_R"])[0]
    assert N0_R < 0 and N0_R == pytest.approx(REF.static_wheel_loads(p)[1], rel=1e-15)
    assert lost.all()


@pytest.mark.parametrize("version", [2, 3])
def test_validate_clean_and_table_driven(fmus, version):
    """fmpy's validation finds nothing; the modelDescription lists the one table's variables
    (and FMI 3's time), with the table's co-simulation dependencies for the outputs."""
    assert validate_fmu(fmus[version]) == []
    md = read_model_description(fmus[version])
    names = [v.name for v in md.modelVariables if v.name != "time"]
    assert names == [v.name for v in WHEELSET_VARIABLES]
    deps = _md_dependencies(md)
    for v in WHEELSET_VARIABLES:
        if v.causality == "output":
            assert set(v.depends) <= deps[v.name]
    # the loop plate -> wheelset -> plate breaks here: no h, dh depends on a spring force
    for out in ("h_L", "h_R", "dh_L", "dh_R"):
        assert not deps[out] & {"Q_L", "Q_R"}
    assert md.modelExchange is not None and md.coSimulation is not None


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_fmi3_adjoint_derivatives_are_the_transposed_directional_ones(fmus, kind):
    """FMI 3 adjoint derivatives J^T seed against the directional ones J e_j, column by column
    (the directional ones are held to finite differences above)."""
    ws = Wheelset(fmus[3], 3, kind)
    u = input_rows(REF.scenario(P1, dt=1e-3, steps=10))
    if kind == "cs":
        ws.run(u, 1e-3, params=P1)
        knowns = WHEELSET_INPUTS
    else:
        ws.init(P1, u[3])
        ws.set_states([1e-4, -2e-4, 0.01, -0.02])
        knowns = (*STATES, *WHEELSET_INPUTS)
    J = np.column_stack([ws.derivative(WHEELSET_OUTPUTS, knowns, np.eye(len(knowns))[j])
                         for j in range(len(knowns))])
    seed = np.random.default_rng(3).normal(size=len(WHEELSET_OUTPUTS))
    adj = np.array(ws.fmu.getAdjointDerivative([ws.vr[n] for n in WHEELSET_OUTPUTS],
                                               [ws.vr[n] for n in knowns], list(seed),
                                               len(knowns)))
    assert np.allclose(adj, J.T @ seed, rtol=1e-13, atol=1e-13 * np.abs(J.T @ seed).max())
    assert np.count_nonzero(J) > len(knowns)   # not a trivially empty Jacobian


# ---- in the loop with the plate -------------------------------------------------------------

def test_two_wheelset_fmus_and_the_plate_fmu_converge_to_the_monolithic_wagon(fmus, tmp_path):
    """The native plate FMU on two wheelset FMUs (front: supports 1 left, 4 right; rear: 2, 3),
    Gauss-Seidel with the wheelsets first (their h, dh need no Q), against the library's
    monolithic 7-DOF wagon (plate3dof.vehicle_system) on smooth rails: displacements within
    2e-4 and wheel-rail forces within 0.5 % of their peaks at dt = 1 ms (measured 1.1e-4 and
    0.26 %), converging as dt shrinks, the wheelsets at first order (the spring forces are
    held over a step; halving dt halves their errors). This checks the conventions the issue lists as traps: the
    wheelset takes the plate's Q_j (its share of the static load), the axle boxes at +-ly from
    C, N0 holding the wheelsets' weight."""
    from plate3dof.fmu_build.native import build_native
    from plate3dof.params import PARAMETER_NAMES
    from plate3dof.vehicle_system import simulate_vehicle, wagon_system
    from plate3dof.vehicles import wagon, wagon_wheelsets

    plate_fmu = str(build_native(tmp_path, "plate", (2,), platforms="host")["Plate3dofNative2"])
    plate_p = wagon()
    front, rear = wagon_wheelsets(plate_p)
    vs = wagon_system()
    T_END, f = 0.4, 5.0
    amp = np.array([2e-3, 1.5e-3, -1e-3, 2.5e-3])       # rails under wheels 1..4
    delay = np.array([0.0, 0.06, 0.06, 0.0])            # the rear wheels later

    def rails(t):
        """r = amp (1 - cos w (t - delay)) from the delay on: the wheels start on level,
        resting rails, and the rails stay smooth (r, dr continuous)."""
        w = 2 * np.pi * f
        tau = np.maximum(t[:, None] - delay, 0.0)
        return amp * (1 - np.cos(w * tau)), amp * w * np.sin(w * tau)

    def cosim(dt):
        n = int(round(T_END / dt)) + 1
        t = np.arange(n) * dt
        r, dr = rails(t)
        plate = Wheelset.__new__(Wheelset)   # the wheelset's thin driver, the plate's names
        FMUInstance.__init__(plate, plate_fmu, 2, instance_name="plate")
        pp = plate_p.as_dict()
        wss = [Wheelset(fmus[2], 2), Wheelset(fmus[2], 2)]
        sides = [(0, 3), (1, 2)]   # (left, right) support of each wheelset
        plate.fmu.setupExperiment(startTime=0.0)
        plate.fmu.enterInitializationMode()
        plate.set(PARAMETER_NAMES, [pp[n] for n in PARAMETER_NAMES])
        for ws, p in zip(wss, (front, rear)):
            ws.enter_init(p.as_dict())
        hs = [f"h{j}" for j in range(1, 5)] + [f"dh{j}" for j in range(1, 5)]
        Qs = [f"Q{j}" for j in range(1, 5)]
        out = []
        for k in range(n):
            h, dh = np.zeros(4), np.zeros(4)
            for ws, (L, R) in zip(wss, sides):
                ws.set(["r_L", "r_R", "dr_L", "dr_R"], [r[k, L], r[k, R], dr[k, L], dr[k, R]])
                y = ws.get(["h_L", "h_R", "dh_L", "dh_R"])
                h[[L, R]], dh[[L, R]] = y[:2], y[2:]
            plate.set(hs, [*h, *dh])
            Q = plate.get(Qs)
            row = list(plate.get(["w", "phi_x", "phi_y"]))
            for ws, (L, R) in zip(wss, sides):
                ws.set(["Q_L", "Q_R"], [Q[L], Q[R]])
            N = np.zeros(4)
            for ws, (L, R) in zip(wss, sides):
                N[[L, R]] = ws.get(["N_L", "N_R"])
                row += list(ws.get(["z", "theta"]))
            out.append(row + list(N))
            if k == 0:
                for fmu in (plate, *wss):
                    fmu.fmu.exitInitializationMode()
            if k < n - 1:
                for fmu in (plate, *wss):
                    fmu.step(dt)
        mono = simulate_vehicle(vs, r, dr, dt)
        names = ["w", "phi_x", "phi_y", "z_ws1", "theta_ws1", "z_ws2", "theta_ws2",
                 "N1", "N2", "N3", "N4"]
        ref = np.column_stack([mono[n] for n in names])
        y = np.array(out)
        return {n: np.max(np.abs(y[:, i] - ref[:, i])) / np.max(np.abs(ref[:, i]))
                for i, n in enumerate(names)}

    e1, e2 = cosim(1e-3), cosim(5e-4)
    for n in e1:
        assert e1[n] <= (5e-3 if n.startswith("N") else 2e-4), (n, e1[n])
        assert e1[n] / e2[n] >= 1.6, (n, e1[n], e2[n])        # converging, at least order 1
        if not n.startswith(("w", "phi")):   # the wheelsets: order 1 (Q held over a step)
            assert e1[n] / e2[n] <= 2.6, (n, e1[n], e2[n])
