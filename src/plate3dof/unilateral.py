"""Unilateral contacts: lift-off with exact events (issue 19; docs/model.md "Lift-off",
docs/liftoff.md).

The contact law. A unilateral element e (a plate support, a wheel on its rail) with row c_e,
input u_i (its lower end's height), stiffness k_e, damping b_e and static load F0_e has the
linear model's compression force as its indicator,

    Q_e = F0_e - k_e (c_e . q - u_i) - b_e (c_e . qd - du_i),

computed from the kinematics in either state (so it is continuous), and transmits
F_e = max(0, Q_e). The element is closed while Q_e > 0 and open while Q_e < 0; the events are
the zero crossings of Q_e. While open it contributes neither stiffness nor damping nor its
static load: each contact set is a linear system of its own, with the affine force
-sum_open F0_e c_e (the weight no longer carried there). The force is continuous at an event
(it is 0 on both sides), so the state does not jump.

A jump J of an input at a communication point is a Heaviside through the damper, an impulse
b_e J c_e (the damper-jump rule of docs/model.md). Under F_e = max(0, Q_e) a pushing impulse
(J > 0) is transmitted whatever the state, a pulling one (J < 0) is not: the element opens at
once, for no time if Q_e is still positive after the jump.

The Zeno rule. Between communication points the code follows the exact in-set solution (the
first-order-hold step of plate3dof.linear_system, per contact set, cached). A crossing counts
only once Q_e has passed zero by more than tol = zeno_tol * max_e |F0_e| on the far side
(an excursion smaller than that is ignored: the force error is then below tol); its time is
the zero of Q_e, bracketed on the exact solution (per sample interval of at most 1/2 over the
set's largest |eigenvalue|, its Taylor series, exact to rounding there, scanned on a grid and
at each grid interval's minimum of Q_e) and refined by brentq to 1e-14 s. Elements whose zeros lie within 1e-12 s of each other switch together. More than
`max_events` events inside one communication step raise ZenoError.
No FMI import.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np
from scipy.optimize import brentq

from .linear_system import DiscretisationCache, LinearSystem
from .validity import column_names

ROOT_XTOL = 1e-14       # s: brentq's tolerance on an event time
SIMULTANEOUS = 1e-12    # s: zeros closer than this switch together


class ZenoError(RuntimeError):
    """More events inside one communication step than the stepper's max_events allow."""


class Contact(NamedTuple):
    """One unilateral element: deflection c . q - u[i], force F0 - k delta - b ddelta."""

    c: np.ndarray   # (n,)
    i: int          # index of its input
    k: float
    b: float
    F0: float       # static compression force (> 0 on a loaded support)


class ContactEvent(NamedTuple):
    t: float
    element: int    # 0-based
    closing: bool   # False: lift-off (closed -> open); True: landing

    def __str__(self) -> str:
        return f"t = {self.t:.12f} s: element {self.element + 1} {'closes' if self.closing else 'opens'}"


@dataclass
class _Set:
    """The linear system of one contact set: matrices, affine force, sample spacing, cache."""

    system: LinearSystem
    f: np.ndarray          # (n,) constant generalised force of the open elements' lost loads
    affine: bool           # f != 0
    h_sample: float        # s
    cache: DiscretisationCache

    def derivative(self, s: np.ndarray, u: np.ndarray, du: np.ndarray) -> np.ndarray:
        sd = self.system.derivative(s, u, du)
        if self.affine:
            sd[self.system.n:] += self.system.Minv @ self.f
        return sd

    def advance(self, s: np.ndarray, u: np.ndarray, du: np.ndarray, tau: float,
                cached: bool = True) -> np.ndarray:
        """Exact state after tau from s, input u + du t (u the value at the start): one cached
        exponential per step length, or (cached=False, lengths that do not repeat) the series."""
        if not cached:
            return self.advance_series(s, u, du, tau)
        sy = self.system
        d = self.cache(tau)
        F0 = sy.Fu @ u + sy.Fdu @ du
        if self.affine:
            F0 = F0 + self.f
        return d.Phi @ s + d.Gamma0 @ F0 + d.Gamma1 @ (sy.Fu @ du)

    def series(self, s: np.ndarray, u: np.ndarray, du: np.ndarray, x_max: float) -> np.ndarray:
        """Taylor coefficients c (K+1, 2n) of the exact in-set solution, s(x) = sum c_k x^k,
        to rounding for 0 <= x <= x_max <= h_sample (there |lambda| x <= 1/2 for every mode):
        s' = A s + [0; M^-1 F], F = F0 + F1 x, so s^(1) = A s + [0; M^-1 F0],
        s^(2) = A s^(1) + [0; M^-1 F1], s^(k) = A s^(k-1) beyond."""
        sy = self.system
        n = sy.n
        F0 = sy.Fu @ u + sy.Fdu @ du
        if self.affine:
            F0 = F0 + self.f
        kick = (sy.Minv @ F0, sy.Minv @ (sy.Fu @ du))
        coeffs = [np.array(s, dtype=float)]
        d = coeffs[0]
        scale = float(np.max(np.abs(d))) + 1e-300
        small = 0
        for k in range(1, 200):
            d = sy.A @ d
            if k <= 2:
                d[n:] += kick[k - 1]
            d = d / k                      # c_k = s^(k) / k!, kept as d_k / k recursively
            coeffs.append(d)
            size = float(np.max(np.abs(d))) * x_max ** k
            scale = max(scale, size)
            small = small + 1 if size <= 1e-18 * scale else 0
            if small >= 3 and k > 3:
                break
        else:
            raise RuntimeError("series of the exact in-set solution did not converge")
        return np.array(coeffs)

    def advance_series(self, s: np.ndarray, u: np.ndarray, du: np.ndarray, tau: float) -> np.ndarray:
        pieces = 1 if not np.isfinite(self.h_sample) else max(1, int(np.ceil(tau / self.h_sample)))
        h = tau / pieces
        for i in range(pieces):
            c = self.series(s, u + du * (i * h), du, h)
            s = _polyval(c, h)
        return s


def _polyval(c: np.ndarray, x):
    """sum_k c[k] x^k (Horner); c (K+1, ...) ascending."""
    out = c[-1]
    for ck in c[-2::-1]:
        out = out * x + ck
    return out


class PiecewiseLinear:
    """A linear system some of whose elements are unilateral contacts. `closed` is the system
    with every contact closed (used as it is for that set: bit for bit the linear model);
    `base` the (K, B, Fu, Fdu) of the elements that are not contacts (zeros for the plate)."""

    def __init__(self, closed: LinearSystem, contacts: Sequence[Contact],
                 base: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
                 zeno_tol: float = 1e-9, max_events: int = 1000):
        self.closed, self.contacts = closed, tuple(contacts)
        n, nu = closed.n, closed.n_inputs
        self.base = base if base is not None else (np.zeros((n, n)), np.zeros((n, n)),
                                                   np.zeros((n, nu)), np.zeros((n, nu)))
        self.C = np.array([e.c for e in self.contacts], dtype=float)          # (m, n)
        self.idx = np.array([e.i for e in self.contacts], dtype=int)
        self.k = np.array([e.k for e in self.contacts], dtype=float)
        self.b = np.array([e.b for e in self.contacts], dtype=float)
        self.F0 = np.array([e.F0 for e in self.contacts], dtype=float)
        self.tol = float(zeno_tol) * float(np.max(np.abs(self.F0), initial=0.0))
        self.max_events = int(max_events)
        self._sets: dict[tuple[bool, ...], _Set] = {}

    @property
    def m(self) -> int:
        return len(self.contacts)

    def contact_set(self, mask: np.ndarray) -> _Set:
        """The linear system with the contacts of `mask` (True = closed), cached (up to 2^m)."""
        key = tuple(bool(v) for v in mask)
        st = self._sets.get(key)
        if st is None:
            n = self.closed.n
            if all(key):
                sy, f = self.closed, np.zeros(n)
            else:
                K, B, Fu, Fdu = (a.copy() for a in self.base)
                f = np.zeros(n)
                for e, on in zip(self.contacts, key):
                    if on:
                        K = K + e.k * np.outer(e.c, e.c)
                        B = B + e.b * np.outer(e.c, e.c)
                        Fu[:, e.i] += e.k * e.c
                        Fdu[:, e.i] += e.b * e.c
                    else:
                        f = f - e.F0 * e.c
                sy = LinearSystem(self.closed.M, B, K, Fu, Fdu)
            rho = float(np.max(np.abs(np.linalg.eigvals(sy.A))))
            st = _Set(sy, f, bool(np.any(f != 0)), 0.5 / rho if rho > 0 else np.inf,
                      DiscretisationCache(sy))
            self._sets[key] = st
        return st

    # --- the indicator --------------------------------------------------------------------------
    def Q(self, s: np.ndarray, u: np.ndarray, du: np.ndarray) -> np.ndarray:
        """Indicators Q_e (m,) (the linear model's compression forces) for state s, inputs u, du."""
        n = self.closed.n
        return (self.F0 - self.k * (self.C @ s[:n] - u[self.idx])
                - self.b * (self.C @ s[n:] - du[self.idx]))

    def dQ(self, st: _Set, s: np.ndarray, u: np.ndarray, du: np.ndarray) -> np.ndarray:
        """dQ_e/dt along set st's flow (the input's rate du held, no second derivative)."""
        n = self.closed.n
        sd = st.derivative(s, u, du)
        return -self.k * (self.C @ sd[:n] - du[self.idx]) - self.b * (self.C @ sd[n:])


class UnilateralStepper:
    """The exact stepper of a PiecewiseLinear system: communication points with the clipped
    damper-jump rule, events located inside each step on the exact in-set solution."""

    def __init__(self, pw: PiecewiseLinear, s0: np.ndarray, h_end0: np.ndarray, t0: float = 0.0):
        self.pw = pw
        self.s = np.array(s0, dtype=float)
        self.h_end = np.array(h_end0, dtype=float)
        self.t = float(t0)
        # the initial set from the state before any jump at t0 (Q_e >= 0: closed)
        self.closed = pw.Q(self.s, self.h_end, np.zeros_like(self.h_end)) >= 0
        self.events: list[ContactEvent] = []
        self.n_liftoff = np.zeros(pw.m, dtype=int)
        self.t_flight = np.zeros(pw.m)

    def _switch(self, e: int, t: float) -> None:
        self.closed[e] = not self.closed[e]
        self.events.append(ContactEvent(t, e, bool(self.closed[e])))
        if not self.closed[e]:
            self.n_liftoff[e] += 1

    def apply_inputs(self, u: np.ndarray, du: np.ndarray) -> np.ndarray:
        """The inputs u, du take effect at the current time: the damper-jump rule (pulling
        impulses clipped at unilateral inputs), then each contact's state by the sign of Q_e
        (gated by tol). Returns the state just after."""
        pw, sy = self.pw, self.pw.closed
        u = np.asarray(u, dtype=float)
        du = np.asarray(du, dtype=float)
        J = u - self.h_end
        pulls = J[pw.idx] < 0
        if np.any(pulls):
            J = J.copy()
            J[pw.idx[pulls]] = 0.0
        # the same expression as FOHStepper.post_jump: bit for bit when nothing is clipped
        self.s = self.s + np.concatenate([np.zeros(sy.n), sy.Minv @ (sy.Fdu @ J)])
        self.h_end = u.copy()
        Q = pw.Q(self.s, u, du)
        for e in range(pw.m):
            if (self.closed[e] and Q[e] < -pw.tol) or (not self.closed[e] and Q[e] > pw.tol):
                self._switch(e, self.t)
        return self.s

    def step(self, u: np.ndarray, du: np.ndarray, dt: float) -> np.ndarray:
        """Advance by dt with input u + du (t - t_k) (after apply_inputs(u, du)), through every
        event inside the step. Returns the state at the end (before any jump there)."""
        u = np.asarray(u, dtype=float)
        du = np.asarray(du, dtype=float)
        tau, s, n_events = 0.0, self.s, 0
        while True:
            st = self.pw.contact_set(self.closed)
            first = tau == 0.0
            u_tau = u if first else u + du * tau
            found = self._next_event(st, s, u_tau, du, dt - tau, first)
            if found is None:
                # one exponential over the rest (cached from t_k): with every contact closed
                # and nothing clipped, bit for bit FOHStepper.step
                s = st.advance(s, u_tau, du, dt - tau, cached=first)
                self.t_flight[~self.closed] += dt - tau
                break
            dtau, s, who = found
            self.t_flight[~self.closed] += dtau
            tau += dtau
            for e in who:
                self._switch(e, self.t + tau)
            n_events += len(who)
            if n_events > self.pw.max_events:
                raise ZenoError(f"more than max_events = {self.pw.max_events} contact events in "
                                f"the step [{self.t}, {self.t + dt}] s (last: elements "
                                f"{[e + 1 for e in who]}): a chattering contact (Zeno rule of "
                                "plate3dof.unilateral: raise zeno_tol or max_events)")
        self.s = s
        self.h_end = u + du * dt
        self.t = self.t + dt
        return self.s

    # --- event location -------------------------------------------------------------------------
    GRID = 16   # points inside each sample interval where the series is evaluated

    def _next_event(self, st: _Set, s0: np.ndarray, u0: np.ndarray, du: np.ndarray, L: float,
                    first: bool):
        """First event within [0, L] of the exact solution of set st from s0 (input u0 + du t):
        (time from s0, state there, elements switching), or None. Per sample interval the
        series of the solution gives sigma_e Q_e as a polynomial: scanned on a grid, each grid
        interval also at its interior minimum, the zero refined by brentq."""
        pw = self.pw
        n = st.system.n
        sigma = np.where(self.closed, 1.0, -1.0)
        nsub = 1 if not np.isfinite(st.h_sample) else max(1, int(np.ceil(L / st.h_sample)))
        h = L / nsub
        last_ok: dict[int, tuple] = {}     # element -> (interval start, poly, x) of last f >= 0
        sa, a = s0, 0.0
        fa = sigma * pw.Q(s0, u0, du)
        ga = sigma * pw.dQ(st, s0, u0, du)
        for j in range(nsub):
            b = L if j == nsub - 1 else (j + 1) * h
            ua = u0 + du * a if a else u0
            sb = st.advance(sa, ua, du, b - a, cached=first)
            ub = u0 + du * b
            fb = sigma * pw.Q(sb, ub, du)
            gb = sigma * pw.dQ(st, sb, ub, du)
            # the interval has at most one extremum of f (|lambda| (b - a) <= 1/2): where f
            # ends above the gate and a minimum inside cannot reach it either, nothing happens
            dip = (ga < 0) & (gb > 0)
            low = np.where(dip, np.maximum(fa + 2 * (b - a) * ga, fb - 2 * (b - a) * gb),
                           np.minimum(fa, fb))
            if np.all(low > -pw.tol) and np.all(fa >= 0) and np.all(fb >= 0):
                for e in range(pw.m):
                    last_ok[e] = (b, None, 0.0, 0.0)    # f >= 0 at b; no zero before it
                sa, a, fa, ga = sb, b, fb, gb
                continue
            c = st.series(sa, ua, du, b - a)                         # (K+1, 2n)
            # f_e(x) = sigma_e Q_e(a + x): polynomial coefficients (m, K+1)
            P = -(pw.C @ c[:, :n].T) * pw.k[:, None] - (pw.C @ c[:, n:].T) * pw.b[:, None]
            P[:, 0] += pw.F0 + pw.k * ua[pw.idx] + pw.b * du[pw.idx]
            P[:, 1] += pw.k * du[pw.idx]
            P *= sigma[:, None]
            D = P[:, 1:] * np.arange(1, P.shape[1])[None, :]
            xs = np.linspace(0.0, b - a, self.GRID + 1)
            X = xs[:, None] ** np.arange(P.shape[1])[None, :]
            fx = X @ P.T                                              # (G+1, m)
            gx = X[:, :-1] @ D.T
            roots = {}
            for e in range(pw.m):
                poly, dpoly = P[e], D[e]
                f = lambda x, poly=poly: float(_polyval(poly, x))
                g = lambda x, dpoly=dpoly: float(_polyval(dpoly, x))
                dx = xs[1]
                for i in range(self.GRID + 1):
                    if fx[i, e] >= 0:
                        last_ok[e] = (a, poly, xs[i], dx)
                    if i == 0:
                        continue
                    x_bad = None
                    if fx[i, e] < -pw.tol:
                        x_bad = xs[i]
                    elif gx[i - 1, e] < 0 < gx[i, e] and fx[i - 1, e] > -pw.tol:
                        xm = brentq(g, xs[i - 1], xs[i], xtol=ROOT_XTOL)
                        if f(xm) < -pw.tol:
                            x_bad = xm
                    if x_bad is None:
                        continue
                    if e not in last_ok:           # f < 0 since the start (inside the gate)
                        roots[e] = 0.0
                    else:
                        ia, lpoly, xl, ldx = last_ok[e]
                        if ia == a:
                            roots[e] = a + self._root(f, xl, x_bad)
                        else:                      # the zero lies in an earlier interval
                            roots[e] = ia + self._root(lambda x: float(_polyval(lpoly, x)),
                                                       xl, xl + ldx)
                    break
            if roots:
                t_first = min(roots.values())
                who = sorted(e for e, r in roots.items() if r <= t_first + SIMULTANEOUS)
                t_ev = max(roots[e] for e in who)
                if t_ev >= a:
                    return t_ev, _polyval(c, t_ev - a), who
                return t_ev, st.advance_series(s0, u0, du, t_ev), who
            sa, a, fa, ga = sb, b, fb, gb
        return None

    @staticmethod
    def _root(f, left: float, right: float) -> float:
        """Zero of f in [left, right] (f(left) >= 0 > f(right)), returned on the far side
        (f <= 0 there) so that the new set starts with the element's Q of its own sign."""
        if f(left) <= 0:
            return left
        r = brentq(f, left, right, xtol=ROOT_XTOL, rtol=4 * np.finfo(float).eps)
        step = ROOT_XTOL
        while f(r) > 0 and r < right:
            r = min(r + step, right)
            step *= 2
        return r


# --- the plate on unilateral supports ---------------------------------------------------------------
def plate_contacts(model) -> PiecewiseLinear:
    """The plate's four supports as unilateral elements: row g_j, input h_j, static load Q0_j."""
    from .model import PlateModel

    mdl = model if isinstance(model, PlateModel) else PlateModel(model)
    p, G, Q0 = mdl.p, mdl.G, mdl.static_loads
    return PiecewiseLinear(mdl.system, [Contact(G[:, j].copy(), j, float(p.k[j]), float(p.b[j]),
                                                float(Q0[j])) for j in range(4)])


def march_unilateral(stepper: UnilateralStepper, h: np.ndarray, dh: np.ndarray, dt: float):
    """Right-continuous states (N, 2n) at the communication points (as linear_system.march),
    with the contact state (N, m) just after each point and the running counts of lift-offs and
    flight times (N, m)."""
    N = len(h)
    m = stepper.pw.m
    s = np.empty((N, stepper.s.size))
    closed = np.empty((N, m), dtype=bool)
    n_lift = np.empty((N, m))
    t_fl = np.empty((N, m))
    for k in range(N):
        s[k] = stepper.apply_inputs(h[k], dh[k])
        closed[k], n_lift[k], t_fl[k] = stepper.closed, stepper.n_liftoff, stepper.t_flight
        if k < N - 1:
            stepper.step(h[k], dh[k], dt)
    return s, closed, n_lift, t_fl


# the contact columns of a unilateral result, grouped by quantity (contact1..4, F1..4,
# n_liftoff1..4, t_flight1..4): the order the FMUs' outputs are recorded in (cli/run.py)
CONTACT_COLUMNS = ("contact", "F", "n_liftoff", "t_flight")


def _extras(closed: np.ndarray, F: np.ndarray, n_lift: np.ndarray,
            t_fl: np.ndarray) -> dict[str, np.ndarray]:
    arrays = (closed.astype(float), F, n_lift, t_fl)
    return {f"{name}{j + 1}": a[:, j] for name, a in zip(CONTACT_COLUMNS, arrays)
            for j in range(closed.shape[1])}


UNILATERAL_UNITS = {"min_F": ("N", 1.0), "max_F": ("N", 1.0), "n_liftoff": ("", 1.0),
                    "t_flight": ("ms", 1e3)}   # as tables and key figures show them


def unilateral_figures(columns) -> dict[str, float]:
    """The key figures of a unilateral plate run from what the contacts transmit (columns:
    F1..4, n_liftoff1..4, t_flight1..4 by name, as a Result or the FMU's recording has them),
    in place of the linear indicator Q's: min_F and max_F the least and largest force a support
    transmitted [N] (0 while it flies), n_liftoff the lift-offs of all supports in the run,
    t_flight the longest time one support spent off [s]."""
    J = [j for j in range(1, 5) if f"F{j}" in column_names(columns)]
    F = np.stack([np.asarray(columns[f"F{j}"], dtype=float) for j in J])
    return {"min_F": float(F.min()), "max_F": float(F.max()),
            "n_liftoff": float(sum(np.asarray(columns[f"n_liftoff{j}"])[-1] for j in J)),
            "t_flight": float(max(np.asarray(columns[f"t_flight{j}"])[-1] for j in J))}


def simulate_unilateral(model, h: np.ndarray, dh: np.ndarray, dt: float, t0: float = 0.0,
                        state=None, xA: float = 0.0, yA: float = 0.0, zeno_tol: float = 1e-9,
                        max_events: int = 1000):
    """plate3dof.simulate.simulate_exact(..., unilateral=True): the outputs of the linear map
    (Q_j, S_j the indicator's kinematic values), accelerations from the forces transmitted,
    and the contact extras."""
    from .model import PlateModel
    from .outputs import OUTPUT_INDEX, OutputMap
    from .params import ParameterError
    from .results import Result

    mdl = model if isinstance(model, PlateModel) else PlateModel(model)
    for name, v, ok in (("zeno_tol", zeno_tol, isinstance(zeno_tol, (int, float)) and 0 <= zeno_tol < 1),
                        ("max_events", max_events, isinstance(max_events, int) and max_events >= 1)):
        if not ok:
            raise ParameterError(name, v, f"{name} must be {'in [0, 1)' if name == 'zeno_tol' else 'an integer >= 1'}")
    pw = plate_contacts(mdl)
    pw.tol = float(zeno_tol) * float(np.max(np.abs(pw.F0)))
    pw.max_events = max_events
    s0 = np.zeros(6) if state is None else state.s
    h_end0 = np.zeros(4) if state is None else state.h_end
    st = UnilateralStepper(pw, s0, h_end0, t0)
    s, closed, n_lift, t_fl = march_unilateral(st, h, dh, dt)
    y = OutputMap(mdl, xA, yA)(s, h, dh)
    F = transmitted(mdl, y, closed, xA, yA)
    extra = _extras(closed, F, n_lift, t_fl)
    t = t0 + dt * np.arange(len(h))
    return Result(t, s, h, dh, y, extra, tuple(st.events))


def transmitted(model, y: np.ndarray, closed: np.ndarray, xA: float = 0.0,
                yA: float = 0.0) -> np.ndarray:
    """The unilateral plate's outputs from the linear map's y (N, n_out) and the contact states
    (N, 4): the accelerations of rows with an open support replaced (in place) by those of the
    forces transmitted, M qdd = G F - m g e1; returns F (N, 4), Q_j where closed, else 0."""
    from .outputs import OUTPUT_INDEX

    mdl = model
    Q = y[:, OUTPUT_INDEX["Q1"]:OUTPUT_INDEX["Q4"] + 1]
    F = np.where(closed, Q, 0.0)
    rows = ~np.all(closed, axis=1)
    if np.any(rows):   # accelerations from the forces actually transmitted: M qdd = G F - m g e1
        p = mdl.p
        force = F[rows] @ mdl.G.T
        force[:, 0] -= p.m * p.g
        qdd = force @ mdl.Minv.T
        i = OUTPUT_INDEX
        y[rows, i["ddw"]:i["ddphi_y"] + 1] = qdd
        y[rows, i["ddw1"]:i["ddw4"] + 1] = qdd @ mdl.G
        y[rows, i["ddwA"]] = qdd @ np.array([1.0, -yA, xA])
    return F


# --- the vehicle's wheel-rail contacts -----------------------------------------------------------------
def vehicle_contacts(vs) -> PiecewiseLinear:
    """A VehicleSystem's wheel-rail contacts as unilateral elements (row: the contact point's
    height, input: its rail, static load N0_i); the plate's springs stay bilateral."""
    k, b = vs.contact_kb
    N0 = vs.static_contact_loads
    n, nu = vs.n, vs.n_contacts
    K, B, Fu, Fdu = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, nu)), np.zeros((n, nu))
    for j in range(4):          # the springs, summed as VehicleSystem.system sums them
        c, kj, bj = vs.spring_rows[j], vs.plate.k[j], vs.plate.b[j]
        K = K + kj * np.outer(c, c)
        B = B + bj * np.outer(c, c)
    contacts = [Contact(vs.contact_rows[i].copy(), i, float(k[i]), float(b[i]), float(N0[i]))
                for i in range(nu)]
    return PiecewiseLinear(vs.system, contacts, (K, B, Fu, Fdu))


def simulate_vehicle_unilateral(vs, r: np.ndarray, dr: np.ndarray, dt: float, t0: float = 0.0,
                                state=None, on_inputs: bool = False, zeno_tol: float = 1e-9,
                                max_events: int = 1000):
    """plate3dof.vehicle_system.simulate_vehicle(..., unilateral=True): wheels that lift off
    their rails. The outputs of the vehicle's linear map (N_i the indicator), its accelerations
    from the forces transmitted, and contact1.., F1.. (wheel-rail force transmitted),
    n_liftoff1.., t_flight1.. per wheel."""
    from .results import VehicleResult

    r = np.asarray(r, dtype=float)
    dr = np.asarray(dr, dtype=float)
    pw = vehicle_contacts(vs)
    pw.tol = float(zeno_tol) * float(np.max(np.abs(pw.F0)))
    pw.max_events = int(max_events)
    fo = vs.stepper(state)
    if on_inputs and state is None:
        fo.set_state(fo.on_inputs(r[0], dr[0]))
    st = UnilateralStepper(pw, fo.s, fo.h_end, t0)
    s, closed, n_lift, t_fl = march_unilateral(st, r, dr, dt)
    y = vs.output(s, r, dr)
    n = vs.n
    rows = np.flatnonzero(~np.all(closed, axis=1))
    if rows.size:
        # acceleration outputs are R qdd: R from their rows of C (C_q = R (-M^-1 K))
        C = vs.output_matrices[0]
        acc = [i for i, o in enumerate(vs.outputs) if o.unit.endswith("s2")]
        R = np.linalg.solve(vs.system.A[n:, :n].T, C[acc, :n].T).T
        for kk in rows:
            sd_set = pw.contact_set(closed[kk]).derivative(s[kk], r[kk], dr[kk])
            sd_lin = vs.system.derivative(s[kk], r[kk], dr[kk])
            y[kk, acc] += R @ (sd_set[n:] - sd_lin[n:])
    N = np.array([pw.Q(si, ri, dri) for si, ri, dri in zip(s, r, dr)])
    extra = _extras(closed, np.where(closed, N, 0.0), n_lift, t_fl)
    t = t0 + dt * np.arange(len(r))
    res = VehicleResult(t, s, r, dr, y, vs.output_names)
    res.extra, res.events = extra, tuple(st.events)
    return res


# the lift-off study moved to plate3dof.liftoff (it runs plate3dof.vehicle_system, which runs
# this module: kept here, the two would import each other)
_MOVED_TO_LIFTOFF = ("DIPPED_JOINT", "dipped_joint_rails", "liftoff_table")


def __getattr__(name: str):
    if name in _MOVED_TO_LIFTOFF:
        # ImportError, not AttributeError: `from plate3dof.unilateral import liftoff_table`
        # then shows this text (Python replaces an AttributeError's by its own)
        raise ImportError(f"plate3dof.unilateral.{name} moved to plate3dof.liftoff.{name}: "
                          f"import it from plate3dof.liftoff", name=name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
