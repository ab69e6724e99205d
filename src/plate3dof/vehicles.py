"""The two-axle railway wagon of the paper's fig. 7 as a plate on four supports (pure, no FMI).

The paper gives no numbers for its wagon. This one is a loaded two-axle freight wagon of the
UIC kind with its load off-centre; each number says where it comes from, and where no
published value applies it is marked an engineering estimate. Supports 1..4 are the four
axle-box springs (1 front left, 2 rear left, 3 rear right, 4 front right, as in docs/model.md);
h_j is the rail height under wheel j. The plate is the sprung mass (car body + load): the
wheelsets sit on the rail and are not part of this model (plate3dof.vehicle_system adds them), so the static support loads Q0_j sum
to the sprung weight m g, and the unloading ratio dQ_j/Q0_j is that of the spring force (the
wheelsets' own weight would only add to Q0_j, so this ratio is the conservative one).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import PlateModel
from .params import G_STANDARD, Body, PlateParams
from .wheelset import WheelsetParams

# --- limits -----------------------------------------------------------------------------------
TWIST_UNLOADING_LIMIT = 0.6
"""Wheel unloading limit dQ/Q0 <= 0.6 of the twist test for safety against derailment
(EN 14363, the torsional test on twisted track; UIC 530-2 uses the same limit)."""

LOAD_RATIO_LIMIT = 1.25
"""UIC loading guidelines: the wheel loads of one wheelset may differ by at most 1.25 : 1
(the guidelines' limit on lateral load offset); the wagon below is checked against it."""

# --- the wagon, number by number ----------------------------------------------------------------
WHEELBASE = 9.0
"""m, distance of the two axles (2 a). Engineering estimate inside the span of UIC two-axle
wagons (about 8 to 10 m; the issue asks for about 9-10 m)."""

SPRING_SPACING = 2.0
"""m, lateral distance of the axle-box springs (2 b): the journal (axle-box) centre distance of
a standard-gauge freight wheelset, 2000 mm (the usual value for 1435 mm gauge wheelsets,
e.g. in EN 13103 load cases). Engineering value, not measured on one wagon."""

AXLE_LOAD = 20.0e3
"""kg, loaded axle load: 20 t, the axle-load limit of line category C (EN 15528); two axles
give the 40 t loaded wagon the issue asks for."""

WHEELSET_MASS = 1.4e3
"""kg, one wheelset with its two axle boxes (unsprung: not in the plate, but in
plate3dof.vehicle_system's 7-DOF wagon). Engineering estimate:
a freight wheelset with 920 mm wheels weighs about 1.1-1.3 t, axle boxes add about 0.1-0.2 t."""

BODY_MASS = 11.0e3
"""kg, the sprung part of the tare (car body and underframe): tare about 13.8 t minus the two
wheelsets. Engineering estimate for a covered two-axle wagon of about 15 m length."""

BODY_BOX = dict(a=14.0, w=2.9, t=2.2)
"""m, body length, width, height of the uniform box standing for the car body (inertia only).
Engineering estimate (about 15 m over buffers, loading gauge width about 2.9 m)."""

PAYLOAD_BOX = dict(a=8.0, w=2.2, t=1.6)
"""m, extent of the load (a uniform block of goods on the floor). Engineering estimate."""

PAYLOAD_OFFSET = (1.2, 0.12)
"""m, (X, Y) of the load's centre from the geometric centre C: 1.2 m towards axle 1 and
0.12 m to the left. Engineering estimate, chosen so that the wheel-load ratio per wheelset
stays just inside the loading guidelines' 1.25 (computed, see `load_ratios`)."""

SPRING_STIFFNESS = 2.0e6
"""N/m, vertical stiffness of one axle-box spring (leaf spring of the UIC double-link running
gear, loaded range). Engineering estimate inside the 1.5-3 MN/m the issue names; gives a
static deflection of about 45 mm and a bounce frequency of about 2.3 Hz, both usual for a
loaded two-axle wagon."""

WHEELSET_ROLL_INERTIA = 800.0
"""kg m^2, roll inertia of one wheelset with its axle boxes about its centre. Engineering
estimate from the mass breakdown of WHEELSET_MASS: two 920 mm wheels of about 350 kg at the
contact points +-0.75 m (2 * 350 * 0.75^2 = 394, plus their own diametral inertia
m r^2 / 4 = 19 each), the axle of about 500 kg over 2.2 m (a slender rod, m L^2 / 12 = 200) and
two axle boxes of about 100 kg at the journal centres +-1.0 m (200): about 830, taken as 800
(radius of gyration 0.76 m, just beyond the contact points, as the heavy wheels dominate; the
Manchester benchmark wheelset, about 1120 kg m^2 for 1813 kg, has 0.79 m). The issue's own
Python wheelsets had a roll mode at about 270 Hz, i.e. about 390 kg m^2: lighter than this."""

CONTACT_HALF_DISTANCE = 0.75
"""m, e0: half the lateral distance of the two wheel-rail contact points of a standard-gauge
wheelset (1500 mm, the nominal contact-point distance used for 1435 mm gauge)."""

WHEEL_RAIL_STIFFNESS = 1.0e9
"""N/m, k_c per wheel: the linearised Hertz contact (about 1.4e9 N/m at a 100 kN wheel load)
in series with an equivalent track stiffness. Engineering estimate, the value of the issue's
closed-loop measurement (issue 18); with WHEELSET_MASS and WHEELSET_ROLL_INERTIA it puts the
wheelset-on-rail bounce and roll modes at about 190 and 189 Hz."""

WHEEL_RAIL_DAMPING = 5.0e4
"""N s/m, b_c per wheel: the track's damping (rail pads, ballast). Engineering estimate, the
value of the issue's closed-loop measurement (issue 18)."""

DAMPING_RATIO = 0.15
"""Equivalent viscous damping ratio in bounce. Leaf springs damp by friction, not viscously;
0.15 is an engineering estimate inside the 0.1-0.3 the issue names."""


def payload_mass() -> float:
    """kg, the load: what the two axle loads leave after tare (body + wheelsets)."""
    return 2 * AXLE_LOAD - BODY_MASS - 2 * WHEELSET_MASS


def wagon_bodies() -> list[Body]:
    """Car body (centred) and the off-centre load, both as uniform boxes at the floor plane
    z = 0 (docs/model.md: T and C at the same height; each box's height enters its own inertia)."""
    body = Body.box(BODY_MASS, **BODY_BOX)
    X, Y = PAYLOAD_OFFSET
    load = Body.box(payload_mass(), **PAYLOAD_BOX, X=X, Y=Y)
    return [body, load]


def equivalent_damping(m: float, k_total: float, zeta: float) -> float:
    """Viscous damping of one of four equal supports for damping ratio zeta in bounce:
    b_total = 2 zeta sqrt(k_total m) (one degree of freedom, m on k_total)."""
    return 2.0 * zeta * math.sqrt(k_total * m) / 4.0


def wagon(damped: bool = True, g: float = G_STANDARD) -> PlateParams:
    """The loaded two-axle wagon as PlateParams (sprung mass on its four axle-box springs)."""
    bodies = wagon_bodies()
    m = sum(bd.m for bd in bodies)
    b = equivalent_damping(m, 4 * SPRING_STIFFNESS, DAMPING_RATIO) if damped else 0.0
    return PlateParams.from_bodies(bodies[0], bodies[1:], lx=WHEELBASE / 2,
                                   ly=SPRING_SPACING / 2, k=SPRING_STIFFNESS, b=b, g=g)


def wagon_wheelsets(p: PlateParams | None = None, k_c: float = WHEEL_RAIL_STIFFNESS,
                    b_c: float = WHEEL_RAIL_DAMPING, m_ws: float = WHEELSET_MASS,
                    J_ws: float = WHEELSET_ROLL_INERTIA) -> tuple[WheelsetParams, WheelsetParams]:
    """The wagon's front (supports 1 left, 4 right) and rear (2 left, 3 right) wheelsets, the
    axle-box springs at the plate's ly, their static loads the plate's Q0_j (the wheelset
    alone; the 7-DOF model of plate3dof.vehicle_system computes its own, see there)."""
    p = wagon() if p is None else p
    q0 = static_wheel_loads(p)
    ly = p.ly

    def one(left: int, right: int) -> WheelsetParams:
        return WheelsetParams(m_ws=m_ws, J_ws=J_ws, e0=CONTACT_HALF_DISTANCE, y_L=float(ly[left]),
                              y_R=float(ly[right]), k_c=k_c, b_c=b_c, Q0_L=float(q0[left]),
                              Q0_R=float(q0[right]), g=p.g)

    return one(0, 3), one(1, 2)


def static_wheel_loads(p: PlateParams) -> np.ndarray:
    """N, Q0_1..Q0_4 (compression positive); they sum to m g."""
    return PlateModel(p).static_loads


def load_ratios(p: PlateParams) -> dict[str, float]:
    """Static wheel-load ratios, larger over smaller: per wheelset (front 1/4, rear 2/3, against
    LOAD_RATIO_LIMIT) and of the axle loads (front 1+4 over rear 2+3)."""
    q = static_wheel_loads(p)

    def ratio(a: float, b: float) -> float:
        return max(a, b) / min(a, b)

    return {"front wheelset": ratio(q[0], q[3]), "rear wheelset": ratio(q[1], q[2]),
            "axles": ratio(q[0] + q[3], q[1] + q[2])}


@dataclass(frozen=True)
class UnloadingReport:
    """Peak wheel unloading dQ_j/Q0_j of a run against the twist-test limit."""

    peak: np.ndarray        # (4,) max over time of unload_j = -S_j / Q0_j
    min_load: np.ndarray    # (4,) N, min over time of Q_j
    limit: float = TWIST_UNLOADING_LIMIT

    @property
    def worst_wheel(self) -> int:
        return int(np.argmax(self.peak)) + 1

    @property
    def utilisation(self) -> float:
        """max_j peak_j / limit: below 1 the run passes."""
        return float(np.max(self.peak) / self.limit)

    @property
    def passes(self) -> bool:
        return bool(np.max(self.peak) <= self.limit)

    @property
    def lift_off(self) -> bool:
        return bool(np.min(self.min_load) < 0)

    def line(self) -> str:
        peaks = " ".join(f"{v:6.3f}" for v in self.peak)
        return (f"dQ/Q0 peak per wheel {peaks}; worst wheel {self.worst_wheel}: "
                f"{np.max(self.peak):.3f} vs limit {self.limit} -> "
                f"{'pass' if self.passes else 'FAIL'}{', LIFT-OFF' if self.lift_off else ''}")


def unloading_report(unload: np.ndarray, Q: np.ndarray) -> UnloadingReport:
    """From time series unload (N, 4) and Q (N, 4) of one run."""
    unload, Q = np.asarray(unload, float), np.asarray(Q, float)
    if unload.ndim != 2 or unload.shape[1] != 4 or Q.shape != unload.shape:
        raise ValueError(f"unload and Q must both be (N, 4) time series, got {unload.shape} "
                         f"and {Q.shape}")
    return UnloadingReport(unload.max(axis=0), Q.min(axis=0))


KMH = 1.0 / 3.6
"""m/s per km/h."""
