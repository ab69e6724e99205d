"""The plate in a closed loop with two wheelsets, in pure numpy (no FMI): why a generic Jacobi
master goes unstable, and what removes it (issue 18, items 3 and 5).

Components, each stepped exactly over a communication step as its FMU would be:
- the plate: plate3dof's ExactStepper (first-order hold on h, dh), outputs S_j, Q_j = Q0_j + S_j;
  its input interpretation `input_jumps`: "exact" (today's damper-jump rule: a mismatch J of h
  at t_k acts as a Heaviside through the dampers) or "continuous" (a mismatch is part of a
  continuous h: the step ramps from where h ended to h_k + dh_k dt, outputs from that h);
- a rigid wheelset per axle (bounce z, roll theta) per /work/wt/_briefs/wheelset_spec.md, an
  exact step with the axle-box forces Q held over the step and the rail r + dr (t - t_k);
- the monolithic 7-DOF model (plate + both wheelsets) as the reference.
Coupling schemes: "generic" Jacobi (every output read right after doStep, then every input
set: what libcosim and most SSP runners do) and "ordered" Jacobi (after doStep the wheelsets'
h, dh, which do not depend on any input, are set on the plate before its forces are read).

Stability is the spectral radius of the coupled one-step map (all components linear: sampled
on unit vectors, rail at rest), so a limit is a property of the scheme, not of one run.

    PYTHONPATH=src python benchmarks/closed_loop.py            # the tables of the report
"""
from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from plate3dof.model import PlateModel
from plate3dof.motion_coupling import step_spread
from plate3dof.profiles.base import Vehicle
from plate3dof.profiles.random_track import rail_track
from plate3dof.stepper import ExactStepper, StepperState
from plate3dof.vehicles import KMH, WHEELSET_MASS, wagon

# --- the wheelset (spec numbers; J_ws an engineering estimate) --------------------------------
M_WS = WHEELSET_MASS       # kg
J_WS = 800.0               # kg m^2, roll inertia of wheelset + axle boxes (estimate)
E0 = 0.75                  # m, half the contact-point distance (standard gauge)
K_C = 1.0e9                # N/m per wheel (the measurement)
B_C = 5.0e4                # N s/m per wheel (the measurement)


@dataclass
class Wheelset:
    """One rigid wheelset, exact step: x = (z, theta, dz, dtheta), inputs Q - Q0 (held), r, dr."""

    yL: float
    yR: float

    def __post_init__(self):
        self.Cu = np.array([[1.0, -E0], [1.0, E0]])            # wheel heights u_L, u_R
        self.Ch = np.array([[1.0, -self.yL], [1.0, self.yR]])  # axle-box heights h_L, h_R
        Mw = np.diag([M_WS, J_WS])
        self.Minv = np.linalg.inv(Mw)
        K = K_C * self.Cu.T @ self.Cu
        B = B_C * self.Cu.T @ self.Cu
        A = np.zeros((4, 4))
        A[:2, 2:] = np.eye(2)
        A[2:, :2] = -self.Minv @ K
        A[2:, 2:] = -self.Minv @ B
        self.A = A
        # inputs: dQ (2) held, r (2), dr (2) with r' = dr within the step
        Bq = np.vstack([np.zeros((2, 2)), -self.Minv @ self.Ch.T])
        Br = np.vstack([np.zeros((2, 2)), self.Minv @ self.Cu.T * K_C])
        Bdr = np.vstack([np.zeros((2, 2)), self.Minv @ self.Cu.T * B_C])
        self.Bin = np.hstack([Bq, Br, Bdr])
        self.jump = Bdr               # state jump per unit rail jump (Heaviside through b_c)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self.x = np.zeros(4)
        self.r_end = np.zeros(2)
        self.dQ = np.zeros(2)
        self.r = np.zeros(2)
        self.dr = np.zeros(2)

    def disc(self, dt: float):
        if dt not in self._cache:
            Z = np.zeros((10, 10))
            Z[:4, :4] = self.A
            Z[:4, 4:10] = self.Bin
            Z[6:8, 8:10] = np.eye(2)   # r' = dr
            E = expm(Z * dt)
            self._cache[dt] = (E[:4, :4], E[:4, 4:10])
        return self._cache[dt]

    def post(self) -> np.ndarray:
        return self.x + self.jump @ (self.r - self.r_end)

    def step(self, dt: float) -> None:
        Phi, Gam = self.disc(dt)
        self.x = Phi @ self.post() + Gam @ np.concatenate([self.dQ, self.r, self.dr])
        self.r_end = self.r + self.dr * dt

    def h(self) -> tuple[np.ndarray, np.ndarray]:
        """Axle-box heights and rates: states only (no direct feedthrough)."""
        return self.Ch @ self.x[:2], self.Ch @ self.x[2:]

    def equilibrium(self, r: np.ndarray, dQ: np.ndarray) -> np.ndarray:
        """At rest on the rail heights r under the axle-box forces Q0 + dQ."""
        K = K_C * self.Cu.T @ self.Cu
        q = np.linalg.solve(K, K_C * self.Cu.T @ r - self.Ch.T @ dQ)
        return np.concatenate([q, np.zeros(2)])


class Plate:
    """The plate's exact stepper with an input interpretation: "exact", "continuous" (a ramp
    from where h ended) or "spread" (the FMU's continuous_inputs: springs on the samples, the
    mismatch's damper impulse spread over the step, motion_coupling.step_spread)."""

    def __init__(self, mdl: PlateModel, mode: str):
        self.mdl, self.mode = mdl, mode
        self.st = ExactStepper(mdl)
        self.h = np.zeros(4)
        self.dh = np.zeros(4)
        p = mdl.p
        self.k, self.b = p.k, p.b

    def step(self, dt: float) -> None:
        st = self.st
        if self.mode == "exact":
            st.step(self.h, self.dh, dt)
        elif self.mode == "spread":
            step_spread(st, self.h, self.dh, dt)
        else:  # continuous: ramp from where h ended to h_k + dh_k dt, no impulse
            end = self.h + self.dh * dt
            st.step(st.h_end, (end - st.h_end) / dt, dt, jump_rule=False)

    def S(self) -> np.ndarray:
        """Support forces on the body as the FMU reports them now (with the inputs set now)."""
        G = self.mdl.G
        if self.mode == "exact":
            s, h = self.st.post_jump(self.h), self.h
        elif self.mode == "spread":
            s, h = self.st.s, self.h
        else:
            s, h = self.st.s, self.st.h_end
        return -self.k * (G.T @ s[:3] - h) - self.b * (G.T @ s[3:] - self.dh)


# support j -> (wheelset, side): front carries 1 (L) and 4 (R), rear 2 (L) and 3 (R)
FRONT, REAR = (0, 3), (1, 2)


class Loop:
    """Plate + two wheelsets coupled by a master scheme."""

    def __init__(self, mdl: PlateModel, mode: str):
        p = mdl.p
        self.plate = Plate(mdl, mode)
        self.ws = [Wheelset(p.ly1, p.ly4), Wheelset(p.ly2, p.ly3)]

    def ws_h(self) -> tuple[np.ndarray, np.ndarray]:
        h, dh = np.zeros(4), np.zeros(4)
        for w, sup in zip(self.ws, (FRONT, REAR)):
            a, b = w.h()
            h[list(sup)], dh[list(sup)] = a, b
        return h, dh

    def set_rail(self, r: np.ndarray, dr: np.ndarray) -> None:
        for w, sup in zip(self.ws, (FRONT, REAR)):
            w.r, w.dr = r[list(sup)].copy(), dr[list(sup)].copy()

    def set_forces(self, S: np.ndarray) -> None:
        for w, sup in zip(self.ws, (FRONT, REAR)):
            w.dQ = S[list(sup)].copy()

    def start(self, r0: np.ndarray, dr0: np.ndarray) -> None:
        """Every component at rest in one equilibrium on the initial rail heights: the coupled
        statics (a twisted track loads the springs: the wagon is statically indeterminate),
        found by exchanging equilibria until the interface stops moving."""
        self.set_rail(r0, dr0)
        S = np.zeros(4)
        for _ in range(100):
            for w, sup in zip(self.ws, (FRONT, REAR)):
                w.x = w.equilibrium(w.r, S[list(sup)])
                w.r_end = w.r.copy()
            h, _ = self.ws_h()
            self.plate.st.set_state(self.plate.st.on_inputs(h))
            self.plate.h, self.plate.dh = h, np.zeros(4)
            S_new = self.plate.S()
            if np.max(np.abs(S_new - S)) <= 1e-9 * (1 + np.max(np.abs(S_new))):
                break
            S = S_new
        self.set_forces(S_new)

    def step(self, dt: float, scheme: str, r: np.ndarray, dr: np.ndarray) -> np.ndarray:
        """One communication step; returns the forces the master read at t_k + dt."""
        self.plate.step(dt)
        for w in self.ws:
            w.step(dt)
        if scheme == "generic":        # read everything first, then set everything
            S = self.plate.S()
            h, dh = self.ws_h()
            self.plate.h, self.plate.dh = h, dh
        elif scheme == "ordered":      # set the plate's inputs before reading its forces
            self.plate.h, self.plate.dh = self.ws_h()
            S = self.plate.S()
        elif scheme in ("fresh-h", "fresh-dh"):   # diagnosis only: one of the two read fresh
            h, dh = self.ws_h()
            if scheme == "fresh-h":
                self.plate.h = h
            else:
                self.plate.dh = dh
            S = self.plate.S()
            self.plate.h, self.plate.dh = h, dh
        else:
            raise ValueError(scheme)
        self.set_forces(S)
        self.set_rail(r, dr)
        return S

    # --- the one-step map, for the spectral radius -------------------------------------------
    def pack(self) -> np.ndarray:
        st = self.plate.st
        return np.concatenate([st.s, st.h_end, self.plate.h, self.plate.dh,
                               *[np.concatenate([w.x, w.dQ, w.r_end]) for w in self.ws]])

    def unpack(self, X: np.ndarray) -> None:
        self.plate.st.set_state(StepperState(X[:6], X[6:10]))
        self.plate.h, self.plate.dh = X[10:14].copy(), X[14:18].copy()
        for i, w in enumerate(self.ws):
            o = 18 + 8 * i
            w.x, w.dQ, w.r_end = X[o:o + 4].copy(), X[o + 4:o + 6].copy(), X[o + 6:o + 8].copy()
            w.r, w.dr = np.zeros(2), np.zeros(2)


# --- the second coupling form: forces in, support-point motion out ------------------------------
class Body:
    """The plate without its springs: M qdd = G S, the support forces S held over the step
    (exact: a free rigid body); outputs w_j, dw_j above the supports (states only)."""

    def __init__(self, mdl: PlateModel):
        self.mdl = mdl
        self.s = np.zeros(6)
        self.S = np.zeros(4)

    def step(self, dt: float) -> None:
        a = self.mdl.Minv @ (self.mdl.G @ self.S)
        q, qd = self.s[:3], self.s[3:]
        self.s = np.concatenate([q + qd * dt + 0.5 * a * dt ** 2, qd + a * dt])

    def w(self) -> tuple[np.ndarray, np.ndarray]:
        G = self.mdl.G
        return G.T @ self.s[:3], G.T @ self.s[3:]


class SpringWheelset(Wheelset):
    """A wheelset carrying the plate's two axle-box spring-dampers: inputs the plate's support
    motion w, dw above them (w + dw (t - t_k), continuous: a mismatch with where w ended is
    ramped out over the step, no impulse), outputs the support forces S on the body."""

    def __init__(self, yL: float, yR: float, k: np.ndarray, b: np.ndarray):
        self.k, self.b = np.asarray(k, float), np.asarray(b, float)
        super().__init__(yL, yR)
        Ch, Minv = self.Ch, self.Minv
        # the springs add to the wheelset's own matrices; inputs dQ -> (w, dw) of the plate
        Ks, Bs = Ch.T @ np.diag(self.k) @ Ch, Ch.T @ np.diag(self.b) @ Ch
        self.A[2:, :2] -= Minv @ Ks
        self.A[2:, 2:] -= Minv @ Bs
        self.Bin[2:, :2] = Minv @ Ch.T @ np.diag(self.k)
        self.Bdw = np.vstack([np.zeros((2, 2)), Minv @ Ch.T @ np.diag(self.b)])
        self.w_in = np.zeros(2)
        self.dw_in = np.zeros(2)
        self.w_end = np.zeros(2)

    def disc(self, dt: float):
        if dt not in self._cache:
            Z = np.zeros((12, 12))
            Z[:4, :4] = self.A
            Z[:4, 4:10] = self.Bin      # (w, r, dr)
            Z[:4, 10:12] = self.Bdw     # dw
            Z[6:8, 8:10] = np.eye(2)    # r' = dr
            Z[4:6, 10:12] = np.eye(2)   # w' = dw
            E = expm(Z * dt)
            self._cache[dt] = (E[:4, :4], E[:4, 4:12])
        return self._cache[dt]

    def step(self, dt: float) -> None:
        Phi, Gam = self.disc(dt)
        end = self.w_in + self.dw_in * dt
        slope = (end - self.w_end) / dt           # continuous: from where w ended
        self.x = Phi @ self.post() + Gam @ np.concatenate([self.w_end, self.r, self.dr, slope])
        self.r_end = self.r + self.dr * dt
        self.w_end = end

    def S(self) -> np.ndarray:
        """Forces on the body from its own state and its own continuous w (no feedthrough of
        w; dw as set)."""
        h, dh = self.h()
        return -self.k * (self.w_end - h) - self.b * (self.dw_in - dh)


class Loop2:
    """Body + two spring wheelsets (the second coupling form), generic Jacobi."""

    def __init__(self, mdl: PlateModel):
        p = mdl.p
        self.mdl = mdl
        self.body = Body(mdl)
        self.ws = [SpringWheelset(p.ly1, p.ly4, p.k[list(FRONT)], p.b[list(FRONT)]),
                   SpringWheelset(p.ly2, p.ly3, p.k[list(REAR)], p.b[list(REAR)])]

    def forces(self) -> np.ndarray:
        S = np.zeros(4)
        for w, sup in zip(self.ws, (FRONT, REAR)):
            S[list(sup)] = w.S()
        return S

    def start(self, state7: np.ndarray, r0: np.ndarray, dr0: np.ndarray) -> None:
        """From the monolithic statics (one consistent equilibrium)."""
        self.body.s = np.concatenate([state7[:3], np.zeros(3)])
        w, dw = self.body.w()
        for i, (ws, sup) in enumerate(zip(self.ws, (FRONT, REAR))):
            ws.x = np.concatenate([state7[3 + 2 * i:5 + 2 * i], np.zeros(2)])
            ws.r, ws.dr, ws.r_end = r0[list(sup)].copy(), dr0[list(sup)].copy(), r0[list(sup)].copy()
            ws.w_in, ws.dw_in, ws.w_end = w[list(sup)].copy(), dw[list(sup)].copy(), w[list(sup)].copy()
        self.body.S = self.forces()

    def step(self, dt: float, scheme: str, r: np.ndarray, dr: np.ndarray) -> np.ndarray:
        self.body.step(dt)
        for ws in self.ws:
            ws.step(dt)
        S = self.forces()              # generic: read everything, then set everything
        w, dw = self.body.w()
        for ws, sup in zip(self.ws, (FRONT, REAR)):
            ws.w_in, ws.dw_in = w[list(sup)].copy(), dw[list(sup)].copy()
            ws.r, ws.dr = r[list(sup)].copy(), dr[list(sup)].copy()
        self.body.S = S
        return S

    def pack(self) -> np.ndarray:
        return np.concatenate([self.body.s, self.body.S, *[np.concatenate(
            [w.x, w.r_end, w.w_in, w.dw_in, w.w_end]) for w in self.ws]])

    def unpack(self, X: np.ndarray) -> None:
        self.body.s, self.body.S = X[:6].copy(), X[6:10].copy()
        for i, w in enumerate(self.ws):
            o = 10 + 12 * i
            w.x, w.r_end = X[o:o + 4].copy(), X[o + 4:o + 6].copy()
            w.w_in, w.dw_in, w.w_end = X[o + 6:o + 8].copy(), X[o + 8:o + 10].copy(), X[o + 10:o + 12].copy()
            w.r, w.dr = np.zeros(2), np.zeros(2)

    size = 34


class Loop3:
    """Motion both ways: the plate (its springs, inputs h, dh) and spring wheelsets (the same
    springs, inputs the plate's w, dw above them) exchange only motions, which are states on
    both sides: no output depends on an input directly, so a generic Jacobi master reads
    everything fresh. Each side integrates the springs with the other's motion extrapolated."""

    def __init__(self, mdl: PlateModel, mode: str):
        p = mdl.p
        self.mdl = mdl
        self.plate = Plate(mdl, mode)
        self.ws = [SpringWheelset(p.ly1, p.ly4, p.k[list(FRONT)], p.b[list(FRONT)]),
                   SpringWheelset(p.ly2, p.ly3, p.k[list(REAR)], p.b[list(REAR)])]

    def plate_w(self) -> tuple[np.ndarray, np.ndarray]:
        """w_j, dw_j as the plate reports them now (exact mode: after the jump of the inputs set)."""
        st, G = self.plate.st, self.mdl.G
        s = st.post_jump(self.plate.h) if self.plate.mode == "exact" else st.s
        return G.T @ s[:3], G.T @ s[3:]

    def start(self, state7: np.ndarray, r0: np.ndarray, dr0: np.ndarray) -> None:
        h = np.zeros(4)
        for i, (ws, sup) in enumerate(zip(self.ws, (FRONT, REAR))):
            ws.x = np.concatenate([state7[3 + 2 * i:5 + 2 * i], np.zeros(2)])
            ws.r, ws.dr, ws.r_end = r0[list(sup)].copy(), dr0[list(sup)].copy(), r0[list(sup)].copy()
            h[list(sup)] = ws.h()[0]
        self.plate.st.set_state(StepperState(np.concatenate([state7[:3], np.zeros(3)]), h))
        self.plate.h, self.plate.dh = h, np.zeros(4)
        w, dw = self.plate_w()
        for ws, sup in zip(self.ws, (FRONT, REAR)):
            ws.w_in, ws.dw_in, ws.w_end = w[list(sup)].copy(), dw[list(sup)].copy(), w[list(sup)].copy()

    def step(self, dt: float, scheme: str, r: np.ndarray, dr: np.ndarray) -> np.ndarray:
        self.plate.step(dt)
        for ws in self.ws:
            ws.step(dt)
        w, dw = self.plate_w()         # generic: read everything, then set everything
        h, dh = np.zeros(4), np.zeros(4)
        for ws, sup in zip(self.ws, (FRONT, REAR)):
            h[list(sup)], dh[list(sup)] = ws.h()
        for ws, sup in zip(self.ws, (FRONT, REAR)):
            ws.w_in, ws.dw_in = w[list(sup)].copy(), dw[list(sup)].copy()
            ws.r, ws.dr = r[list(sup)].copy(), dr[list(sup)].copy()
        self.plate.h, self.plate.dh = h, dh
        return self.plate.S()

    def pack(self) -> np.ndarray:
        st = self.plate.st
        return np.concatenate([st.s, st.h_end, self.plate.h, self.plate.dh, *[np.concatenate(
            [w.x, w.r_end, w.w_in, w.dw_in, w.w_end]) for w in self.ws]])

    def unpack(self, X: np.ndarray) -> None:
        self.plate.st.set_state(StepperState(X[:6], X[6:10]))
        self.plate.h, self.plate.dh = X[10:14].copy(), X[14:18].copy()
        for i, w in enumerate(self.ws):
            o = 18 + 12 * i
            w.x, w.r_end = X[o:o + 4].copy(), X[o + 4:o + 6].copy()
            w.w_in, w.dw_in, w.w_end = X[o + 6:o + 8].copy(), X[o + 8:o + 10].copy(), X[o + 10:o + 12].copy()
            w.r, w.dr = np.zeros(2), np.zeros(2)


def one_step_map(loop, dt: float, scheme: str) -> np.ndarray:
    n = len(loop.pack())
    T = np.empty((n, n))
    z = np.zeros(4)
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        loop.unpack(e)
        loop.step(dt, scheme, z, z)
        T[:, i] = loop.pack()
    return T


def spectral_radius(loop, dt: float, scheme: str) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(one_step_map(loop, dt, scheme)))))


def unstable_mode_frequency(loop, dt: float, scheme: str) -> float:
    """Hz of the eigenvalue of largest modulus: angle / (2 pi dt)."""
    lam = np.linalg.eigvals(one_step_map(loop, dt, scheme))
    i = int(np.argmax(np.abs(lam)))
    return float(abs(np.angle(lam[i])) / (2 * np.pi * dt))


# --- the monolithic 7-DOF reference --------------------------------------------------------------
class Monolithic:
    """q = (w, phi_x, phi_y, z_f, theta_f, z_r, theta_r); exact step, rail r + dr (t - t_k)."""

    def __init__(self, mdl: PlateModel):
        p = mdl.p
        self.mdl = mdl
        H = np.zeros((4, 4))       # axle-box heights of supports 1..4 from (z_f, th_f, z_r, th_r)
        H[0, :2] = [1, -p.ly1]
        H[3, :2] = [1, p.ly4]
        H[1, 2:] = [1, -p.ly2]
        H[2, 2:] = [1, p.ly3]
        U = np.zeros((4, 4))       # wheel heights of wheels 1..4
        U[0, :2] = [1, -E0]
        U[3, :2] = [1, E0]
        U[1, 2:] = [1, -E0]
        U[2, 2:] = [1, E0]
        self.D = np.hstack([mdl.G.T, -H])          # spring deflections delta_j
        self.E = np.hstack([np.zeros((4, 3)), U])  # wheel heights u_j
        M = np.zeros((7, 7))
        M[:3, :3] = mdl.M
        M[3:, 3:] = np.diag([M_WS, J_WS, M_WS, J_WS])
        K = self.D.T @ np.diag(p.k) @ self.D + K_C * self.E.T @ self.E
        B = self.D.T @ np.diag(p.b) @ self.D + B_C * self.E.T @ self.E
        Minv = np.linalg.inv(M)
        A = np.zeros((14, 14))
        A[:7, 7:] = np.eye(7)
        A[7:, :7] = -Minv @ K
        A[7:, 7:] = -Minv @ B
        self.A, self.K = A, K
        self.Bin = np.vstack([np.zeros((7, 8)), Minv @ self.E.T @ np.hstack([K_C * np.eye(4), B_C * np.eye(4)])])
        self.jump = Minv @ self.E.T * B_C
        self.k, self.b = p.k, p.b
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def disc(self, dt: float):
        if dt not in self._cache:
            Z = np.zeros((22, 22))
            Z[:14, :14] = self.A
            Z[:14, 14:22] = self.Bin
            Z[14:18, 18:22] = np.eye(4)
            E = expm(Z * dt)
            self._cache[dt] = (E[:14, :14], E[:14, 14:22])
        return self._cache[dt]

    def equilibrium(self, r0: np.ndarray) -> np.ndarray:
        q = np.linalg.solve(self.K, K_C * self.E.T @ r0)
        return np.concatenate([q, np.zeros(7)])

    def run(self, t: np.ndarray, r: np.ndarray, dr: np.ndarray, sub: int = 1):
        """States at t (rows) and support forces S_j; the rail between samples is the secant
        (continuous) when sub > 1 refines a coarse grid, else r_k + dr_k (t - t_k) with jumps."""
        dt = (t[1] - t[0])
        x = self.equilibrium(r[0])
        Phi, Gam = self.disc(dt)
        X = np.empty((len(t), 14))
        X[0] = x
        r_end = r[0]
        for k in range(len(t) - 1):
            x = x + np.concatenate([np.zeros(7), self.jump @ (r[k] - r_end)])
            x = Phi @ x + Gam @ np.concatenate([r[k], dr[k]])
            r_end = r[k] + dr[k] * dt
            X[k + 1] = x
        return X

    def forces(self, X: np.ndarray) -> np.ndarray:
        d, dd = X[:, :7] @ self.D.T, X[:, 7:] @ self.D.T
        return -self.k * d - self.b * dd


def reference(mono: Monolithic, track, stop: float, dt_ref: float = 1e-5):
    """Monolithic run on a fine grid, rail as the secant of its exact samples (continuous)."""
    t = dt_ref * np.arange(int(round(stop / dt_ref)) + 1)
    r = track.h(t)
    sec = np.diff(r, axis=0) / dt_ref
    sec = np.vstack([sec, sec[-1]])
    X = mono.run(t, r, sec)
    return t, X


def cosim(mdl, mode, scheme, track, stop, dt):
    t = dt * np.arange(int(round(stop / dt)) + 1)
    r, dr = track.h(t), track.dh(t)
    loop = Loop(mdl, mode)
    loop.start(r[0], dr[0])
    q = np.empty((len(t), 3))
    S = np.empty((len(t), 4))
    q[0] = loop.plate.st.s[:3]
    S[0] = loop.plate.S()
    for k in range(len(t) - 1):
        S[k + 1] = loop.step(dt, scheme, r[k + 1], dr[k + 1])
        if not np.all(np.isfinite(S[k + 1])) or np.max(np.abs(S[k + 1])) > 1e12:
            q[k + 1:] = np.nan
            S[k + 1:] = np.nan
            break
        q[k + 1] = loop.plate.st.s[:3]
    return t, q, S


def errors(mdl, t, q, S, t_ref, X_ref, S_ref):
    """Displacement error (w_j above the supports) and force error, each relative to its peak."""
    stride = int(round((t[1] - t[0]) / (t_ref[1] - t_ref[0])))
    w_ref = X_ref[::stride, :3] @ mdl.G
    S_r = S_ref[::stride]
    w = q @ mdl.G
    n = min(len(w), len(w_ref))
    ew = np.max(np.abs(w[:n] - w_ref[:n])) / np.max(np.abs(w_ref))
    eS = np.max(np.abs(S[:n] - S_r[:n])) / np.max(np.abs(S_r))
    return ew, eS


def stability_edges(make, scheme, dts):
    """Spectral radius on a grid of dt; the edges of unstable intervals by bisection."""
    loop = make()
    rho = np.array([spectral_radius(loop, dt, scheme) for dt in dts])
    unstable = rho > 1 + 1e-12
    edges = []
    for i in range(len(dts) - 1):
        if unstable[i] != unstable[i + 1]:
            a, b = dts[i], dts[i + 1]
            for _ in range(40):
                c = np.sqrt(a * b)
                if (spectral_radius(loop, c, scheme) > 1 + 1e-12) == unstable[i]:
                    a = c
                else:
                    b = c
            edges.append(float(np.sqrt(a * b)))
    return rho, edges


def cosim2(mdl, track, stop, dt):
    t = dt * np.arange(int(round(stop / dt)) + 1)
    r, dr = track.h(t), track.dh(t)
    loop = Loop2(mdl)
    loop.start(Monolithic(mdl).equilibrium(r[0]), r[0], dr[0])
    q = np.empty((len(t), 3))
    S = np.empty((len(t), 4))
    q[0], S[0] = loop.body.s[:3], loop.forces()
    for k in range(len(t) - 1):
        S[k + 1] = loop.step(dt, "generic", r[k + 1], dr[k + 1])
        q[k + 1] = loop.body.s[:3]
    return t, q, S


def cosim3(mdl, mode, track, stop, dt):
    t = dt * np.arange(int(round(stop / dt)) + 1)
    r, dr = track.h(t), track.dh(t)
    loop = Loop3(mdl, mode)
    loop.start(Monolithic(mdl).equilibrium(r[0]), r[0], dr[0])
    q = np.empty((len(t), 3))
    S = np.empty((len(t), 4))
    q[0], S[0] = loop.plate.st.s[:3], loop.plate.S()
    for k in range(len(t) - 1):
        S[k + 1] = loop.step(dt, "generic", r[k + 1], dr[k + 1])
        q[k + 1] = loop.plate.st.s[:3]
    return t, q, S


CASES = {  # name: (loop factory given the model, scheme)
    "form 1 exact, generic Jacobi": (lambda m: Loop(m, "exact"), "generic"),
    "form 1 exact, ordered Jacobi": (lambda m: Loop(m, "exact"), "ordered"),
    "form 1 continuous, generic": (lambda m: Loop(m, "continuous"), "generic"),
    "form 1 continuous, ordered": (lambda m: Loop(m, "continuous"), "ordered"),
    "diag: generic, fresh h only": (lambda m: Loop(m, "exact"), "fresh-h"),
    "diag: generic, fresh dh only": (lambda m: Loop(m, "exact"), "fresh-dh"),
    "form 2 (forces in), generic": (lambda m: Loop2(m), "generic"),
    "motion both ways exact, generic": (lambda m: Loop3(m, "exact"), "generic"),
    "motion both ways cont., generic": (lambda m: Loop3(m, "continuous"), "generic"),
    "motion both ways spread, generic": (lambda m: Loop3(m, "spread"), "generic"),
}


def main(argv: list[str]) -> int:
    mdl = PlateModel(wagon())
    dts = np.geomspace(1e-4, 0.5, 80)
    print("spectral radius of the coupled one-step map (rail at rest), dt 0.1 ms .. 0.5 s;")
    print("unstable intervals (edges by bisection) and the frequency of the growing mode")
    for name, (make, scheme) in CASES.items():
        rho, edges = stability_edges(lambda: make(mdl), scheme, dts)
        un = dts[rho > 1 + 1e-12]
        f = ""
        if len(un):
            f = f"; growing mode {unstable_mode_frequency(make(mdl), float(un[0]), scheme):.0f} Hz at {un[0] * 1e3:.2f} ms"
        ranges = ", ".join(f"{e * 1e3:.4g}" for e in edges)
        print(f"  {name:32s} max rho {rho.max():.5f}; edges [ms] {ranges or '-'}{f}")
    p = mdl.p
    cases = [c for c in CASES if not c.startswith("diag")]
    for name, spec, v in (("FRA4 120 km/h", "FRA4", 120.0), ("German low 160 km/h", "GERMAN_LOW", 160.0)):
        veh = Vehicle(v=v * KMH, lx=tuple(p.lx), ly=tuple(p.ly))
        track = rail_track(veh, spec, seed=1, n_harmonics=512)
        stop = 1.0
        mono = Monolithic(mdl)
        t_ref, X_ref = reference(mono, track, stop)
        S_ref = mono.forces(X_ref)
        print(f"\n{name}, 0..{stop} s: max error / peak of (w_j, S_j) against the monolithic "
              "model (0.01 ms, continuous rail)")
        print("  dt [ms]  monolithic same dt  | " + " | ".join(cases))
        for dt in (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4):
            t = dt * np.arange(int(round(stop / dt)) + 1)
            Xm = mono.run(t, track.h(t), track.dh(t))
            ew, eS = errors(mdl, t, Xm[:, :3], mono.forces(Xm), t_ref, X_ref, S_ref)
            row = [f"{ew:.2e} {eS:.2e}"]
            for c in cases:
                make, scheme = CASES[c]
                if c.startswith("form 2"):
                    tt, q, S = cosim2(mdl, track, stop, dt)
                elif c.startswith("motion"):
                    mode = "exact" if "exact" in c else "spread" if "spread" in c else "continuous"
                    tt, q, S = cosim3(mdl, mode, track, stop, dt)
                else:
                    tt, q, S = cosim(mdl, make(mdl).plate.mode, scheme, track, stop, dt)
                ew, eS = errors(mdl, tt, q, S, t_ref, X_ref, S_ref)
                row.append(f"{ew:.2e} {eS:.2e}")
            print(f"  {dt * 1e3:5.2f}  " + " | ".join(row))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
