"""The native motion-coupled wheelset FMU (Plate3dofWheelsetSpring2/3, fmu_src/native/wheelset
with WHEELSET_MOTION) against independent values.

The independent values: the library's plate3dof.motion_coupling under linear_system.FOHStepper
(numpy's matrix exponential, another code: the C mirrors it), the 7-DOF vehicle model's own
assembly (plate3dof.vehicle_system: its wheelset rows, with w = G^T q of the plate), solve_ivp on
the ramp a continuous input stands for, finite differences for the directional derivatives,
solve_ivp on the model-exchange derivatives.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from support.fmu_instance import FMUInstance
from plate3dof.linear_system import FOHStepper
from plate3dof.motion_coupling import spring_wheelset_system, step_continuous, support_forces
from plate3dof.vehicle_system import wagon_system
from plate3dof.vehicles import wagon, wagon_wheelsets
from plate3dof.wheelset import WheelsetModel, WheelsetParams
from plate3dof.wheelset_variables import (SPRING_WHEELSET_INPUTS as INPUTS,
                                          SPRING_WHEELSET_ME_DEPENDS as ME_DEPENDS,
                                          SPRING_WHEELSET_OUTPUTS as OUTPUTS,
                                          SPRING_WHEELSET_VARIABLES as VARIABLES,
                                          wagon_front_springs, wagon_front_wheelset)

ERROR = 3
STATES = ("z", "theta", "dz", "dtheta")
P0 = {**wagon_front_wheelset(), **wagon_front_springs()}
# asymmetric everywhere (y_L != y_R, k_L != k_R, b_L != b_R) so no term hides behind a zero
P1 = dict(m_ws=1200.0, J_ws=610.0, e0=0.76, y_L=1.05, y_R=0.95, k_c=6e8, b_c=8e4, g=9.81,
          Q0_L=90e3, Q0_R=70e3, k_L=1.3e6, k_R=0.8e6, b_L=3e4, b_R=1.5e4)
WS_NAMES = ("m_ws", "J_ws", "e0", "y_L", "y_R", "k_c", "b_c", "Q0_L", "Q0_R", "g")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[int, str]:
    from plate3dof.fmu_build.native import build_native

    out = tmp_path_factory.mktemp("spring_wheelset")
    built = build_native(out, model="wheelset_spring", platforms="host")
    return {2: str(built["Plate3dofWheelsetSpring2"]), 3: str(built["Plate3dofWheelsetSpring3"])}


class SpringWheelset(FMUInstance):
    """One instance of the FMU (FMI 2 or 3, CS or ME) with its own message log."""

    def __init__(self, path: str, version: int, kind: str = "cs"):
        super().__init__(path, version, kind, instance_name="ws")
        self.t = 0.0

    def enter_init(self, params: dict | None = None, start_on_inputs: bool = False) -> None:
        self.enter_initialization(params, start_on_inputs=start_on_inputs)

    def init(self, params=None, u0=None, start_on_inputs: bool = False) -> None:
        self.enter_init(params, start_on_inputs)
        if u0 is not None:
            self.set(INPUTS, u0)
        self.fmu.exitInitializationMode()
        if self.kind == "me":
            self.fmu.enterContinuousTimeMode()

    def run(self, u: np.ndarray, dt: float, params=None, start_on_inputs=False) -> np.ndarray:
        """Rows of u set at t_k (row 0 in initialization), outputs read, then doStep."""
        self.init(params, u[0], start_on_inputs)
        ys = []
        for k, row in enumerate(u):
            self.set(INPUTS, row)
            ys.append(self.get(OUTPUTS))
            if k < len(u) - 1:
                self.fmu.doStep(self.t, dt)
                self.t += dt
        return np.array(ys)



def scenario(dt: float = 1e-3, steps: int = 200) -> np.ndarray:
    """Input rows (INPUTS order) at t_k: the plate's body above the springs as sampled sines
    (12 Hz and 7 Hz, with their exact rates: the samples miss the hold's extrapolation by
    O(dt^2), a mismatch every step) plus a 0.3 mm jump of w_L at 60 ms (a mismatch the
    wheelset must ramp out, no impulse); a left rail ramp of 2 mm over 10 ms and a 0.5 mm rail
    step at 50 ms (a true step: the jump rule), a 30 Hz sampled sine on the right rail."""
    t = np.arange(steps + 1) * dt
    wL = 2e-3 * np.sin(2 * math.pi * 12 * t) + np.where(t >= 0.060 - 1e-12, 3e-4, 0.0)
    dwL = 2e-3 * 2 * math.pi * 12 * np.cos(2 * math.pi * 12 * t)
    wR = -1.5e-3 * np.sin(2 * math.pi * 7 * t + 0.3)
    dwR = -1.5e-3 * 2 * math.pi * 7 * np.cos(2 * math.pi * 7 * t + 0.3)
    ramp = np.clip((t - 0.005) / 0.010, 0.0, 1.0)
    rL = 2e-3 * ramp + np.where(t >= 0.050 - 1e-12, 5e-4, 0.0)
    drL = np.where((t >= 0.005 - 1e-12) & (t < 0.015 - 1e-12), 2e-3 / 0.010, 0.0)
    rR = 1e-3 * np.sin(2 * math.pi * 30 * t)
    drR = 1e-3 * 2 * math.pi * 30 * np.cos(2 * math.pi * 30 * t)
    return np.column_stack([wL, wR, rL, rR, dwL, dwR, drL, drR])


def library_run(p: dict, u: np.ndarray, dt: float, start_on_inputs: bool) -> dict[str, np.ndarray]:
    """plate3dof.motion_coupling's wheelset under FOHStepper, the host convention, every output
    of the state before any jump."""
    ws = WheelsetParams(**{n: p[n] for n in WS_NAMES})
    k, b = (p["k_L"], p["k_R"]), (p["b_L"], p["b_R"])
    sy = spring_wheelset_system(ws, k, b)
    st = FOHStepper(sy)
    x, dx = u[:, :4], u[:, 4:]
    if start_on_inputs:
        st.set_state(st.on_inputs(x[0], dx[0]))
    cont = np.array([True, True, False, False])
    m = WheelsetModel(ws)
    rows = []
    for i in range(len(u)):
        s = st.s.copy()
        sd = sy.derivative(s, x[i], dx[i])
        o = m.outputs(s, x[i, 2:], dx[i, 2:])
        S = support_forces(ws, k, b, s, x[i, :2], dx[i, :2])
        rows.append([*s, *sd[2:], *o["h"], *o["dh"], *S, *o["N"], *o["unload"]])
        if i < len(u) - 1:
            step_continuous(st, x[i], dx[i], dt, cont)
    y = np.array(rows)
    return {n: y[:, i] for i, n in enumerate(OUTPUTS)}


def peak_errors(y: np.ndarray, ref: dict[str, np.ndarray]) -> dict[str, float]:
    out = {}
    for i, n in enumerate(OUTPUTS):
        peak = np.max(np.abs(ref[n]))
        err = np.max(np.abs(y[:, i] - ref[n]))
        out[n] = err / peak if peak > 0 else err
    return out


# ---- co-simulation ---------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("p", [P0, P1], ids=["wagon", "asymmetric"])
@pytest.mark.parametrize("start_on_inputs", [False, True])
def test_cs_mirrors_the_library_within_1e_12(fmus, version, p, start_on_inputs):
    u = scenario()
    if start_on_inputs:   # start on moving inputs: riding their ramps
        u = u[30:]
    y = SpringWheelset(fmus[version], version).run(u, 1e-3, params=p,
                                                   start_on_inputs=start_on_inputs)
    ref = library_run(p, u, 1e-3, start_on_inputs)
    errs = peak_errors(y, ref)
    assert max(errs.values()) <= 1e-12, errs
    assert min(np.max(np.abs(r)) for r in ref.values()) > 0


@pytest.mark.parametrize("dt", [2.5e-4, 4e-3])
def test_cs_step_is_exact_for_the_ramps_it_stands_for(fmus, dt):
    """One doStep from a state with w mismatched (the wheelset's last ramp ended elsewhere):
    the result is solve_ivp (DOP853, rtol 1e-12) on the 7-DOF model's wheelset rows with the
    plate's body moving along the ramp from where w ended to w + dw dt, the rails along
    r + dr tau after the jump rule's impulse b_c (r - r_end) at each wheel: within 1e-9.
    The mismatched step is the second: inputs set at t0 before the first doStep are still the
    start's (start_on_inputs follows them, test_start_follows_the_inputs_until_the_first_step)."""
    vs = wagon_system()
    p0 = wagon()
    ws = wagon_wheelsets(p0)[0]
    o, G = vs.offsets[0], vs.plate_model.G[:, [0, 3]]   # supports 1 (L), 4 (R)
    M7, B7, K7 = vs.system.M, vs.system.B, vs.system.K
    rows = slice(o, o + 2)
    Minv = np.linalg.inv(M7[rows, rows])
    fmu = SpringWheelset(fmus[2], 2)
    u0 = scenario()[40]
    fmu.init(P0, u0, start_on_inputs=True)     # on the ramp of u0
    fmu.fmu.doStep(0.0, dt)                    # w_end = w0 + dw0 dt, r_end = r0 + dr0 dt
    s0 = np.concatenate([fmu.get(STATES)])
    u1 = u0.copy()
    u1[:2] += (2e-4, -1e-4)      # the plate moved away from where the wheelset thinks it is
    u1[2:4] += (3e-4, 0.0)       # a true rail step under the left wheel
    fmu.set(INPUTS, u1)
    fmu.fmu.doStep(dt, dt)
    got = fmu.get(STATES)
    w_start, w_end = u0[:2] + u0[4:6] * dt, u1[:2] + u1[4:6] * dt
    w_rate = (w_end - w_start) / dt
    jr = u1[2:4] - (u0[2:4] + u0[6:8] * dt)     # the rail jump against where r's hold ended
    U = WheelsetModel(ws).U
    s_start = s0.copy()
    s_start[2:] += Minv @ (ws.b_c * U.T @ jr)

    def rhs(t, s):
        # the wheelset rows of the 7-DOF model, the plate's q chosen so that G^T q = w(t)
        qp = np.linalg.lstsq(G.T, w_start + w_rate * t, rcond=None)[0]
        qdp = np.linalg.lstsq(G.T, w_rate, rcond=None)[0]
        q7, qd7 = np.zeros(7), np.zeros(7)
        q7[:3], qd7[:3] = qp, qdp
        q7[rows], qd7[rows] = s[:2], s[2:]
        r = np.zeros(4)
        dr = np.zeros(4)
        r[[0, 3]] = u1[2:4] + u1[6:8] * t
        dr[[0, 3]] = u1[6:8]
        f = vs.system.Fu[rows] @ r + vs.system.Fdu[rows] @ dr - K7[rows] @ q7 - B7[rows] @ qd7
        return np.concatenate([s[2:], Minv @ f])
    sol = solve_ivp(rhs, (0.0, dt), s_start, method="DOP853", rtol=1e-12, atol=1e-16)
    ref = sol.y[:, -1]
    assert np.abs(got - ref).max() <= 1e-9 * np.abs(ref).max(), (got, ref)
    assert np.abs(ref - s0).max() > 1e-3 * np.abs(ref).max()   # the step did move it


@pytest.mark.parametrize("version", [2, 3])
def test_start_follows_the_inputs_until_the_first_step(fmus, version):
    """start_on_inputs: inputs set at t0 after initialization, before the first doStep (libcosim
    hands the loop's values around once more after leaving initialization), are the start's:
    the first step equals, bit for bit, that of an instance initialized on them; later steps
    ramp a mismatch out as before."""
    u0 = scenario()[40]
    u1 = u0.copy()
    u1[:2] += (2e-4, -1e-4)
    u1[2:4] += (3e-4, 0.0)
    dt = 1e-3
    late = SpringWheelset(fmus[version], version)
    late.init(P0, u0, start_on_inputs=True)
    late.set(INPUTS, u1)
    late.fmu.doStep(0.0, dt)
    fresh = SpringWheelset(fmus[version], version)
    fresh.init(P0, u1, start_on_inputs=True)
    fresh.fmu.doStep(0.0, dt)
    assert np.array_equal(late.get(STATES), fresh.get(STATES))
    assert np.array_equal(late.get(OUTPUTS), fresh.get(OUTPUTS))
    # only the first step: a later mismatch is ramped out (test_cs_step_is_exact_for_the_ramps...)
    late.set(INPUTS, u0)
    fresh.set(INPUTS, u0)
    late.fmu.doStep(dt, dt)
    fresh.fmu.doStep(dt, dt)
    assert np.array_equal(late.get(STATES), fresh.get(STATES))


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_fmi2_and_fmi3_give_the_same_bits(fmus, kind):
    u = scenario(steps=80)
    if kind == "cs":
        y2 = SpringWheelset(fmus[2], 2).run(u, 1e-3, params=P1)
        y3 = SpringWheelset(fmus[3], 3).run(u, 1e-3, params=P1)
    else:
        ys = []
        for v in (2, 3):
            f = SpringWheelset(fmus[v], v, "me")
            f.init(P1, u[5])
            f.set_states([1e-4, -2e-4, 0.01, -0.02])
            ys.append(np.concatenate([f.state_derivatives(), f.get(OUTPUTS)]))
        y2, y3 = ys
    assert np.array_equal(y2, y3)
    assert np.abs(y2).max() > 0


# ---- model exchange --------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("axle,supports", [(0, (0, 3)), (1, (1, 2))])
def test_me_derivatives_are_the_vehicle_models_wheelset_rows(fmus, version, axle, supports):
    """The FMU's state derivatives at a random state and inputs equal the 7-DOF model's
    wheelset rows (vehicle_system assembles them independently) for a plate state q with
    w = G^T q, dw = G^T qd above the two springs, and the rails under the wheels."""
    vs = wagon_system()
    p0 = wagon()
    wsp = wagon_wheelsets(p0)[axle]
    left, right = supports
    params = {**wsp.as_dict(), "k_L": p0.k[left], "k_R": p0.k[right],
              "b_L": p0.b[left], "b_R": p0.b[right]}
    rng = np.random.default_rng(7 + axle)
    q7, qd7 = rng.normal(scale=1e-3, size=7), rng.normal(scale=1e-2, size=7)
    r4, dr4 = rng.normal(scale=1e-3, size=4), rng.normal(scale=1e-2, size=4)
    G = vs.plate_model.G[:, list(supports)]
    w, dw = G.T @ q7[:3], G.T @ qd7[:3]
    o = vs.offsets[axle]
    f = SpringWheelset(fmus[version], version, "me")
    f.init(params)
    f.set_states([q7[o], q7[o + 1], qd7[o], qd7[o + 1]])
    f.set(INPUTS, [*w, r4[left], r4[right], *dw, dr4[left], dr4[right]])
    got = f.state_derivatives()
    ref = vs.system.derivative(np.concatenate([q7, qd7]), r4, dr4)
    ref = np.array([ref[o], ref[o + 1], ref[7 + o], ref[7 + o + 1]])
    assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max(), (got, ref)


@pytest.mark.parametrize("version", [2, 3])
def test_me_solved_by_solve_ivp_follows_the_exact_cs_step(fmus, version):
    """Inputs that are exact ramps u = du t from rest (no mismatch, no jump): co-simulation is
    the exact solution, so solve_ivp (DOP853, rtol 1e-12) on the ME interface's derivatives
    must follow it within 1e-9 of the peak, every output."""
    du = np.array([0.05, -0.03, 0.02, 0.01])          # dw_L, dw_R, dr_L, dr_R
    ramp = lambda t: np.array([du[0] * t, du[1] * t, du[2] * t, du[3] * t, *du])
    dt, n = 1e-3, 40
    u = np.array([ramp(k * dt) for k in range(n + 1)])
    cs = SpringWheelset(fmus[version], version).run(u, dt, params=P1)
    me = SpringWheelset(fmus[version], version, "me")
    me.init(P1, u[0])

    def rhs(t, x):
        me.fmu.setTime(t)
        me.set_states(x)
        me.set(INPUTS, ramp(t))
        return me.state_derivatives()
    sol = solve_ivp(rhs, (0.0, n * dt), np.zeros(4), method="DOP853", rtol=1e-12, atol=1e-16,
                    t_eval=dt * np.arange(n + 1))
    ys = []
    for k, t in enumerate(sol.t):
        me.fmu.setTime(t)
        me.set_states(sol.y[:, k])
        me.set(INPUTS, ramp(t))
        ys.append(me.get(OUTPUTS))
    ys = np.array(ys)
    for i, name in enumerate(OUTPUTS):
        peak = np.abs(cs[:, i]).max()
        assert peak > 0 and np.abs(ys[:, i] - cs[:, i]).max() <= 1e-9 * peak, name


# ---- the ModelStructure and the directional derivatives -------------------------------------

def _md_dependencies(md) -> dict[str, set[str]]:
    return {u.variable.name: {d.name for d in (u.dependencies or [])} for u in md.outputs}


@pytest.mark.parametrize("version", [2, 3])
def test_validate_clean_and_no_motion_depends_on_an_input(fmus, version):
    """fmpy's validation finds nothing; the variables are the one table's; the motions the
    plate takes (h, dh) and the states depend on no input, so a generic master's loop breaks
    there; what depends on an input is what the formulas say."""
    assert validate_fmu(fmus[version]) == []
    md = read_model_description(fmus[version])
    assert [v.name for v in md.modelVariables if v.name != "time"] == [v.name for v in VARIABLES]
    deps = _md_dependencies(md)
    for out in ("z", "theta", "dz", "dtheta", "h_L", "h_R", "dh_L", "dh_R"):
        assert not deps[out] & set(INPUTS), out
    assert deps["S_L"] & set(INPUTS) == {"w_L", "dw_L"}
    assert deps["N_R"] & set(INPUTS) == {"r_R", "dr_R"}
    assert md.modelExchange is not None and md.coSimulation is not None


@pytest.mark.parametrize("version", [2, 3])
def test_cs_directional_derivatives_are_finite_differences(fmus, version):
    """CS: d output / d input against the change of the outputs when one input is changed at a
    communication point, and the nonzero pattern = the modelDescription's dependencies on
    the inputs."""
    u = scenario(steps=30)
    f = SpringWheelset(fmus[version], version)
    f.run(u, 1e-3, params=P1)
    deps = _md_dependencies(f.md)
    base = f.get(OUTPUTS)
    for j, name in enumerate(INPUTS):
        d = 1e-3 if name[0] in "wr" else 1e-2
        row = u[-1].copy()
        row[j] += d
        f.set(INPUTS, row)
        fd = (f.get(OUTPUTS) - base) / d
        f.set(INPUTS, u[-1])
        dd = f.derivative(OUTPUTS, INPUTS, np.eye(len(INPUTS))[j])
        for i, out in enumerate(OUTPUTS):
            assert abs(dd[i] - fd[i]) <= 1e-7 * abs(fd[i]) + 1e-9 * abs(base[i]) / d, \
                (out, name, dd[i], fd[i])
            assert (dd[i] != 0) == (name in deps[out]), (out, name, dd[i])
    assert np.count_nonzero(base) > 10


@pytest.mark.parametrize("version", [2, 3])
def test_me_directional_derivatives_are_finite_differences(fmus, version):
    f = SpringWheelset(fmus[version], version, "me")
    f.init(P1)
    x = np.array([1e-4, -2e-4, 0.01, -0.02])
    u = scenario()[17]
    f.set_states(x)
    f.set(INPUTS, u)
    base = f.get(OUTPUTS)
    knowns = (*STATES, *INPUTS)
    for j, name in enumerate(knowns):
        d = {"z": 1e-4, "theta": 1e-4}.get(name) or (1e-3 if name[0] in "wr" else 1e-2)
        xx, uu = x.copy(), u.copy()
        (xx if j < 4 else uu)[j if j < 4 else j - 4] += d
        f.set_states(xx)
        f.set(INPUTS, uu)
        fd = (f.get(OUTPUTS) - base) / d
        f.set_states(x)
        f.set(INPUTS, u)
        dd = f.derivative(OUTPUTS, knowns, np.eye(len(knowns))[j])
        for i, out in enumerate(OUTPUTS):
            assert abs(dd[i] - fd[i]) <= 1e-7 * abs(fd[i]) + 1e-9 * abs(base[i]) / d, \
                (out, name, dd[i], fd[i])
            assert (dd[i] != 0) == (name in ME_DEPENDS[out]), (out, name, dd[i])


# ---- bad parameters --------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name,value,rule", [
    ("k_L", -1.0, "k_L >= 0 (axle-box spring stiffness)"),
    ("b_R", -2.0, "b_R >= 0 (axle-box damping)"),
    ("k_R", math.inf, "must be finite"),
    ("m_ws", -1.0, "m_ws > 0 (mass matrix positive definite)")])
def test_bad_parameters_give_fmi_error_with_a_reason(fmus, version, name, value, rule):
    """exitInitializationMode refuses with fmiError and logs "parameter NAME = VALUE breaks
    the rule: RULE" (the library refuses the same values: spring_wheelset_system, and
    WheelsetParams with its own text); fixed, the instance starts."""
    from plate3dof.params import ParameterError

    bad = {**P0, name: value}
    with pytest.raises(ParameterError):
        spring_wheelset_system(WheelsetParams(**{n: bad[n] for n in WS_NAMES}),
                               (bad["k_L"], bad["k_R"]), (bad["b_L"], bad["b_R"]))
    f = SpringWheelset(fmus[version], version)
    f.enter_init({name: value})
    with pytest.raises(FMICallException) as e:
        f.fmu.exitInitializationMode()
    assert e.value.status == ERROR
    text = f"parameter {name} = {value!r} breaks the rule: {rule}"
    assert any(text in m for m in f.logs.errors()), (text, f.logs.errors())
    f.set([name], [P0[name]])
    f.fmu.exitInitializationMode()
