"""Wheel lift-off in the native wheelset FMUs (parameter unilateral, issue 19): each wheel-rail
contact transmits max(0, N_w). Co-simulation against scipy's solve_ivp with event functions on
the wheelset's equations written here from the law (statics, Kelvin contacts, the axle-box
forces; rtol 1e-12) on a force pulse that lifts the left wheel: the outputs within 1e-9 of their
peak, the logged event times within 1e-9 s, at dt 1e-4, 1e-3, 1e-2 (the events located inside
doStep: their times do not depend on dt); FMI 2 == FMI 3 bit for bit; without lift-off the
unilateral run is the linear one bit for bit; model exchange through solve_ivp on the FMU's
derivatives with its event indicators within 1e-7; the motion-coupled FMU over a lift of the
plate's body above the left spring against the same kind of reference; the law itself against
the linear FMU where nothing lifts; FMU states carry the contact set (a forged flag refused);
ME directional derivatives in the lifted set against finite differences; the sanitizer build
through the C host; fmpy validate."""
from __future__ import annotations

import ctypes
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plate3dof.wheelset_variables import (SPRING_WHEELSET_INPUTS, WHEELSET_INPUTS,
                                          wagon_front_springs, wagon_front_wheelset)
from support.fmu_instance import FMUInstance
from support.model_exchange import integrate_with_events

VERSIONS = (2, 3)
DTS = (1e-4, 1e-3, 1e-2)
EVENT = re.compile(r"contact event at t = (\S+) s: wheel ([LR]) (closes|opens)")
T_END = 0.12
PULSE = (0.02, 0.05)   # s: on the grid of every dt
P = wagon_front_wheelset()
SPRINGS = wagon_front_springs()
REAL = ("z", "theta", "dz", "dtheta", "ddz", "ddtheta", "N_L", "N_R", "F_L", "F_R",
        "t_flight_L", "t_flight_R")
DISCRETE = ("contact_L", "contact_R", "n_liftoff_L", "n_liftoff_R")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[tuple[str, int], str]:
    from plate3dof.fmu_build.native import build_native

    out = tmp_path_factory.mktemp("wheelset_liftoff")
    built = {**build_native(out, model="wheelset", platforms="host"),
             **build_native(out, model="wheelset_spring", platforms="host")}
    return {(k, v): str(built[f"Plate3dofWheelset{'Spring' if k == 'spring' else ''}{v}"])
            for k in ("force", "spring") for v in VERSIONS}


# ---- the reference: the law, solved by solve_ivp with event functions --------------------------
def statics(p: dict) -> np.ndarray:
    """N0_L, N0_R: vertical balance and moments about the centre (the axle-box loads Q0 down at
    +y_L, -y_R, the wheel loads up at +e0, -e0, the weight down at 0)."""
    A = np.array([[1.0, 1.0], [p["e0"], -p["e0"]]])
    b = np.array([p["Q0_L"] + p["Q0_R"] + p["m_ws"] * p["g"],
                  p["y_L"] * p["Q0_L"] - p["y_R"] * p["Q0_R"]])
    return np.linalg.solve(A, b)


class Law:
    """The wheelset from its law, s = (z, theta, dz, dtheta) from the static equilibrium: wheel
    w at y_w (+e0 left, -e0 right) sits at u_w = z - y_w theta and transmits
    F_w = max(0, N_w) while on the rail, N_w = N0_w + k_c (r_w - u_w) + b_c (dr_w - du_w);
    the axle box at a_w (+y_L, -y_R) takes the downward force Q_w; gravity; a vertical force f
    at y does the work f (dz - y dtheta)."""

    def __init__(self, p: dict, Q, springs: dict | None = None, w=None):
        self.p, self.Q, self.springs, self.w = p, Q, springs, w
        self.N0 = statics(p)
        self.y = np.array([p["e0"], -p["e0"]])
        self.a = np.array([p["y_L"], -p["y_R"]])

    def N(self, t: float, s) -> np.ndarray:
        u = s[0] - self.y * s[1]
        du = s[2] - self.y * s[3]
        return self.N0 - self.p["k_c"] * u - self.p["b_c"] * du   # flat rails r = dr = 0

    def box_force(self, t: float, s) -> np.ndarray:
        """downward force on each axle box: Q_w, or (motion) Q0_w minus the spring's pull
        k (w - h) + b (dw - dh) of the plate's body above"""
        if self.springs is None:
            return np.asarray(self.Q(t), float)
        h = s[0] - self.a * s[1]
        dh = s[2] - self.a * s[3]
        w, dw = self.w(t)
        k = np.array([self.springs["k_L"], self.springs["k_R"]])
        b = np.array([self.springs["b_L"], self.springs["b_R"]])
        return np.array([self.p["Q0_L"], self.p["Q0_R"]]) - (k * (w - h) + b * (dw - dh))

    def acc(self, t: float, s, closed) -> np.ndarray:
        F = np.where(closed, self.N(t, s), 0.0)
        Qb = self.box_force(t, s)
        fz = F.sum() - Qb.sum() - self.p["m_ws"] * self.p["g"]
        ft = -(self.y * F).sum() + (self.a * Qb).sum()
        return np.array([fz / self.p["m_ws"], ft / self.p["J_ws"]])

    def rhs(self, closed):
        return lambda t, s: np.concatenate([s[2:], self.acc(t, s, closed)])


def reference(law: Law, breaks, t_grid):
    """Outputs at t_grid and the events (t, wheel, closing): segments between the input breaks
    and the events, each event a zero of N_w (terminal), the contact set switched there."""
    closed = np.array([True, True])
    s = np.zeros(4)
    events, t0 = [], 0.0
    n_lift, flight = np.zeros(2), np.zeros(2)
    log = []   # (t_start, t_end, closed, n_lift, flight, dense solution) per segment
    stops = [b for b in breaks if 0 < b < t_grid[-1]] + [t_grid[-1]]
    for t_stop in stops:
        while t0 < t_stop:
            evs = []
            for w in range(2):
                def ev(t, x, w=w):
                    return law.N(t, x)[w]
                ev.terminal = True
                ev.direction = -1 if closed[w] else 1
                evs.append(ev)
            sol = solve_ivp(law.rhs(closed.copy()), (t0, t_stop), s, method="DOP853", rtol=1e-12,
                            atol=1e-15, events=evs, dense_output=True)
            t1 = sol.t[-1]
            log.append((t0, t1, closed.copy(), n_lift.copy(), flight.copy(), sol.sol))
            s = sol.y[:, -1]
            for w in range(2):
                if not closed[w]:
                    flight[w] += t1 - t0
            if sol.status == 1:
                for w in range(2):
                    if sol.t_events[w].size:
                        closed[w] = not closed[w]
                        n_lift[w] += not closed[w]
                        events.append((float(sol.t_events[w][0]), "LR"[w], bool(closed[w])))
            t0 = t1
    # the grid from the segments: t_k in [t_start, t_end) (the last point in the last one)
    out = np.empty((len(t_grid), len(REAL) + len(DISCRETE)))
    for k, t in enumerate(t_grid):
        seg = next(g for g in log if g[0] <= t < g[1]) if t < log[-1][1] else log[-1]
        ta, tb, cl, nl, fl, sol = seg
        x = s if t >= tb else (sol(t) if t > ta else sol(ta))
        N = law.N(t, x)
        acc = law.acc(t, x, cl)
        F = np.where(cl, N, 0.0)
        fl_t = fl + np.where(cl, 0.0, t - ta)
        out[k] = [*x, *acc, *N, *F, *fl_t, *cl.astype(float), *nl]
    return out, events


# ---- the FMU -------------------------------------------------------------------------------------
class Wheelset(FMUInstance):
    def start(self, unilateral: bool, params: dict, u0) -> None:
        self.enter_initialization(params, unilateral=unilateral)
        self.set(self.input_names, u0)
        self.fmu.exitInitializationMode()

    def outputs(self) -> np.ndarray:
        b = self.fmu.getBoolean([self.vr[n] for n in DISCRETE[:2]])
        return np.array([*self.get(REAL), *map(float, b), *self.get(DISCRETE[2:])])

    def events(self) -> list[tuple[float, str, bool]]:
        msgs = ([m for *_, m in self.logs.log.messages] if self.version == 2
                else [m for _, m in self.logs.messages])
        return [(float(g.group(1)), g.group(2), g.group(3) == "closes")
                for g in map(EVENT.search, msgs) if g]


def q_pulse(t: float, depth: float) -> np.ndarray:
    """Q_L drops by depth over PULSE (the plate's body pulled up on the left)"""
    q = np.array([P["Q0_L"], P["Q0_R"]])
    if PULSE[0] <= t < PULSE[1]:
        q[0] -= depth
    return q


def force_inputs(dt: float, depth: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(int(round(T_END / dt)) + 1) * dt
    u = np.zeros((len(t), len(WHEELSET_INPUTS)))
    for k, tk in enumerate(t):
        u[k, :2] = q_pulse(tk + 0.25 * dt, depth)   # the value held over [t_k, t_k+1)
    return t, u


def cs_run(path: str, version: int, kind: str, u: np.ndarray, dt: float, unilateral: bool = True,
           params: dict | None = None):
    s = Wheelset(path, version)
    s.input_names = WHEELSET_INPUTS if kind == "force" else SPRING_WHEELSET_INPUTS
    s.start(unilateral, params or P, u[0])
    y = np.empty((len(u), len(REAL) + len(DISCRETE)))
    for k, row in enumerate(u):
        s.set(s.input_names, row)
        y[k] = s.outputs()
        if k < len(u) - 1:
            s.fmu.doStep(k * dt, dt)
    ev = s.events()
    s.fmu.terminate()
    s.fmu.freeInstance()
    return y, ev


def assert_like(y, ev, ref, ref_ev, what, tol=1e-9, t_tol=1e-9):
    fam = {"z": ("z", "dz", "ddz"), "theta": ("theta", "dtheta", "ddtheta"),
           "N": ("N_L", "N_R", "F_L", "F_R"), "t": ("t_flight_L", "t_flight_R")}
    for names in fam.values():
        for n in names:
            i = REAL.index(n)
            peak = max(np.abs(ref[:, REAL.index(m)]).max() for m in names
                       if not m.startswith("F"))
            err = np.abs(y[:, i] - ref[:, i]).max()
            assert err <= (t_tol if n.startswith("t_") else tol * peak), (what, n, err, peak)
    assert np.array_equal(y[:, len(REAL):], ref[:, len(REAL):]), what
    assert [e[1:] for e in ev] == [e[1:] for e in ref_ev], (what, ev, ref_ev)
    assert max(abs(a[0] - b[0]) for a, b in zip(ev, ref_ev)) <= t_tol, (what, ev, ref_ev)


DEPTH = 1.15e5   # N: N0_L is 1.3e5 N; the lever (e0 + y_L) / (2 e0) = 1.17 makes the pull
# unload it by 1.35e5 N: the wheel lifts (5 mm), lands, bounces twice (seven events)


@pytest.mark.parametrize("dt", DTS)
def test_cs_force_pulse_lifts_the_left_wheel_as_solve_ivp(fmus, dt):
    t, u = force_inputs(dt, DEPTH)
    law = Law(P, lambda tt: q_pulse(tt, DEPTH))
    ref, ref_ev = reference(law, PULSE, t)
    assert any(not e[2] for e in ref_ev) and any(e[2] for e in ref_ev)   # lifts and lands
    runs = {v: cs_run(fmus["force", v], v, "force", u, dt) for v in VERSIONS}
    for v in VERSIONS:
        assert_like(*runs[v], ref, ref_ev, f"dt={dt} FMI {v}")
    assert np.array_equal(runs[2][0], runs[3][0]) and runs[2][1] == runs[3][1]


def test_event_times_do_not_depend_on_the_step(fmus):
    ev = {dt: cs_run(fmus["force", 2], 2, "force", force_inputs(dt, DEPTH)[1], dt)[1]
          for dt in DTS}
    for dt in DTS[1:]:
        assert [e[1:] for e in ev[dt]] == [e[1:] for e in ev[DTS[0]]]
        assert max(abs(a[0] - b[0]) for a, b in zip(ev[dt], ev[DTS[0]])) <= 1e-11


@pytest.mark.parametrize("version", VERSIONS)
def test_unilateral_without_lift_off_is_the_linear_run_bit_for_bit(fmus, version):
    """A pulse too shallow to unload a wheel fully, and a pushing rail step (no pulling jump):
    unilateral = true gives the linear outputs bit for bit; the linear run lifts nothing in
    the reference either."""
    dt = 1e-3
    t, u = force_inputs(dt, 0.3 * DEPTH)
    u[50:, WHEELSET_INPUTS.index("r_R")] = 2e-5
    lin, ev_lin = cs_run(fmus["force", version], version, "force", u, dt, unilateral=False)
    uni, ev_uni = cs_run(fmus["force", version], version, "force", u, dt, unilateral=True)
    assert not ev_lin and not ev_uni
    assert lin[:, REAL.index("N_L")].min() > 0 and lin[:, REAL.index("N_R")].min() > 0
    assert np.array_equal(lin, uni)


def test_the_law_without_lift_off_is_the_linear_fmu(fmus):
    """The reference's equations checked where no event hides an error: the shallow pulse,
    the linear FMU (unilateral = false) within 1e-9 of the peak of the law's solve_ivp."""
    dt = 1e-3
    t, u = force_inputs(dt, 0.3 * DEPTH)
    y, ev = cs_run(fmus["force", 2], 2, "force", u, dt, unilateral=False)
    ref, ref_ev = reference(Law(P, lambda tt: q_pulse(tt, 0.3 * DEPTH)), PULSE, t)
    assert not ev and not ref_ev
    for i, n in enumerate(REAL[:10]):
        err = np.abs(y[:, i] - ref[:, i]).max()
        assert err <= 1e-9 * np.abs(ref[:, i]).max(), (n, err)


@pytest.mark.parametrize("version", VERSIONS)
def test_linear_model_pulls_on_the_rail(fmus, version):
    """unilateral = false over the lifting pulse: N_L goes negative, transmitted as it is,
    no event, both contacts reported closed (the linear law's reference)."""
    dt = 1e-3
    t, u = force_inputs(dt, DEPTH)
    y, ev = cs_run(fmus["force", version], version, "force", u, dt, unilateral=False)
    i = REAL.index("N_L")
    assert y[:, i].min() < 0 and not ev
    assert np.array_equal(y[:, REAL.index("F_L")], y[:, i])
    assert np.all(y[:, len(REAL):len(REAL) + 2] == 1) and np.all(y[:, len(REAL) + 2:] == 0)


# ---- the motion-coupled wheelset ---------------------------------------------------------------
LIFT = (0.02, 0.04, 0.06)   # s: w_L rises at LIFT_RATE, holds, falls back (kinks on the grid)
LIFT_RATE = 4.0             # m/s


def w_body(t: float) -> tuple[np.ndarray, np.ndarray]:
    a, b, c = LIFT
    if a <= t < b:
        wl, dwl = LIFT_RATE * (t - a), LIFT_RATE
    elif b <= t < c:
        wl, dwl = LIFT_RATE * (c - t), -LIFT_RATE
    else:
        wl, dwl = 0.0, 0.0
    return np.array([wl, 0.0]), np.array([dwl, 0.0])


@pytest.mark.parametrize("dt", (1e-4, 1e-2))
def test_cs_spring_wheelset_lifted_by_the_body_as_solve_ivp(fmus, dt):
    """w_L rises 80 mm in 20 ms and comes back: the left spring pulls the wheel off the rail.
    The FMU's inputs w_k = w(t_k), dw_k the ramp's rate over the step (continuous, no jump)."""
    t = np.arange(int(round(T_END / dt)) + 1) * dt
    u = np.zeros((len(t), len(SPRING_WHEELSET_INPUTS)))
    for k, tk in enumerate(t):
        w, _ = w_body(tk)
        _, dw = w_body(tk + 0.25 * dt)
        u[k, 0:2], u[k, 4:6] = w, dw
    params = {**P, **SPRINGS}
    law = Law(P, None, SPRINGS, w_body)
    ref, ref_ev = reference(law, LIFT, t)
    assert any(not e[2] for e in ref_ev) and any(e[2] for e in ref_ev)
    runs = {v: cs_run(fmus["spring", v], v, "spring", u, dt, params=params) for v in VERSIONS}
    for v in VERSIONS:
        assert_like(*runs[v], ref, ref_ev, f"spring dt={dt} FMI {v}")
    assert np.array_equal(runs[2][0], runs[3][0]) and runs[2][1] == runs[3][1]


# ---- model exchange ----------------------------------------------------------------------------
@pytest.mark.parametrize("version", VERSIONS)
def test_me_with_the_fmus_event_indicators_as_solve_ivp(fmus, version):
    """solve_ivp (DOP853, rtol 1e-12) on the FMU's derivatives with its event indicators zN_L,
    zN_R as event functions; at each zero the state just past it handed back, then event mode
    (the FMU switches the contact), the pulse's edges as time events: the states at the grid
    within 1e-7 of their peak and the event times within 1e-7 s of the law's reference."""
    s = Wheelset(fmus["force", version], version, "me")
    s.input_names = WHEELSET_INPUTS
    s.start(True, P, np.r_[q_pulse(0.0, DEPTH), 0, 0, 0, 0])
    f = s.fmu
    grid = np.arange(int(round(T_END / 1e-3)) + 1) * 1e-3
    xs = np.full((len(grid), 4), np.nan)
    plan = [(t_seg, t_end, lambda t_seg=t_seg: s.set(["Q_L", "Q_R"], q_pulse(t_seg, DEPTH)))
            for t_seg, t_end in ((0.0, PULSE[0]), (PULSE[0], PULSE[1]), (PULSE[1], T_END))]

    def record(k, x):
        xs[k] = x

    integrate_with_events(f, version, 4, 2, plan, grid, record)
    ev = s.events()
    f.terminate()
    f.freeInstance()
    ref, ref_ev = reference(Law(P, lambda tt: q_pulse(tt, DEPTH)), PULSE, grid)
    for j in range(4):
        assert np.abs(xs[:, j] - ref[:, j]).max() <= 1e-7 * np.abs(ref[:, j]).max(), j
    assert [e[1:] for e in ev] == [e[1:] for e in ref_ev], (ev, ref_ev)
    assert max(abs(a[0] - b[0]) for a, b in zip(ev, ref_ev)) <= 1e-7


# ---- FMU states, the C host's sanitizer build, fmpy validate ----------------------------------
@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_state_carries_the_contact_set(fmus, version):
    """A state saved while the left wheel flies: the run continued from it (set back in the
    same instance, and deserialized into a fresh one) repeats the original bit for bit."""
    dt = 1e-3
    _, u = force_inputs(dt, DEPTH)
    k_save = 30   # lifted since 21.2 ms

    def run(inst, k0, k1):
        y = []
        for k in range(k0, k1):
            inst.set(inst.input_names, u[k])
            y.append(inst.outputs())
            inst.fmu.doStep(k * dt, dt)
        return np.array(y)

    def fresh():
        s = Wheelset(fmus["force", version], version)
        s.input_names = WHEELSET_INPUTS
        s.start(True, P, u[0])
        return s

    a = fresh()
    run(a, 0, k_save)
    state = a.fmu.getFMUState()
    blob = a.fmu.serializeFMUState(state)
    y1 = run(a, k_save, len(u) - 1)
    i = len(REAL)   # contact_L
    assert y1[0, i] == 0 and y1[:, i].max() == 1 and y1[-1, i + 2] >= 2   # lands, lifts again
    a.fmu.setFMUState(state)
    assert np.array_equal(run(a, k_save, len(u) - 1), y1)
    b = fresh()
    b.fmu.setFMUState(b.fmu.deserializeFMUState(blob))
    assert np.array_equal(run(b, k_save, len(u) - 1), y1)
    for s in (a, b):
        s.fmu.terminate()
        s.fmu.freeInstance()


@pytest.mark.needs_tool("gcc")
@pytest.mark.parametrize("version", VERSIONS)
def test_sanitizer_build_clean_over_the_lift_off(fmus, tmp_path, version):
    """The FMU's sources and plate3dof's C host built with gcc -fsanitize=address,undefined:
    the force pulse at dt 1e-2 and 1e-3, plain and with the host's state check (get/set/
    serialize bit for bit) while the wheel flies and bounces, exit 0 without a sanitizer
    report, leak checking on; the results those of the fmpy run (held to solve_ivp above)."""
    from host_support import HostFmu, read_csv, run_host, sanitized_host, write_inputs

    fmu = HostFmu.read(fmus["force", version], tmp_path / "unzipped")
    lib, exe, env = sanitized_host(fmus["force", version], tmp_path, fmu.model_identifier)
    for dt in (1e-2, 1e-3):
        _, u = force_inputs(dt, DEPTH)
        csv = tmp_path / f"asan_{dt}.csv"
        args = fmu.args(dt=dt, steps=len(u) - 1, params={**P, "unilateral": True},
                        inputs=WHEELSET_INPUTS, outputs=REAL, bool_outputs=DISCRETE[:2],
                        input_file=write_inputs(tmp_path / f"asan_{dt}.in", u), csv=csv)
        args[args.index("--lib") + 1] = str(lib)
        for extra in ([], ["--check", "state"]):
            r = run_host(exe, [*args, *extra], env=env)
            assert r.returncode == 0, (dt, extra, r.stderr[-4000:])
            for marker in ("AddressSanitizer", "LeakSanitizer", "runtime error:"):
                assert marker not in r.stderr, (dt, extra, r.stderr[-4000:])
        _, y = read_csv(csv)
        ref, ev = cs_run(fmus["force", version], version, "force", u, dt)
        host_ev = [(float(g.group(1)), g.group(2), g.group(3) == "closes")
                   for g in map(EVENT.search, r.stderr.splitlines()) if g]
        assert np.array_equal(y[:, 1:], ref[:, :len(REAL) + 2]) and host_ev == ev


@pytest.mark.parametrize("kind", ("force", "spring"))
@pytest.mark.parametrize("version", VERSIONS)
def test_fmpy_validate_clean(fmus, kind, version):
    from fmpy.validation import validate_fmu

    assert validate_fmu(fmus[kind, version]) == []


@pytest.mark.parametrize("version", VERSIONS)
def test_me_directional_derivatives_with_the_left_wheel_lifted(fmus, version):
    """Model exchange on a state of the pulse's flight (the law's, at 30 ms; the event
    iteration lifts the left wheel): the directional derivatives of ddz, ddtheta, F_L, F_R
    on the states and the inputs are central finite differences of the FMU's own derivatives
    and outputs (the set's model is affine: they agree to rounding), the lifted wheel's rail
    and F_L no longer in them."""
    grid = np.array([0.0, 0.03])
    ref, _ = reference(Law(P, lambda tt: q_pulse(tt, DEPTH)), PULSE, grid)
    x0 = ref[1, :4]
    u0 = np.r_[q_pulse(0.03, DEPTH), 1e-6, -2e-6, 0.01, -0.02]
    s = Wheelset(fmus["force", version], version, "me")
    s.input_names = WHEELSET_INPUTS
    s.start(True, P, u0)
    f = s.fmu
    while (f.newDiscreteStates() if version == 2 else f.updateDiscreteStates())[0]:
        pass
    f.enterContinuousTimeMode()
    f.setTime(0.03)
    x = (ctypes.c_double * 4)(*x0)
    f.setContinuousStates(x, 4)
    f.enterEventMode()
    while (f.newDiscreteStates() if version == 2 else f.updateDiscreteStates())[0]:
        pass
    f.enterContinuousTimeMode()
    assert list(f.getBoolean([s.vr["contact_L"], s.vr["contact_R"]])) == [False, True]
    unknowns = ("ddz", "ddtheta", "F_L", "F_R")
    names = ("z", "theta", "dz", "dtheta", *WHEELSET_INPUTS)

    def values(xv, uv):
        f.setContinuousStates((ctypes.c_double * 4)(*xv), 4)
        s.set(WHEELSET_INPUTS, uv)
        return s.get(unknowns)

    for k, n in enumerate(names):
        xp, xm, up, um = x0.copy(), x0.copy(), u0.copy(), u0.copy()
        scale = max(abs(x0[k]) if k < 4 else abs(u0[k - 4]), 1e-3)
        eps = 1e-6 * scale
        if k < 4:
            xp[k] += eps
            xm[k] -= eps
        else:
            up[k - 4] += eps
            um[k - 4] -= eps
        fd = (values(xp, up) - values(xm, um)) / (2 * eps)
        values(x0, u0)
        vr = [s.vr[m] for m in unknowns]
        d = np.array(f.getDirectionalDerivative(vr, [s.vr[n]], [1.0]) if version == 2 else
                     f.getDirectionalDerivative(vr, [s.vr[n]], [1.0], len(vr)))
        big = max(np.abs(fd).max(), 1.0)
        assert np.abs(d - fd).max() <= 1e-6 * big, (n, d, fd)
        if n in ("r_L", "dr_L"):
            assert np.all(d == 0), (n, d)
    f.terminate()
    f.freeInstance()


def _fnv1a(data: bytes) -> int:
    """instance.c's checksum of a serialized state (64-bit FNV-1a)"""
    h = 14695981039346656037
    for b in data:
        h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


@pytest.mark.parametrize("version", VERSIONS)
def test_forged_contact_state_refused(fmus, version):
    """The serialized states before and after the left wheel lifts differ in its contact flag:
    with that flag set to 2 (the checksum fixed up, so only model_check_data can tell) the state
    is refused with the reason; the instance goes on."""
    import struct

    dt = 1e-3
    _, u = force_inputs(dt, DEPTH)
    s = Wheelset(fmus["force", version], version)
    s.input_names = WHEELSET_INPUTS
    s.start(True, P, u[0])
    f = s.fmu
    blobs = []
    for k in range(23):   # the wheel lifts at 21.2 ms
        if k in (21, 22):
            blobs.append(bytes(f.serializeFMUState(f.getFMUState())))
        s.set(WHEELSET_INPUTS, u[k])
        f.doStep(k * dt, dt)
    before, after = blobs
    one, zero = struct.pack("<i", 1), struct.pack("<i", 0)
    cands = [i for i in range(len(before) - 4)
             if before[i:i + 4] == one and after[i:i + 4] == zero]
    assert len(cands) == 1
    header = 4 + 4 + 8 + 4 + 4 + 64   # instance.h: tag, version, size, type, fmiVersion, token
    forged = bytearray(after)
    forged[cands[0]:cands[0] + 4] = struct.pack("<i", 2)
    # format 3: the checksum covers the header (its checksum field as 0) and the body
    forged[header:header + 8] = bytes(8)
    forged[header:header + 8] = struct.pack("<Q", _fnv1a(bytes(forged)))
    n_before = len(s.logs.errors())
    with pytest.raises(Exception):
        f.deserializeFMUState(bytes(forged))
    msgs = s.logs.errors()[n_before:]
    assert any("contact flag of wheel L is 2" in m for m in msgs), msgs
    s.set(WHEELSET_INPUTS, u[23])
    f.doStep(23 * dt, dt)
    f.terminate()
    f.freeInstance()
