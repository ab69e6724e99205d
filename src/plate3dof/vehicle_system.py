"""The plate on carriers on the ground: one monolithic linear vehicle model (issue 18, item 1).

The plate (3 DOF, docs/model.md) stands on its four spring-damper supports; their lower ends
are no longer prescribed heights h_j but the axle boxes of carriers, bodies of their own that
stand on the ground through contact elements (Kelvin: stiffness and damping in parallel):

- the railway wagon: two rigid wheelsets (plate3dof.wheelset: bounce z and roll theta), the
  front one under supports 1 (left) and 4 (right), the rear one under 2 and 3, each wheel on
  the rail through the wheel-rail element k_c, b_c: 3 + 2 * 2 = 7 DOF;
- the road variant (it falls out of the same code): one unsprung mass per support on its
  tyre: 3 + 4 = 7 DOF too.

Inputs are the ground heights r_i under the contacts (wheel i below support i: 1 front left,
2 rear left, 3 rear right, 4 front right) and their rates. Every spring and contact is one
element e with deflection delta_e = c_e . q - r_e (r_e = 0 for the plate's springs, whose
delta_j = w_j - h_j is the plate's) and compression force F_e = F0_e - k_e delta_e - b_e ddelta_e:

    K = sum_e k_e c_e c_e^T,  B = sum_e b_e c_e c_e^T,  Fu = sum_e k_e c_e d_e^T,  Fdu = (b_e)

a plate3dof.linear_system.LinearSystem with the plate's exact first-order-hold step. States are
deviations from the static equilibrium on r = 0: gravity (the plate's weight at T, each
carrier's at its centre) is carried by the elements' static forces F0_e = -k_e c_e . q_s with
K q_s = f_g. So the spring loads Q0_j are those of the whole vehicle: they equal the plate
alone's when the carriers' static sinkage and roll do not twist the four axle boxes out of a
plane (the wagon: equal springs, equal contacts; to 1e-15), and differ where they do. The
contact loads N0_i include the carriers' weight: sum N0_i = (m + sum m_c) g.
No FMI import.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple, Sequence

import numpy as np

from .linear_system import FOHStepper, LinearSystem, SystemState, march
from .model import PlateModel
from .outputs import OUTPUTS as PLATE_OUTPUTS
from .params import ParameterError, PlateParams, check_point
from .results import VehicleResult  # noqa: F401  (also vehicle_system.VehicleResult, as before)
from .wheelset import WheelsetParams

N_SUPPORTS = 4


class OutputSpec(NamedTuple):
    name: str
    unit: str
    description: str


@dataclass(frozen=True, eq=False)
class Carrier:
    """A body under some of the plate's supports. dofs: names of its coordinates (the first one
    vertical, up); M: its mass matrix; weight: its mass (gravity acts on the first coordinate);
    supports: (support index 0..3, row a) with the axle-box height h_j = a . q_c; contacts:
    (input index, row c, k, b) with the contact point's height c . q_c over ground r_i."""

    name: str
    dofs: tuple[str, ...]
    M: np.ndarray
    weight: float
    supports: tuple[tuple[int, np.ndarray], ...]
    contacts: tuple[tuple[int, np.ndarray, float, float], ...]

    @property
    def n(self) -> int:
        return len(self.dofs)


def wheelset_carrier(ws: WheelsetParams, left: int, right: int, name: str) -> Carrier:
    """A rigid wheelset (z, theta) under supports `left` and `right` (0-based), its wheels on
    the rails of the same indices. Its Q0_L, Q0_R are not used: the vehicle has its own statics."""
    return Carrier(name, (f"z_{name}", f"theta_{name}"), np.diag([ws.m_ws, ws.J_ws]), ws.m_ws,
                   ((left, np.array([1.0, -ws.y_L])), (right, np.array([1.0, ws.y_R]))),
                   ((left, np.array([1.0, -ws.e0]), ws.k_c, ws.b_c),
                    (right, np.array([1.0, ws.e0]), ws.k_c, ws.b_c)))


def wheel_carrier(j: int, m_u: float, k_t: float, b_t: float) -> Carrier:
    """The road variant's unsprung mass under support j (0-based) on its tyre (k_t, b_t)."""
    for name, v, ok in (("m_u", m_u, m_u > 0), ("k_t", k_t, k_t > 0), ("b_t", b_t, b_t >= 0)):
        if not (isinstance(v, (int, float)) and np.isfinite(v) and ok):
            raise ParameterError(name, v, f"{name} {'>=' if name == 'b_t' else '>'} 0 and finite")
    one = np.array([1.0])
    return Carrier(f"u{j + 1}", (f"z_u{j + 1}",), np.array([[float(m_u)]]), float(m_u),
                   ((j, one),), ((j, one, float(k_t), float(b_t)),))


@dataclass(frozen=True, eq=False)
class VehicleSystem:
    """The plate on its carriers: matrices, statics, outputs. q = (w, phi_x, phi_y, carriers'
    coordinates in order), s = (q, qd); inputs r (n_contacts,) and dr."""

    plate: PlateParams
    carriers: tuple[Carrier, ...]
    xA: float = 0.0
    yA: float = 0.0
    plate_model: PlateModel = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "carriers", tuple(self.carriers))
        object.__setattr__(self, "plate_model", PlateModel(self.plate))
        xA, yA = check_point(self.xA, self.yA)
        object.__setattr__(self, "xA", xA)
        object.__setattr__(self, "yA", yA)
        carried = sorted(j for c in self.carriers for j, _ in c.supports)
        if carried != list(range(N_SUPPORTS)):
            raise ParameterError("carriers", [c.name for c in self.carriers],
                                 "every one of the plate's four supports must stand on exactly "
                                 f"one carrier (carried supports: {[j + 1 for j in carried]})")
        inputs = sorted(i for c in self.carriers for i, *_ in c.contacts)
        if inputs != list(range(len(inputs))):
            raise ParameterError("carriers", [c.name for c in self.carriers],
                                 "each ground input 1..n must have exactly one contact "
                                 f"(contacts on inputs: {[i + 1 for i in inputs]})")

    # --- layout ---------------------------------------------------------------------------------
    @cached_property
    def offsets(self) -> tuple[int, ...]:
        """Index of each carrier's first coordinate in q."""
        out, o = [], 3
        for c in self.carriers:
            out.append(o)
            o += c.n
        return tuple(out)

    @property
    def n(self) -> int:
        return 3 + sum(c.n for c in self.carriers)

    @property
    def n_contacts(self) -> int:
        return sum(len(c.contacts) for c in self.carriers)

    @cached_property
    def dofs(self) -> tuple[str, ...]:
        return ("w", "phi_x", "phi_y") + tuple(d for c in self.carriers for d in c.dofs)

    @cached_property
    def axle_rows(self) -> np.ndarray:
        """(4, n): h_j = row_j . q, the height of support j's lower end (its axle box)."""
        H = np.zeros((N_SUPPORTS, self.n))
        for c, o in zip(self.carriers, self.offsets):
            for j, a in c.supports:
                H[j, o:o + c.n] = a
        return H

    @cached_property
    def contact_rows(self) -> np.ndarray:
        """(n_contacts, n): the contact points' heights (wheel i's u_i) as rows of q."""
        U = np.zeros((self.n_contacts, self.n))
        for c, o in zip(self.carriers, self.offsets):
            for i, row, _, _ in c.contacts:
                U[i, o:o + c.n] = row
        return U

    @cached_property
    def contact_kb(self) -> tuple[np.ndarray, np.ndarray]:
        k, b = np.zeros(self.n_contacts), np.zeros(self.n_contacts)
        for c in self.carriers:
            for i, _, ki, bi in c.contacts:
                k[i], b[i] = ki, bi
        return k, b

    @cached_property
    def spring_rows(self) -> np.ndarray:
        """(4, n): the plate's spring deflections delta_j = w_j - h_j as rows of q."""
        S = -self.axle_rows
        S[:, :3] += self.plate_model.G.T
        return S

    # --- matrices -------------------------------------------------------------------------------
    def _elements(self):
        """(c (n,), d (n_contacts,), k, b) of every element: the four springs, then the contacts."""
        p, zero = self.plate, np.zeros(self.n_contacts)
        for j in range(N_SUPPORTS):
            yield self.spring_rows[j], zero, p.k[j], p.b[j]
        k, b = self.contact_kb
        for i in range(self.n_contacts):
            d = np.zeros(self.n_contacts)
            d[i] = 1.0
            yield self.contact_rows[i], d, k[i], b[i]

    @cached_property
    def M(self) -> np.ndarray:
        M = np.zeros((self.n, self.n))
        M[:3, :3] = self.plate_model.M
        for c, o in zip(self.carriers, self.offsets):
            M[o:o + c.n, o:o + c.n] = c.M
        return M

    @cached_property
    def system(self) -> LinearSystem:
        """Sums element by element (not by BLAS): K and B exactly symmetric."""
        els = list(self._elements())
        K = sum(k * np.outer(c, c) for c, _, k, _ in els)
        B = sum(b * np.outer(c, c) for c, _, _, b in els)
        Fu = sum(k * np.outer(c, d) for c, d, k, _ in els)
        Fdu = sum(b * np.outer(c, d) for c, d, _, b in els)
        return LinearSystem(self.M, B, K, Fu, Fdu)

    @property
    def K(self) -> np.ndarray:
        return self.system.K

    @property
    def B(self) -> np.ndarray:
        return self.system.B

    @property
    def A(self) -> np.ndarray:
        return self.system.A

    # --- statics --------------------------------------------------------------------------------
    @cached_property
    def gravity(self) -> np.ndarray:
        """Generalised weight forces: the plate's at T, each carrier's on its vertical coordinate."""
        f = np.zeros(self.n)
        f[0] = -self.plate.m * self.plate.g
        for c, o in zip(self.carriers, self.offsets):
            f[o] = -c.weight * self.plate.g
        return f

    @cached_property
    def static_deflection(self) -> np.ndarray:
        """q_s with K q_s = f_g: the sag from the unloaded springs to the static equilibrium."""
        return np.linalg.solve(self.K, self.gravity)

    @cached_property
    def static_spring_loads(self) -> np.ndarray:
        """Q0_j (4,), compression positive: the plate's springs in the vehicle's equilibrium."""
        return -self.plate.k * (self.spring_rows @ self.static_deflection)

    @cached_property
    def static_contact_loads(self) -> np.ndarray:
        """N0_i (n_contacts,): they carry everything, sum N0_i = (m + sum m_c) g."""
        return -self.contact_kb[0] * (self.contact_rows @ self.static_deflection)

    @property
    def total_weight(self) -> float:
        return (self.plate.m + sum(c.weight for c in self.carriers)) * self.plate.g

    def equilibrium(self, r: np.ndarray) -> np.ndarray:
        return self.system.equilibrium(r)

    # --- outputs: y = C s + Du r + Ddu dr + y0 ----------------------------------------------------
    @cached_property
    def _outputs(self) -> tuple[tuple[OutputSpec, ...], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n, nc, p = self.n, self.n_contacts, self.plate
        A, Bu, Bdu = self.system.A, self.system.Bu, self.system.Bdu
        specs: list[OutputSpec] = []
        rows: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

        def add(spec_list, C, Du=None, Ddu=None, y0=None):
            m = len(spec_list)
            specs.extend(spec_list)
            rows.append((np.atleast_2d(C), np.zeros((m, nc)) if Du is None else np.atleast_2d(Du),
                         np.zeros((m, nc)) if Ddu is None else np.atleast_2d(Ddu),
                         np.zeros(m) if y0 is None else np.asarray(y0, float)))

        def pos(R):
            return np.hstack([R, np.zeros_like(R)])

        def vel(R):
            return np.hstack([np.zeros_like(R), R])

        def acc(R):
            return R @ A[n:], R @ Bu[n:], R @ Bdu[n:]

        plate_specs = {o.name: o for o in PLATE_OUTPUTS}

        def named(stem, count=4):
            return [plate_specs[f"{stem}{j}"] for j in range(1, count + 1)]

        I = np.eye(n)
        Pq = I[:3]
        GT = np.hstack([self.plate_model.G.T, np.zeros((4, n - 3))])
        kd, bd = np.diag(p.k), np.diag(p.b)
        D = self.spring_rows
        S_C = np.hstack([-kd @ D, -bd @ D])
        Q0 = self.static_spring_loads
        inv_q0 = np.divide(1.0, Q0, out=np.zeros(4), where=Q0 != 0)
        add([plate_specs[s] for s in ("w", "phi_x", "phi_y")], pos(Pq))
        add([plate_specs[s] for s in ("dw", "dphi_x", "dphi_y")], vel(Pq))
        add([plate_specs[s] for s in ("ddw", "ddphi_x", "ddphi_y")], *acc(Pq))
        add(named("w"), pos(GT))
        add(named("dw"), vel(GT))
        add(named("ddw"), *acc(GT))
        add(named("delta"), pos(D))
        add([OutputSpec(f"Phi{j}", "N", f"excitation force of support {j} through its spring, "
                        f"k{j} h{j} + b{j} dh{j} (h{j} the axle-box height)") for j in range(1, 5)],
            np.hstack([kd @ self.axle_rows, bd @ self.axle_rows]))
        add(named("S"), S_C)
        add([OutputSpec(f"Q{j}", "N", f"spring load of support {j} incl. the vehicle's static "
                        f"load, Q0_{j} + S{j} (< 0: the spring would lift off)") for j in range(1, 5)],
            S_C, y0=Q0)
        add(named("unload"), -inv_q0[:, None] * S_C)
        gA = np.zeros(n)
        gA[:3] = (1.0, -self.yA, self.xA)
        gA = gA[None, :]
        a_C, a_Du, a_Ddu = acc(gA)
        add([plate_specs[s] for s in ("wA", "dwA", "ddwA")], np.vstack([pos(gA), vel(gA), a_C]),
            np.vstack([np.zeros((2, nc)), a_Du]), np.vstack([np.zeros((2, nc)), a_Ddu]))
        # carriers' motion
        Pc = I[3:]
        cd = self.dofs[3:]
        add([OutputSpec(d, "rad" if d.startswith("theta") else "m", f"carrier coordinate {d}")
             for d in cd], pos(Pc))
        add([OutputSpec(f"d{d}", "rad/s" if d.startswith("theta") else "m/s", f"rate of {d}")
             for d in cd], vel(Pc))
        add([OutputSpec(f"dd{d}", "rad/s2" if d.startswith("theta") else "m/s2",
                        f"acceleration of {d}") for d in cd], *acc(Pc))
        add([OutputSpec(f"h{j}", "m", f"axle-box height under support {j} (the plate's h{j})")
             for j in range(1, 5)], pos(self.axle_rows))
        add([OutputSpec(f"dh{j}", "m/s", f"axle-box rate under support {j} (the plate's dh{j})")
             for j in range(1, 5)], vel(self.axle_rows))
        k, b = self.contact_kb
        N0 = self.static_contact_loads
        U = self.contact_rows
        N_C = np.hstack([-k[:, None] * U, -b[:, None] * U])
        add([OutputSpec(f"N{i}", "N", f"contact force of wheel {i} on the ground, N0_{i} + "
                        f"k (r{i} - u{i}) + b (dr{i} - du{i}) (< 0: lift-off)")
             for i in range(1, nc + 1)], N_C, np.diag(k), np.diag(b), N0)
        inv_n0 = np.divide(1.0, N0, out=np.zeros(nc), where=N0 != 0)
        add([OutputSpec(f"unloadN{i}", "1", f"wheel unloading of wheel {i}, (N0_{i} - N{i})/N0_{i}")
             for i in range(1, nc + 1)], -inv_n0[:, None] * N_C, -np.diag(inv_n0 * k),
            -np.diag(inv_n0 * b))
        C, Du, Ddu, y0 = (np.concatenate([r[i] for r in rows]) for i in range(4))
        return tuple(specs), C, Du, Ddu, y0

    @property
    def outputs(self) -> tuple[OutputSpec, ...]:
        return self._outputs[0]

    @cached_property
    def output_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.outputs)

    @cached_property
    def output_index(self) -> dict[str, int]:
        return {nm: i for i, nm in enumerate(self.output_names)}

    @property
    def output_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(C, Du, Ddu, y0) in `output_names` order."""
        return self._outputs[1:]

    def output(self, s: np.ndarray, r: np.ndarray, dr: np.ndarray) -> np.ndarray:
        """Outputs (..., n_outputs) for states s (..., 2n) just after any jump and inputs r, dr."""
        C, Du, Ddu, y0 = self.output_matrices
        return np.asarray(s) @ C.T + np.asarray(r) @ Du.T + np.asarray(dr) @ Ddu.T + y0

    def dependencies(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Which r_i and dr_i each output depends on directly (the damper-jump rule included:
        a jump of r moves the state by Bdu J at once), as plate3dof.outputs.OutputMap's."""
        C, Du, Ddu, _ = self.output_matrices
        r_total = C @ self.system.Bdu + Du
        return {nm: (r_total[i] != 0, Ddu[i] != 0) for i, nm in enumerate(self.output_names)}

    # --- analysis -------------------------------------------------------------------------------
    def frequency_response(self, f_hz, outputs: Sequence[str]) -> np.ndarray:
        """Complex gains (n_f, n_outputs, n_contacts) from r_i (with dr_i = i omega r_i)."""
        from .modes import frf

        C, Du, Ddu, _ = self.output_matrices
        rows = [self.output_index[nm] for nm in outputs]
        sy = self.system
        return frf(sy.A, sy.Bu, sy.Bdu, C[rows], Du[rows], Ddu[rows],
                   np.atleast_1d(np.asarray(f_hz, dtype=float)))

    def modes(self) -> "SystemModes":
        return system_modes(self.system, self.dofs)

    def stepper(self, state: SystemState | None = None) -> FOHStepper:
        return FOHStepper(self.system, state)


@dataclass(frozen=True)
class SystemModes:
    """Eigenvalue pairs of a LinearSystem's state matrix, ascending |lambda|: natural frequency
    |lambda|/(2 pi), damped Im(lambda)/(2 pi), damping ratio -Re/|lambda|, shapes (q part,
    largest entry real +1) and each coordinate's share of the kinetic energy diag(M) v^2.
    Real (overdamped) eigenvalues are listed apart in `real_hz` (|lambda|/(2 pi))."""

    natural_hz: np.ndarray
    damped_hz: np.ndarray
    damping_ratio: np.ndarray
    shapes: np.ndarray
    participation: np.ndarray
    dofs: tuple[str, ...]
    real_hz: np.ndarray

    @property
    def labels(self) -> list[str]:
        return [self.dofs[int(np.argmax(self.participation[:, i]))] for i in range(len(self.natural_hz))]

    def table(self) -> str:
        rows = [f"{'mode':>4} {'f_n [Hz]':>10} {'f_d [Hz]':>10} {'zeta':>7}  dominant (share)"]
        for i, lab in enumerate(self.labels):
            rows.append(f"{i + 1:>4} {self.natural_hz[i]:10.3f} {self.damped_hz[i]:10.3f} "
                        f"{self.damping_ratio[i]:7.3f}  {lab} ({self.participation[:, i].max():.3f})")
        return "\n".join(rows)


def system_modes(sy: LinearSystem, dofs: Sequence[str]) -> SystemModes:
    n = sy.n
    lam, V = np.linalg.eig(sy.A)
    osc = lam.imag > 1e-12 * np.abs(lam)
    real = np.abs(lam[np.abs(lam.imag) <= 1e-12 * np.abs(lam)])
    lam, V = lam[osc], V[:, osc]
    order = np.argsort(np.abs(lam))
    lam, V = lam[order], V[:, order]
    Vq = V[:n]
    k = np.argmax(np.abs(Vq), axis=0)
    Vq = Vq * np.exp(-1j * np.angle(Vq[k, range(Vq.shape[1])]))
    Vq = Vq / Vq[k, range(Vq.shape[1])]
    energy = np.diag(sy.M)[:, None] * np.abs(Vq) ** 2
    return SystemModes(np.abs(lam) / (2 * np.pi), lam.imag / (2 * np.pi), -lam.real / np.abs(lam),
                       Vq.real, energy / energy.sum(axis=0), tuple(dofs), np.sort(real) / (2 * np.pi))


# --- builders -----------------------------------------------------------------------------------
def rail_vehicle(plate: PlateParams, front: WheelsetParams, rear: WheelsetParams,
                 xA: float = 0.0, yA: float = 0.0) -> VehicleSystem:
    """The plate on two rigid wheelsets: the front one under supports 1 (left) and 4 (right),
    the rear one under 2 (left) and 3 (right). The axle-box springs sit at the plate's support
    positions, so each wheelset's y_L, y_R must equal the plate's ly of those supports."""
    for ws, name, (l, r) in ((front, "front", (0, 3)), (rear, "rear", (1, 2))):
        for attr, j in (("y_L", l), ("y_R", r)):
            if getattr(ws, attr) != plate.ly[j]:
                raise ParameterError(f"{name}.{attr}", getattr(ws, attr),
                                     f"the axle-box spring sits at the plate's support {j + 1}: "
                                     f"{name}.{attr} = ly{j + 1} = {plate.ly[j]!r}")
    return VehicleSystem(plate, (wheelset_carrier(front, 0, 3, "ws1"),
                                 wheelset_carrier(rear, 1, 2, "ws2")), xA, yA)


def road_vehicle(plate: PlateParams, m_u, k_t, b_t, xA: float = 0.0, yA: float = 0.0) -> VehicleSystem:
    """The road variant: an unsprung mass m_u on a tyre (k_t, b_t) under each support (each a
    scalar or four values, support order)."""
    m_u, k_t, b_t = (np.broadcast_to(np.asarray(v, dtype=float), (4,)) for v in (m_u, k_t, b_t))
    return VehicleSystem(plate, tuple(wheel_carrier(j, float(m_u[j]), float(k_t[j]), float(b_t[j]))
                                      for j in range(4)), xA, yA)


def wagon_system(damped: bool = True, xA: float = 0.0, yA: float = 0.0, **wheelset_changes) -> VehicleSystem:
    """The loaded two-axle wagon of plate3dof.vehicles on its two wheelsets (7 DOF);
    wheelset_changes (k_c, b_c, m_ws, J_ws) go to vehicles.wagon_wheelsets."""
    from .vehicles import wagon, wagon_wheelsets

    p = wagon(damped=damped)
    front, rear = wagon_wheelsets(p, **wheelset_changes)
    return rail_vehicle(p, front, rear, xA, yA)


# --- runs -----------------------------------------------------------------------------------------
def simulate_vehicle(vs: VehicleSystem, r: np.ndarray, dr: np.ndarray, dt: float, t0: float = 0.0,
                     state: SystemState | None = None, on_inputs: bool = False,
                     unilateral: bool = False) -> VehicleResult:
    """The exact first-order-hold stepper over ground inputs sampled at t0 + k dt (rows of r,
    dr). Starts at rest in the r = 0 equilibrium (a first r(t0) != 0 acts as a step), or with
    on_inputs riding the ramp r(t0) + dr(t0) t (LinearSystem.on_ramp: the steady state of a
    vehicle on rails that rise at dr(t0); at rest on moving rails the stiff contacts would
    start the wheelsets with a velocity step), or in `state`. unilateral=True: wheels that
    lift off their rails (plate3dof.unilateral, docs/liftoff.md)."""
    r = np.asarray(r, dtype=float)
    dr = np.asarray(dr, dtype=float)
    if unilateral:   # wheels that lift off their rails (plate3dof.unilateral, docs/liftoff.md)
        from .unilateral import simulate_vehicle_unilateral
        return simulate_vehicle_unilateral(vs, r, dr, dt, t0, state, on_inputs)
    st = vs.stepper(state)
    if on_inputs and state is None:
        st.set_state(st.on_inputs(r[0], dr[0]))
    s = march(st, r, dr, dt)
    t = t0 + dt * np.arange(len(r))
    return VehicleResult(t, s, r, dr, vs.output(s, r, dr), vs.output_names)
