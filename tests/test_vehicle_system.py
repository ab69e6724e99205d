"""The monolithic vehicle model (issue 18, item 1) against references that do not come from it:
the equations of motion written here from the spec (docs/vehicle_system.md) and integrated by
solve_ivp, the force and moment balance, an eigen-solution of this file's own linearisation,
the plate alone in the limit of rigid contact and massless wheelsets, and the rigid-body limit
of the frequency response."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import eigh

from plate3dof.linear_system import FOHStepper, march
from plate3dof.params import ParameterError
from plate3dof.simulate import simulate_exact
from plate3dof.vehicle_system import rail_vehicle, road_vehicle, simulate_vehicle, wagon_system
from plate3dof.vehicles import wagon, wagon_wheelsets
from plate3dof.wheelset import WheelsetModel, WheelsetParams

FRONT, REAR = (0, 3), (1, 2)   # (left, right) supports (and wheels) of each wheelset


def spec_rhs(p, front, rear, m_u=None):
    """The 7-DOF equations as the spec writes them, nothing taken from the library's matrices.
    x = (w, phi_x, phi_y, z1, theta1, z2, theta2, rates); inputs r, dr (4,) under the wheels."""
    M = np.array([[p.m, 0, 0], [0, p.Jx, -p.Dxy], [0, -p.Dxy, p.Jy]])
    x_, y_, k, b = p.x, p.y, p.k, p.b
    ws = (front, rear)

    def rhs(x, r, dr):
        q, qd = x[:7], x[7:]
        w, phx, phy = q[:3]
        dw, dphx, dphy = qd[:3]
        wj = w + x_ * phy - y_ * phx              # plate's support points (paper eq. 1)
        dwj = dw + x_ * dphy - y_ * dphx
        h, dh = np.zeros(4), np.zeros(4)
        acc = np.zeros(7)
        for i, (wsp, (L, R)) in enumerate(zip(ws, (FRONT, REAR))):
            z, th = q[3 + 2 * i: 5 + 2 * i]
            dz, dth = qd[3 + 2 * i: 5 + 2 * i]
            h[L], h[R] = z - wsp.y_L * th, z + wsp.y_R * th
            dh[L], dh[R] = dz - wsp.y_L * dth, dz + wsp.y_R * dth
        S = -k * (wj - h) - b * (dwj - dh)       # force of support j on the body
        F = np.array([S.sum(), -(y_ * S).sum(), (x_ * S).sum()])
        acc[:3] = np.linalg.solve(M, F)
        dQ = S        # Q_j - Q0_j = S_j (the plate's Q_j = Q0_j + S_j): the wheelset gets -S_j
        for i, (wsp, (L, R)) in enumerate(zip(ws, (FRONT, REAR))):
            z, th = q[3 + 2 * i: 5 + 2 * i]
            dz, dth = qd[3 + 2 * i: 5 + 2 * i]
            uL, uR = z - wsp.e0 * th, z + wsp.e0 * th
            duL, duR = dz - wsp.e0 * dth, dz + wsp.e0 * dth
            dNL = wsp.k_c * (r[L] - uL) + wsp.b_c * (dr[L] - duL)
            dNR = wsp.k_c * (r[R] - uR) + wsp.b_c * (dr[R] - duR)
            acc[3 + 2 * i] = (dNL + dNR - dQ[L] - dQ[R]) / wsp.m_ws
            acc[4 + 2 * i] = (-wsp.e0 * dNL + wsp.e0 * dNR + wsp.y_L * dQ[L] - wsp.y_R * dQ[R]) / wsp.J_ws
        return np.concatenate([qd, acc])

    return rhs


def ivp_piecewise_linear(rhs, x0, t, r, dr_jump=None):
    """solve_ivp (DOP853, rtol 1e-12) segment by segment, the input linear between samples."""
    out = [np.array(x0, float)]
    x = out[0]
    for k in range(len(t) - 1):
        slope = (r[k + 1] - r[k]) / (t[k + 1] - t[k])
        sol = solve_ivp(lambda tt, xx: rhs(xx, r[k] + slope * (tt - t[k]), slope), (t[k], t[k + 1]),
                        x, method="DOP853", rtol=1e-12, atol=1e-15)
        assert sol.success
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


def rail_track(t, v=80 / 3.6, wheelbase=9.0):
    """Two smooth rails (different on the two sides), the rear wheels see them wheelbase / v later."""
    def side(s, a, lam, ph):   # 0 before s = 0 (the wagon starts on level rails), then smooth
        return np.where(s > 0, a * np.sin(2 * np.pi * s / lam + ph) * (1 - np.exp(-(s / 3.0) ** 2)), 0.0)
    s_front, s_rear = v * t, v * t - wheelbase
    left = lambda s: side(s, 2e-3, 7.0, 0.3) + side(s, 5e-4, 1.3, 1.0)
    right = lambda s: side(s, 1.5e-3, 9.0, -0.2) + side(s, 4e-4, 1.1, 2.0)
    return np.column_stack([left(s_front), left(s_rear), right(s_rear), right(s_front)])


def peak_error(a, ref):
    return np.max(np.abs(a - ref), axis=0) / np.max(np.abs(ref), axis=0)


def test_exact_step_against_solve_ivp_on_the_spec_equations():
    p = wagon()
    front, rear = wagon_wheelsets(p)
    vs = rail_vehicle(p, front, rear)
    dt = 1e-3
    t = dt * np.arange(801)
    r = rail_track(t)
    dr = np.vstack([np.diff(r, axis=0) / dt, np.zeros((1, 4))])   # the piecewise-linear rails
    res = simulate_vehicle(vs, r, dr, dt)
    ref = ivp_piecewise_linear(spec_rhs(p, front, rear), np.zeros(14), t, r)
    err = peak_error(res.s, ref)
    assert np.all(err < 1e-9), err
    # and the outputs: h and N recomputed here from the reference states
    q = ref[:, :7]
    N1 = vs.static_contact_loads[0] + front.k_c * (r[:, 0] - (q[:, 3] - front.e0 * q[:, 4])) \
        + front.b_c * (dr[:, 0] - (ref[:, 10] - front.e0 * ref[:, 11]))
    assert peak_error(res["N1"] - vs.static_contact_loads[0], N1 - vs.static_contact_loads[0]) < 1e-8
    h3 = q[:, 5] + rear.y_R * q[:, 6]
    assert peak_error(res["h3"], h3) < 1e-9


def test_a_rail_step_acts_through_the_track_damping():
    """From rest, wheel 1's rail steps by 1 mm at t0: the impulse b_c J on wheelset 1 at the
    left contact (+e0) sets dz1 = b_c J / m_ws and dtheta1 = -e0 b_c J / J_ws, nothing else."""
    p = wagon()
    front, rear = wagon_wheelsets(p)
    vs = rail_vehicle(p, front, rear)
    dt, J = 1e-3, 1e-3
    t = dt * np.arange(201)
    r = np.zeros((len(t), 4))
    r[:, 0] = J
    res = simulate_vehicle(vs, r, np.zeros_like(r), dt)
    x0 = np.zeros(14)
    x0[10] = front.b_c * J / front.m_ws
    x0[11] = -front.e0 * front.b_c * J / front.J_ws
    assert res.s[0] == pytest.approx(x0, abs=1e-15)
    ref = ivp_piecewise_linear(spec_rhs(p, front, rear), x0, t, r)
    assert np.all(peak_error(res.s, ref) < 1e-9)


def test_wheel_loads_carry_the_total_weight():
    p = wagon()
    front, rear = wagon_wheelsets(p)
    vs = rail_vehicle(p, front, rear)
    N0 = vs.static_contact_loads
    assert N0.sum() == pytest.approx((p.m + front.m_ws + rear.m_ws) * p.g, rel=1e-13)
    assert vs.static_spring_loads.sum() == pytest.approx(p.m * p.g, rel=1e-13)
    # each wheelset balances on its own (the wheelset module's statics from the vehicle's Q0)
    Q0 = vs.static_spring_loads
    for wsp, (L, R) in ((front, FRONT), (rear, REAR)):
        alone = WheelsetModel(wsp.replace(Q0_L=Q0[L], Q0_R=Q0[R])).static_wheel_loads
        assert N0[[L, R]] == pytest.approx(alone, rel=1e-12)
    # a quasi-static run (equal rails rising slowly) keeps sum N = total weight + m a
    dt = 1e-3
    t = dt * np.arange(2001)
    r = np.repeat((0.01 * (1 - np.cos(np.pi * t / t[-1])) / 2)[:, None], 4, axis=1)
    dr = np.vstack([np.diff(r, axis=0) / dt, np.zeros((1, 4))])
    res = simulate_vehicle(vs, r, dr, dt)
    N = np.column_stack([res[f"N{i}"] for i in range(1, 5)]).sum(axis=1)
    inertia = p.m * res["ddw"] + front.m_ws * res["ddz_ws1"] + rear.m_ws * res["ddz_ws2"]
    assert np.max(np.abs(N - vs.total_weight - inertia)) < 1e-6 * vs.total_weight


def test_unequal_springs_make_the_vehicle_statics_differ_from_the_plate_alone():
    """With unequal axle-box springs the wheelsets' static roll twists the axle boxes: Q0 of
    the vehicle is not the plate's, and it tends to the plate's as 1/k_c."""
    from plate3dof.model import PlateModel
    p = wagon().replace(k1=3e6, k3=1.5e6)
    q_plate = PlateModel(p).static_loads
    errs = []
    for kc in (1e7, 1e8, 1e9):
        f, rr = wagon_wheelsets(p, k_c=kc)
        vs = rail_vehicle(p, f, rr)
        errs.append(np.max(np.abs(vs.static_spring_loads - q_plate)) / q_plate.max())
    assert errs[0] > 1e-4
    assert errs[0] > errs[1] > errs[2] and errs[1] / errs[2] == pytest.approx(10, rel=0.05)


def axle_boxes_on_rigid_rails(r, front, rear):
    """The axle-box heights of a wheelset whose wheels follow the rails exactly: z the mean of
    the two rails, theta = (r_R - r_L) / (2 e0), h_L = z - y_L theta, h_R = z + y_R theta. The
    axle boxes (at +-1 m) move y/e0 = 1.33 times the rails' cross level (contacts at +-0.75 m)."""
    h = np.empty_like(r)
    for ws, (L, R) in ((front, FRONT), (rear, REAR)):
        z, th = (r[:, L] + r[:, R]) / 2, (r[:, R] - r[:, L]) / (2 * ws.e0)
        h[:, L], h[:, R] = z - ws.y_L * th, z + ws.y_R * th
    return h


def test_stiff_contact_and_light_wheelsets_converge_to_the_plate_alone():
    """k_c -> inf, m_ws, J_ws -> 0: the plate's motion and spring loads tend to the plate's on
    the axle-box heights of rigid wheelsets on the rails; the error falls as 1/k_c (order 1),
    shown over three decades (forces over two). The rails are piecewise linear with kinks every 10 ms; forces are
    compared half-way between kinks, where the rates of the plate's input (the FOH slope) and
    of the settled wheelset agree (at a kink the wheelset's axle-box rate lags the new slope)."""
    p = wagon()
    dt = 1e-3
    t = dt * np.arange(1201)
    r = np.column_stack([np.interp(t, t[::10], c) for c in rail_track(t[::10]).T])
    dr = np.vstack([np.diff(r, axis=0) / dt, np.zeros((1, 4))])
    f0, r0 = wagon_wheelsets(p)
    h = axle_boxes_on_rigid_rails(r, f0, r0)
    plate = simulate_exact(p, h, np.vstack([np.diff(h, axis=0) / dt, np.zeros((1, 4))]), dt)
    mid = np.arange(len(t)) % 10 == 5
    disp, force = [], []
    for a in (1, 2, 3, 4):
        f, rr = wagon_wheelsets(p, k_c=1e8 * 10 ** a, m_ws=1400.0 / 10 ** a, J_ws=800.0 / 10 ** a)
        res = simulate_vehicle(rail_vehicle(p, f, rr), r, dr, dt)
        disp.append(max(peak_error(res[n], plate[n]) for n in ("w", "phi_x", "phi_y", "delta1", "delta3")))
        force.append(max(peak_error(res[n][mid], plate[n][mid]) for n in ("S1", "S2", "S3", "S4", "Q1", "Q3")))
    for errs in (disp, force[1:]):   # k_c = 1e9 with 140 kg: the wheelset still rings at mid-segment
        order = -np.diff(np.log10(errs))
        assert np.all((order > 0.95) & (order < 1.05)), (errs, order)
    assert disp[-1] < 1e-5 and force[-1] < 1e-5, (disp, force)


def test_road_variant_converges_to_the_plate_alone():
    from plate3dof.scenarios import lab_plate
    p = lab_plate()
    dt = 1e-3
    t = dt * np.arange(801)
    r = 1e-2 * np.column_stack([np.sin(2 * np.pi * f * t) * np.sin(np.pi * t / t[-1]) ** 2
                                for f in (3.0, 5.0, 7.0, 4.0)])
    dr = np.vstack([np.diff(r, axis=0) / dt, np.zeros((1, 4))])
    plate = simulate_exact(p, r, dr, dt)
    errs = []
    for a in (0, 1, 2):
        vs = road_vehicle(p, m_u=1.0 / 10 ** a, k_t=2e6 * 10 ** a, b_t=0.0)
        res = simulate_vehicle(vs, r, dr, dt)
        errs.append(peak_error(res["w"], plate["w"]))
        assert vs.static_contact_loads.sum() == pytest.approx(vs.total_weight, rel=1e-12)
    order = -np.diff(np.log10(errs))
    assert np.all((order > 0.9) & (order < 1.1)), (errs, order)


def test_modes_against_an_eigen_solution_of_the_spec_equations():
    p = wagon()
    front, rear = wagon_wheelsets(p)
    vs = rail_vehicle(p, front, rear)
    rhs = spec_rhs(p, front, rear)
    z4 = np.zeros(4)
    A = np.column_stack([rhs(e, z4, z4) for e in np.eye(14)])   # this file's own linearisation
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    f_ref = np.sort(np.abs(lam)) / (2 * np.pi)
    md = vs.modes()
    assert md.natural_hz == pytest.approx(f_ref, rel=1e-10)
    # undamped: the generalised symmetric problem K v = w^2 M v (scipy eigh) on the same spec
    pu = wagon(damped=False)
    fu, ru = wagon_wheelsets(pu, b_c=0.0)
    rhs0 = spec_rhs(pu, fu, ru)
    A0 = np.column_stack([rhs0(e, z4, z4) for e in np.eye(14)])
    Minv_K = -A0[7:, :7]
    M = rail_vehicle(pu, fu, ru).M
    K = M @ Minv_K
    w2 = eigh((K + K.T) / 2, M, eigvals_only=True)
    assert rail_vehicle(pu, fu, ru).modes().natural_hz == pytest.approx(np.sqrt(w2) / (2 * np.pi), rel=1e-10)
    assert md.natural_hz[:3] == pytest.approx([2.24, 2.70, 3.57], abs=0.01)   # body modes
    assert np.all(md.natural_hz[3:] > 180)                                       # wheelsets on the rail


def test_frequency_response_rigid_body_limit():
    """Equal rails under all four wheels at 1e-3 Hz lift the whole vehicle as one body:
    gains 1 for w, the axle boxes and the wheelsets, 0 for roll, pitch and the contact forces."""
    vs = wagon_system()
    names = ["w", "phi_x", "phi_y", "h1", "h3", "z_ws1", "N2", "Q4"]
    H = vs.frequency_response([1e-3], names)[0].sum(axis=1)    # all four inputs together
    gain = dict(zip(names, H))
    for n in ("w", "h1", "h3", "z_ws1"):
        assert gain[n] == pytest.approx(1.0, abs=1e-6)
    for n, scale in (("phi_x", 1.0), ("phi_y", 1.0), ("N2", 1e9), ("Q4", 1e6)):
        assert abs(gain[n]) < 1e-5 * scale


def test_wheelset_alone_against_solve_ivp():
    """The wheelset module as one linear system, driven by spring loads and rails (both
    piecewise linear), against the spec's two equations integrated here."""
    ws = WheelsetParams(m_ws=1400.0, J_ws=800.0, e0=0.75, y_L=1.0, y_R=0.9, k_c=1e9, b_c=5e4,
                        Q0_L=1.1e5, Q0_R=0.9e5)
    mdl = WheelsetModel(ws)
    dt = 5e-4
    t = dt * np.arange(401)
    Q = np.column_stack([ws.Q0_L + 2e4 * np.sin(2 * np.pi * 9 * t), ws.Q0_R - 1e4 * np.sin(2 * np.pi * 23 * t)])
    r = np.column_stack([1e-3 * np.sin(2 * np.pi * 40 * t), 5e-4 * np.cos(2 * np.pi * 61 * t) - 5e-4])
    dQ = np.vstack([np.diff(Q, axis=0) / dt, np.zeros((1, 2))])
    dr = np.vstack([np.diff(r, axis=0) / dt, np.zeros((1, 2))])
    u, du = mdl.inputs(Q, r), mdl.input_rates(dQ, dr)
    s = march(FOHStepper(mdl.system), u, du, dt)

    def rhs(x, QQ, rr, drr):
        z, th, dz, dth = x
        uL, uR = z - ws.e0 * th, z + ws.e0 * th
        dNL = ws.k_c * (rr[0] - uL) + ws.b_c * (drr[0] - (dz - ws.e0 * dth))
        dNR = ws.k_c * (rr[1] - uR) + ws.b_c * (drr[1] - (dz + ws.e0 * dth))
        dQL, dQR = QQ[0] - ws.Q0_L, QQ[1] - ws.Q0_R
        return [dz, dth, (dNL + dNR - dQL - dQR) / ws.m_ws,
                (-ws.e0 * dNL + ws.e0 * dNR + ws.y_L * dQL - ws.y_R * dQR) / ws.J_ws]

    x, ref = np.zeros(4), [np.zeros(4)]
    for k in range(len(t) - 1):
        sQ, sr = (Q[k + 1] - Q[k]) / dt, (r[k + 1] - r[k]) / dt
        sol = solve_ivp(lambda tt, xx: rhs(xx, Q[k] + sQ * (tt - t[k]), r[k] + sr * (tt - t[k]), sr),
                        (t[k], t[k + 1]), x, method="DOP853", rtol=1e-12, atol=1e-16)
        x = sol.y[:, -1]
        ref.append(x)
    ref = np.array(ref)
    assert np.all(peak_error(s, ref) < 1e-9)
    out = mdl.outputs(s, r, dr)
    assert peak_error(out["h"][:, 1], ref[:, 0] + ws.y_R * ref[:, 1]) < 1e-9
    N_L = mdl.static_wheel_loads[0] + ws.k_c * (r[:, 0] - ref[:, 0] + ws.e0 * ref[:, 1]) \
        + ws.b_c * (dr[:, 0] - ref[:, 2] + ws.e0 * ref[:, 3])
    assert peak_error(out["N"][:, 0] - mdl.static_wheel_loads[0], N_L - mdl.static_wheel_loads[0]) < 1e-8


def test_wheelsets_must_sit_under_the_supports():
    p = wagon()
    f, r = wagon_wheelsets(p)
    with pytest.raises(ParameterError) as e:
        rail_vehicle(p, f.replace(y_L=0.9), r)
    assert e.value.parameter == "front.y_L" and "ly1" in e.value.rule
    with pytest.raises(ParameterError) as e:
        road_vehicle(p, m_u=-1.0, k_t=1e6, b_t=0.0)
    assert e.value.parameter == "m_u"


def test_a_start_on_a_ramp_has_no_transient():
    """on_inputs starts riding the ramp r0 + dr0 t: on rails that are exactly such ramps (each
    wheel its own slope) the velocities stay constant and the positions grow linearly, with no
    wheelset ringing (at rest on moving rails the contacts would hit with k_c = 1e9)."""
    vs = wagon_system()
    dt = 1e-3
    t = dt * np.arange(501)
    r0, dr0 = np.array([1e-3, -2e-3, 0.5e-3, 3e-3]), np.array([0.05, -0.02, 0.03, 0.01])
    r = r0 + t[:, None] * dr0
    res = simulate_vehicle(vs, r, np.broadcast_to(dr0, r.shape), dt, on_inputs=True)
    qd = res.s[:, 7:]
    assert np.max(np.abs(qd - qd[0])) < 1e-9 * np.max(np.abs(qd[0]))
    q_lin = res.s[0, :7] + t[:, None] * qd[0]
    assert np.max(np.abs(res.s[:, :7] - q_lin)) < 1e-9 * np.max(np.abs(res.s[:, :7]))
    assert np.max(np.abs(res["ddz_ws1"])) < 1e-6          # m/s2: nothing accelerates
