"""Lift-off (issue 19): simulate_exact(unilateral=True) against an independent reference.

The reference is scipy's solve_ivp (DOP853, rtol 1e-12) on the piecewise-linear equations written
here from the contact law of docs/model.md ("Lift-off"), not from the library:

    M qdd = sum_j F_j g_j - m g e_w,   F_j = max(0, Q_j),
    Q_j = Q0_j - k_j (g_j . q - h_j) - b_j (g_j . qd - dh_j),

with terminal events at the zeros of Q_j (restart there), and at a step J of h the damper
impulse b_j max(J_j, 0) g_j (a pulling impulse is not transmitted). M, g_j, Q0_j come from the
parameters by the formulas of docs/model.md, computed in this file.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from scipy.integrate import solve_ivp

from plate3dof import PlateParams, lab_plate, simulate_exact
from plate3dof.params import ParameterError
from plate3dof.stepper import StepperState
from plate3dof.unilateral import ZenoError


# --- the reference, from the law ----------------------------------------------------------------
class Law:
    def __init__(self, p: PlateParams):
        ex, ey = p.ex, p.ey
        lx = [p.lx1, p.lx2, p.lx3, p.lx4]
        ly = [p.ly1, p.ly2, p.ly3, p.ly4]
        x = np.array([lx[0] - ex, -(lx[1] + ex), -(lx[2] + ex), lx[3] - ex])
        y = np.array([ly[0] - ey, ly[1] - ey, -(ly[2] + ey), -(ly[3] + ey)])
        self.g_rows = np.array([[1.0, -y[j], x[j]] for j in range(4)])          # (4, 3)
        self.k = np.array([p.k1, p.k2, p.k3, p.k4])
        self.b = np.array([p.b1, p.b2, p.b3, p.b4])
        self.M = np.array([[p.m, 0, 0], [0, p.Jx, -p.Dxy], [0, -p.Dxy, p.Jy]])
        self.Minv = np.linalg.inv(self.M)
        self.weight = np.array([p.m * p.g, 0.0, 0.0])
        K = sum(self.k[j] * np.outer(self.g_rows[j], self.g_rows[j]) for j in range(4))
        q_s = np.linalg.solve(K, -self.weight)
        self.Q0 = -self.k * (self.g_rows @ q_s)

    def Q(self, s, h):
        return self.Q0 - self.k * (self.g_rows @ s[:3] - h) - self.b * (self.g_rows @ s[3:])

    def qdd(self, s, h):
        F = np.maximum(0.0, self.Q(s, h))
        return self.Minv @ (self.g_rows.T @ F - self.weight)

    def run(self, h_grid: np.ndarray, dt: float, s0=None, h_before=None):
        """Heights held constant between grid points (steps at grid points). Returns states on
        the grid (right-continuous) and the events [(t, j, closing)]."""
        N = len(h_grid)
        t_grid = dt * np.arange(N)
        s = np.zeros(6) if s0 is None else np.array(s0, float)
        h_prev = np.zeros(4) if h_before is None else np.asarray(h_before, float)
        closed = self.Q(s, h_prev) >= 0
        events, out, switched = [], np.empty((N, 6)), {}
        breaks = [0] + [k for k in range(1, N) if np.any(h_grid[k] != h_grid[k - 1])] + [N - 1]
        for a, b in zip(breaks[:-1], breaks[1:]):
            hk = h_grid[a]
            J = hk - h_prev
            s = s.copy()
            s[3:] += self.Minv @ (self.g_rows.T @ (self.b * np.maximum(J, 0.0)))
            h_prev = hk
            Q = self.Q(s, hk)
            for j in range(4):
                if (Q[j] > 0) != closed[j] and Q[j] != 0:
                    closed[j] = Q[j] > 0
                    events.append((t_grid[a], j, bool(closed[j])))
            out[a] = s
            t, t_end = t_grid[a], t_grid[b]
            while t < t_end:
                fns = []
                for j in range(4):
                    def ev(tt, ss, j=j):
                        return self.Q(ss, hk)[j]
                    ev.terminal, ev.direction = True, (-1.0 if closed[j] else 1.0)
                    fns.append(ev)
                sel = (t_grid > t) & (t_grid <= t_end)
                # atol 1e-16: with 1e-15 a plate whose velocity passes near zero gave the
                # reference itself an error of 1.2e-9 of the peak (seed 3910267), 1e-12 with 1e-16
                sol = solve_ivp(lambda tt, ss: np.concatenate([ss[3:], self.qdd(ss, hk)]),
                                (t, t_end), s, method="DOP853", rtol=1e-12, atol=1e-16,
                                events=fns, dense_output=True)
                assert sol.success, sol.message
                t_stop = sol.t[-1]
                keep = sel & (t_grid <= t_stop)
                if np.any(keep):
                    out[keep] = sol.sol(t_grid[keep]).T
                s = sol.y[:, -1]
                if sol.status == 1:   # an event: switch the element(s) that fired, and any
                    Q = self.Q(s, hk)  # other whose Q_j crossed at the same instant
                    for j in range(4):
                        if switched.get(j) == t_stop:
                            continue     # switched at this instant already (a pair of events)
                        if len(sol.t_events[j]) or ((Q[j] > 0) != closed[j] and Q[j] != 0):
                            closed[j] = not closed[j]
                            switched[j] = t_stop
                            events.append((float(t_stop), j, bool(closed[j])))
                t = t_stop
            out[b] = s
        return out, sorted(events)

    def outputs(self, s, h):
        """w, phi_x, phi_y, dw, ..., Q_j, F_j, ddw on the grid."""
        Q = np.array([self.Q(si, hi) for si, hi in zip(s, h)])
        qdd = np.array([self.qdd(si, hi) for si, hi in zip(s, h)])
        return {"q": s[:, :3], "dq": s[:, 3:], "Q": Q, "F": np.maximum(Q, 0.0), "ddq": qdd}


def library_outputs(r):
    return {"q": np.column_stack([r["w"], r["phi_x"], r["phi_y"]]),
            "dq": np.column_stack([r["dw"], r["dphi_x"], r["dphi_y"]]),
            "Q": np.column_stack([r[f"Q{j}"] for j in range(1, 5)]),
            "F": np.column_stack([r[f"F{j}"] for j in range(1, 5)]),
            "ddq": np.column_stack([r["ddw"], r["ddphi_x"], r["ddphi_y"]])}


def assert_matches_reference(p, h, dt, s0=None, h_before=None, lever=0.5):
    law = Law(p)
    s_ref, ev_ref = law.run(h, dt, s0, h_before)
    state = None if s0 is None else StepperState(np.array(s0, float), np.array(h_before, float))
    r = simulate_exact(p, h, np.zeros_like(h), dt, state=state, unilateral=True)
    lib, ref = library_outputs(r), law.outputs(s_ref, h)
    for name in ref:
        scale = np.array([1.0, lever, lever]) if name in ("q", "dq", "ddq") else 1.0
        peak = np.max(np.abs(ref[name] * scale))
        err = np.max(np.abs((lib[name] - ref[name]) * scale))
        assert err <= 1e-9 * peak, (name, err, peak)
    ev_lib = [(e.t, e.element, e.closing) for e in r.events]
    for j in range(4):   # per support: the same openings and closings at the same times
        mine = [(t, c) for t, jj, c in ev_lib if jj == j]
        theirs = [(t, c) for t, jj, c in ev_ref if jj == j]
        assert [c for _, c in mine] == [c for _, c in theirs], (j, mine, theirs)
        assert np.max(np.abs(np.array([t for t, _ in mine]) - [t for t, _ in theirs]),
                      initial=0.0) <= 1e-9, (j, mine, theirs)
    # flight times and lift-off counts from the reference's events
    flight, lifts = np.zeros(4), np.zeros(4)
    opened = {}
    t_end = dt * (len(h) - 1)
    closed0 = law.Q(np.zeros(6) if s0 is None else np.asarray(s0), np.zeros(4) if h_before is None
                    else np.asarray(h_before)) >= 0
    for j in range(4):
        if not closed0[j]:
            opened[j] = 0.0
    for t, j, closing in ev_ref:
        if closing:
            flight[j] += t - opened.pop(j)
        else:
            opened[j] = t
            lifts[j] += 1
    for j, t0 in opened.items():
        flight[j] += t_end - t0
    assert np.allclose([r[f"t_flight{j}"][-1] for j in range(1, 5)], flight, rtol=0, atol=1e-9)
    assert [r[f"n_liftoff{j}"][-1] for j in range(1, 5)] == list(lifts)
    return r, ev_ref


def drop(N: int, k_drop: int, j: int, depth: float, k_back: int | None = None) -> np.ndarray:
    h = np.zeros((N, 4))
    h[k_drop:, j] = -depth
    if k_back is not None:
        h[k_back:, j] = 0.0
    return h


# --- scenarios ---------------------------------------------------------------------------------
def test_lab_plate_over_a_drop_opens_one_support():
    """M3 (one corner loaded), support 1 drops 10 mm at 0.1 s (Q0_1 / k_1 = 6.9 mm): it opens,
    flies, lands; the rebound then opens support 3 once."""
    p = lab_plate("M3")
    h = drop(601, 100, 0, 0.010)
    r, ev = assert_matches_reference(p, h, 1e-3)
    assert ev[0][:3] == (pytest.approx(0.1), 0, False)      # opens at once at the drop
    assert r["n_liftoff1"][-1] == 1 and r["t_flight1"][-1] > 0.005


def test_drop_and_back_up_pushes_through_the_damper():
    """Support 2 drops 8 mm and the rail comes back up 30 ms later under the flying support:
    the pushing impulse acts (the law passes positive impulses)."""
    p = lab_plate("M5")
    h = drop(401, 50, 1, 0.008, k_back=60)
    assert_matches_reference(p, h, 1e-3)


def test_plate_released_above_its_supports_falls_lands_settles():
    """At rest 20 mm above supports held low: free fall, landing on all four, a bounce, and it
    settles on the supports at w = -20 mm."""
    p = lab_plate("M2")
    H = 0.02
    h = np.full((1201, 4), -H)
    r, ev = assert_matches_reference(p, h, 1e-3, s0=np.zeros(6), h_before=np.full(4, -H))
    assert len(ev) >= 4
    assert r["w"][-1] == pytest.approx(-H, abs=1e-5)
    assert all(r[f"contact{j}"][-1] == 1.0 for j in range(1, 5))


SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(seed=st.integers(0, 2 ** 31 - 1), support=st.integers(0, 3),
       depth_factor=st.floats(1.2, 6.0), k_drop=st.integers(1, 40), damped=st.booleans(),
       back_after=st.one_of(st.none(), st.integers(5, 60)))
def test_random_asymmetric_plates_and_drops(seed, support, depth_factor, k_drop, damped,
                                            back_after):
    """Drops of 1.2-6 static deflections, damped or not, the rail coming back up or not."""
    rng = np.random.default_rng(seed)
    p = PlateParams.from_supports(m=rng.uniform(30, 70), Jx=rng.uniform(0.8, 2.0),
                                  Jy=rng.uniform(2.0, 5.0), Dxy=rng.uniform(-0.2, 0.2),
                                  ex=rng.uniform(-0.06, 0.06), ey=rng.uniform(-0.04, 0.04),
                                  lx=rng.uniform(0.35, 0.55, 4), ly=rng.uniform(0.2, 0.3, 4),
                                  k=rng.uniform(1.5e4, 3e4, 4),
                                  b=rng.uniform(50, 250, 4) if damped else 0.0)
    law = Law(p)
    depth = depth_factor * law.Q0[support] / law.k[support]
    h = drop(301, k_drop, support, depth,
             k_back=None if back_after is None else k_drop + back_after)
    assert_matches_reference(p, h, 1e-3)


# --- closed forms --------------------------------------------------------------------------------
def test_all_open_is_free_fall():
    """Supports far below: w = -g t^2 / 2 from rest, angles stay, accelerations -g, 0, 0."""
    p = lab_plate("M5")
    N, dt = 101, 1e-3
    h = np.full((N, 4), -1.0)
    r = simulate_exact(p, h, np.zeros_like(h), dt, state=StepperState(np.zeros(6), h[0]),
                       unilateral=True)
    t = r.t
    assert np.all(r["contact1"] == 0) and not r.events
    assert np.max(np.abs(r["w"] + p.g * t ** 2 / 2)) <= 1e-14
    assert np.max(np.abs(r["dw"] + p.g * t)) <= 1e-14
    for name in ("phi_x", "phi_y", "dphi_x", "dphi_y", "ddphi_x", "ddphi_y"):
        assert np.max(np.abs(r[name])) <= 1e-15, name
    assert np.allclose(r["ddw"], -p.g, rtol=0, atol=1e-13)
    assert np.allclose(r["t_flight3"], t, rtol=0, atol=1e-15)


def test_symmetric_plate_dropped_squarely_lands_when_free_fall_predicts():
    """M0 at rest H above its supports: Q_j(t) = Q0 - k (H - g t^2/2) + b g t = 0 with
    Q0 = m g / 4: all four close at that instant (to 1e-12 s), none before."""
    p = lab_plate("M0")
    H, dt = 0.02, 1e-3
    h = np.full((301, 4), -H)
    r = simulate_exact(p, h, np.zeros_like(h), dt, state=StepperState(np.zeros(6), h[0]),
                       unilateral=True)
    k, b, g, Q0 = p.k1, p.b1, p.g, p.m * p.g / 4
    t_land = (-b * g + np.sqrt((b * g) ** 2 - 2 * k * g * (Q0 - k * H))) / (k * g)
    first = r.events[:4]
    assert sorted(e.element for e in first) == [0, 1, 2, 3] and all(e.closing for e in first)
    assert max(abs(e.t - t_land) for e in first) <= 1e-12
    assert max(abs(r[name]).max() for name in ("phi_x", "phi_y")) <= 1e-15


# --- the linear model when nothing opens ------------------------------------------------------------
@pytest.mark.parametrize("case", ["M0", "M1", "M3", "M5"])
def test_no_lift_off_bit_identical_to_linear(case):
    """Pushing steps small enough that every Q_j stays positive: the same numbers, bit for bit."""
    p = lab_plate(case)
    N, dt = 801, 1e-3
    h = np.zeros((N, 4))
    h[0:, 0] += 0.001
    h[120:, 2] += 0.0015
    h[300:] += 0.0005
    lin = simulate_exact(p, h, np.zeros_like(h), dt)
    uni = simulate_exact(p, h, np.zeros_like(h), dt, unilateral=True)
    assert np.all(np.column_stack([lin[f"Q{j}"] for j in range(1, 5)]) > 0)
    assert np.array_equal(lin.y, uni.y) and np.array_equal(lin.s, uni.s)
    assert not uni.events and np.all(uni["t_flight1"] == 0)


def test_linear_default_unchanged_and_flag_checked():
    p = lab_plate("M0")
    h = drop(101, 10, 0, 0.02)
    lin = simulate_exact(p, h, np.zeros_like(h), 1e-3)
    assert lin.extra == {} and lin.events == ()
    assert np.min(lin["Q1"]) < 0   # the linear model pulls: the case the law is for
    with pytest.raises(ParameterError, match="jump_rule"):
        simulate_exact(p, h, np.zeros_like(h), 1e-3, unilateral=True, jump_rule=False)
    with pytest.raises(ParameterError, match="zeno_tol"):
        simulate_exact(p, h, np.zeros_like(h), 1e-3, unilateral=True, zeno_tol=-1.0)


# --- the Zeno rule ---------------------------------------------------------------------------------
def test_zeno_rule_excursions_inside_the_gate_are_ignored():
    """Scale a push so that the linear model's min Q_j passes zero by half the gate
    tol = zeno_tol max Q0: no event, bit for bit the linear run; by twice the gate: events.
    The linear minimum is read on a 100 times finer grid (the linear run is exact on any grid;
    its sampled minimum is then within 1e-4 N of the true one, the gate is 1.5e-3 N)."""
    p = lab_plate("M3")
    T, dt, fine = 0.3, 1e-3, 1e-5
    Q0 = Law(p).Q0
    zeno_tol = 1e-5
    tol = zeno_tol * np.max(np.abs(Q0))
    hf = np.zeros((int(round(T / fine)) + 1, 4))
    hf[:, 0] = 1.0                          # unit push under support 1 at t = 0
    lin_f = simulate_exact(p, hf, np.zeros_like(hf), fine)
    dyn = np.column_stack([lin_f[f"Q{j}"] for j in range(1, 5)]) - Q0   # per metre of push
    for x, expect_events in ((0.5 * tol, False), (2.0 * tol, True)):
        # the push a at which min over t, j of (Q0 + a dyn) is -x
        with np.errstate(divide="ignore"):
            a = float(np.min(np.where(dyn < 0, (Q0 + x) / -dyn, np.inf)))
        h = np.zeros((int(round(T / dt)) + 1, 4))
        h[:, 0] = a
        lin = simulate_exact(p, h, np.zeros_like(h), dt)
        uni = simulate_exact(p, h, np.zeros_like(h), dt, unilateral=True, zeno_tol=zeno_tol)
        if expect_events:
            assert uni.events and not uni.events[0].closing
        else:
            assert not uni.events and np.array_equal(lin.y, uni.y)


def test_zeno_rule_event_budget():
    """A step with more events than max_events raises ZenoError (the landing and bounces of a
    released plate inside one long step)."""
    p = lab_plate("M0")
    H = 0.02
    h = np.full((2, 4), -H)
    with pytest.raises(ZenoError, match="max_events = 2"):
        simulate_exact(p, h, np.zeros_like(h), 0.5, state=StepperState(np.zeros(6), h[0]),
                       unilateral=True, max_events=2)


# --- the wagon's wheels on their rails -----------------------------------------------------------------
def test_wagon_wheel_lifts_off_a_dipped_joint_like_the_reference():
    """The wagon (7 DOF) at 160 km/h over a dipped joint of the left rail (3 mm over 1 m down,
    1 m up): the front left wheel lifts off. Reference: solve_ivp step by step on the same
    first-order-hold rails, M qdd = f_g + sum_springs F_e c_e + sum_wheels max(0, N_i) c_i with
    the elements' static loads from the statics solved here."""
    from plate3dof.profiles.base import Vehicle
    from plate3dof.profiles.obstacles import ObstacleCourse
    from plate3dof.vehicle_system import simulate_vehicle, wagon_system

    vs = wagon_system()
    p = vs.plate
    v = 160 / 3.6
    geom = dict(lx=tuple(getattr(p, f"lx{j}") for j in range(1, 5)),
                ly=tuple(getattr(p, f"ly{j}") for j in range(1, 5)))
    course = ObstacleCourse.parse(Vehicle(v=v, **geom), "ramp(x=10, height=-0.003, length=1, "
                                  "side=left); ramp(x=11, height=0.003, length=1, side=left)")
    dt = 5e-4
    t = dt * np.arange(int(round(0.34 / dt)) + 1)        # the front wheelset's passage
    r, dr = course.h(t), course.dh(t)
    res = simulate_vehicle(vs, r, dr, dt, unilateral=True)
    assert res["n_liftoff1"][-1] >= 1 and res["t_flight1"][-1] > 0

    # the reference, from the law
    n = vs.n
    springs = [(vs.spring_rows[j], p.k[j], p.b[j], None) for j in range(4)]
    kc, bc = vs.contact_kb
    wheels = [(vs.contact_rows[i], kc[i], bc[i], i) for i in range(4)]
    K = sum(k * np.outer(c, c) for c, k, _, _ in springs + wheels)
    q_s = np.linalg.solve(K, vs.gravity)
    F0 = [-k * (c @ q_s) for c, k, _, _ in springs + wheels]
    Minv = np.linalg.inv(vs.M)

    def forces(s, rr, drr):
        f = vs.gravity.copy()
        for (c, k, b, i), f0 in zip(springs + wheels, F0):
            rel = 0.0 if i is None else rr[i]
            drel = 0.0 if i is None else drr[i]
            F = f0 - k * (c @ s[:n] - rel) - b * (c @ s[n:] - drel)
            f = f + (F if i is None else max(0.0, F)) * c
        return f

    def N(s, rr, drr):
        return np.array([f0 - k * (c @ s[:n] - rr[i]) - b * (c @ s[n:] - drr[i])
                         for (c, k, b, i), f0 in zip(wheels, F0[4:])])

    s = np.zeros(2 * n)
    r_end = np.zeros(4)
    ref = np.empty((len(t), 2 * n))
    t_events = []
    for k in range(len(t)):
        J = r[k] - r_end
        s = s.copy()
        s[n:] += Minv @ sum(b * max(J[i], 0.0) * c for c, _, b, i in wheels)
        ref[k] = s
        if k == len(t) - 1:
            break
        rk, drk = r[k], dr[k]
        closed = N(s, rk, drk) >= 0
        tt = t[k]
        while tt < t[k + 1]:
            evs = []
            for i in range(4):
                def ev(x, y, i=i):
                    return N(y, rk + drk * (x - t[k]), drk)[i]
                ev.terminal, ev.direction = True, (-1.0 if closed[i] else 1.0)
                evs.append(ev)
            sol = solve_ivp(lambda x, y: np.concatenate([y[n:], Minv @ forces(
                y, rk + drk * (x - t[k]), drk)]), (tt, t[k + 1]), s, method="DOP853",
                rtol=1e-12, atol=1e-16, events=evs)
            s, tt = sol.y[:, -1], sol.t[-1]
            for i in range(4):
                if len(sol.t_events[i]):
                    closed[i] = not closed[i]
                    t_events.append((float(sol.t_events[i][0]), i))
        r_end = rk + drk * dt
    for name, sl in (("q", slice(0, n)), ("qd", slice(n, 2 * n))):
        peak = np.max(np.abs(ref[:, sl]), axis=0)
        err = np.max(np.abs(res.s[:, sl] - ref[:, sl]), axis=0)
        assert np.all(err <= 1e-9 * peak + 1e-300), (name, err / peak)
    F_ref = np.array([np.maximum(N(si, ri, dri), 0.0) for si, ri, dri in zip(ref, r, dr)])
    F_lib = np.column_stack([res[f"F{i}"] for i in range(1, 5)])
    assert np.max(np.abs(F_lib - F_ref)) <= 1e-9 * np.max(F_ref)
    lib_events = sorted((e.t, e.element) for e in res.events)
    assert [i for _, i in lib_events] == [i for _, i in sorted(t_events)]
    assert np.max(np.abs(np.array([x for x, _ in lib_events]) - [x for x, _ in sorted(t_events)])) <= 1e-9


def test_wagon_without_lift_off_bit_identical():
    """Steps up of the rails (pushing: their impulses act in both models) small enough that
    every wheel keeps contact: the unilateral run is the linear one, bit for bit."""
    from plate3dof.vehicle_system import simulate_vehicle, wagon_system

    vs = wagon_system()
    dt = 5e-4
    r = np.zeros((801, 4))
    r[100:, 0] += 2e-5
    r[300:, 2] += 3e-5
    lin = simulate_vehicle(vs, r, np.zeros_like(r), dt)
    uni = simulate_vehicle(vs, r, np.zeros_like(r), dt, unilateral=True)
    assert 0.1 < max(lin[f"unloadN{i}"].max() for i in range(1, 5)) < 1.0
    assert not uni.events and np.array_equal(lin.y, uni.y) and np.array_equal(lin.s, uni.s)


# --- the CLI -------------------------------------------------------------------------------------------
def test_cli_run_unilateral(tmp_path, fmu_dir):
    """`plate3dof run --unilateral`: a 10 mm drop of support 1 at t0 (case E3, amplitude
    -0.01) on M3; the CSV has the contact columns, the events are printed, and the numbers are
    the library's unilateral run (and not the linear one); with --method fmu the same numbers
    through the source and plate FMUs."""
    import csv
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).with_name("plate3dof")
    out = tmp_path / "run.csv"
    args = [str(exe), "run", "--plate", "M3", "--source-set", "case=E3", "--source-set",
            "amplitude=-0.01", "--stop", "0.3", "--unilateral", "--out", str(out)]
    r = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "event: t = 0.000000000000 s: element 1 opens" in r.stdout
    with out.open(newline="") as f:
        rows = list(csv.reader(f))
    cols = {h: np.array([float(x[i]) for x in rows[1:]]) for i, h in enumerate(rows[0])
            if h != "warnings"}
    h = np.zeros((301, 4))
    h[:, 0] = -0.01
    lib = simulate_exact(lab_plate("M3"), h, np.zeros_like(h), 1e-3, unilateral=True)
    lin = simulate_exact(lab_plate("M3"), h, np.zeros_like(h), 1e-3)
    for name in ("w", "Q1", "F1", "contact1", "t_flight1", "n_liftoff3"):
        assert np.allclose(cols[name], lib[name], rtol=1e-12, atol=1e-15), name
    assert not np.allclose(cols["w"], lin["w"], rtol=1e-3, atol=0)
    out_fmu = tmp_path / "run_fmu.csv"
    r = subprocess.run(args[:-2] + ["--out", str(out_fmu), "--method", "fmu", "--fmu-dir",
                                    str(fmu_dir)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    with out_fmu.open(newline="") as f:
        rows = list(csv.reader(f))
    cols = {h: np.array([float(x[i]) for x in rows[1:]]) for i, h in enumerate(rows[0])
            if h not in ("warnings", "time")}
    for name in ("w", "Q1", "F1", "contact1", "t_flight1", "n_liftoff3"):
        assert np.allclose(cols[name], lib[name], rtol=1e-12, atol=1e-15), name


def test_events_do_not_depend_on_the_step():
    """The drop of the lab plate at dt = 1e-4, 1e-3, 1e-2 s: the same events to 1e-12 s and the
    same states at the common points (every 10 ms) to 1e-12 of their peak: the events are
    located inside the steps, not at communication points."""
    p = lab_plate("M3")
    runs = {}
    for dt in (1e-4, 1e-3, 1e-2):
        n = int(round(0.4 / dt))
        h = np.zeros((n + 1, 4))
        h[int(round(0.1 / dt)):, 0] = -0.010
        r = simulate_exact(p, h, np.zeros_like(h), dt, unilateral=True)
        every = int(round(1e-2 / dt))
        runs[dt] = (r.s[::every], [(e.element, e.closing, e.t) for e in r.events])
    s_ref, ev_ref = runs[1e-4]
    peak = np.max(np.abs(s_ref), axis=0)
    for dt, (s, ev) in runs.items():
        assert [e[:2] for e in ev] == [e[:2] for e in ev_ref], dt
        assert max(abs(a[2] - b[2]) for a, b in zip(ev, ev_ref)) <= 1e-12, dt
        assert np.all(np.abs(s - s_ref) <= 1e-12 * peak), (dt, np.max(np.abs(s - s_ref) / peak))


def test_undamped_release_conserves_energy():
    """Undamped, the contact force max(0, Q0_j - k_j delta_j) derives from the potential
    V_j = (Q0_j - k_j delta_j)^2 / (2 k_j) while compressed (0 beyond), so
    E = qd.M.qd / 2 + sum_j V_j + m g w stays constant through landings and lift-offs of an
    asymmetric plate released above its supports."""
    p = lab_plate("M5", damped=False)
    law = Law(p)
    H = 0.015
    h = np.full((1001, 4), -H)
    r = simulate_exact(p, h, np.zeros_like(h), 1e-3, state=StepperState(np.zeros(6), h[0]),
                       unilateral=True)
    assert sum(not e.closing for e in r.events) >= 2   # it lands, lifts again, lands ...
    q, qd = r.s[:, :3], r.s[:, 3:]
    delta = q @ law.g_rows.T - h
    comp = np.maximum(law.Q0 - law.k * delta, 0.0)
    E = (0.5 * np.einsum("ti,ij,tj->t", qd, law.M, qd) + np.sum(comp ** 2 / (2 * law.k), axis=1)
         + p.m * p.g * q[:, 0])
    assert np.max(np.abs(E - E[0])) <= 1e-10 * p.m * p.g * H
