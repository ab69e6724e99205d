"""The variable table of the wheelset FMU (one rigid wheelset with its two axle boxes on the
rail: bounce z and roll theta), built with the plate's `Variable` type.

It feeds the native wheelset FMU's config.h (plate3dof.cosim.native_config), its
modelDescriptions (plate3dof.cosim.native) and the docs (docs/native_wheelset.md): no other
place lists these variables. The physics is that of the vehicle-system spec (issue 18): the
axle-box springs push the wheelset down with Q_L at +y_L and Q_R at -y_R, the rail pushes it up
with N_L at +e0 and N_R at -e0 through a Kelvin element per wheel (k_c, b_c), gravity -m_ws g;
a point at lateral y (left positive) rises z - y theta (the plate's sign convention).

The parameters are plate3dof.wheelset.WheelsetParams' (names, order, units, descriptions,
rules); the defaults are the front wheelset of the wagon of plate3dof.vehicles
(`wagon_wheelsets()[0]`: supports 1 = left and 4 = right, the plate's ly1, ly4 and static
support loads Q0_1, Q0_4), every number sourced or marked an estimate there.
"""
from __future__ import annotations

from .variables import Variable
from .wheelset import WHEELSET_PARAMETER_NAMES, WheelsetParams

SIDES = ("L", "R")
WHEELSET_INPUTS: tuple[str, ...] = ("Q_L", "Q_R", "r_L", "r_R", "dr_L", "dr_R")
WHEELSET_PARAMETERS: tuple[str, ...] = WHEELSET_PARAMETER_NAMES


def wagon_front_wheelset() -> dict[str, float]:
    """The wheelset parameters of the wagon's front axle (plate3dof.vehicles.wagon_wheelsets):
    supports 1 (left) and 4 (right) of the plate."""
    from .vehicles import wagon_wheelsets

    return wagon_wheelsets()[0].as_dict()


def _parameter_meta(name: str) -> tuple[str, str]:
    meta = WheelsetParams.__dataclass_fields__[name].metadata
    return meta["unit"], meta["description"]


# Direct dependencies of the outputs on the inputs in co-simulation. The outputs are
# right-continuous, as the plate's: the state just after the inputs of the communication point
# have acted, and a rail jump J = r - (r_k-1 + dr_k-1 dt) gives the wheel the damper impulse
# b_c J. So positions depend on no input, velocities on the rail heights (through that jump
# only), the contact forces on their own wheel's r, dr and (through the jump) on the other r;
# the accelerations on everything. No output depends on Q_L, Q_R except the accelerations: a
# loop plate -> wheelset -> plate breaks at h, dh.
_R = ("r_L", "r_R")
_CS_DEPENDS: dict[str, tuple[str, ...]] = {
    "z": (), "theta": (), "dz": _R, "dtheta": _R, "ddz": WHEELSET_INPUTS,
    "ddtheta": WHEELSET_INPUTS,
    "h_L": (), "h_R": (), "dh_L": _R, "dh_R": _R,
    "N_L": ("r_L", "r_R", "dr_L"), "N_R": ("r_L", "r_R", "dr_R"),
    "unload_L": ("r_L", "r_R", "dr_L"), "unload_R": ("r_L", "r_R", "dr_R"),
    "contact_lost": ("r_L", "r_R", "dr_L", "dr_R"),
}

WHEELSET_STATES: tuple[tuple[str, str], ...] = (("z", "dz"), ("theta", "dtheta"),
                                                ("dz", "ddz"), ("dtheta", "ddtheta"))
_POS, _VEL = ("z", "theta"), ("dz", "dtheta")

# Model exchange: no jump; the outputs as functions of the continuous states and the inputs.
WHEELSET_ME_DEPENDS: dict[str, tuple[str, ...]] = {
    "z": ("z",), "theta": ("theta",), "dz": ("dz",), "dtheta": ("dtheta",),
    # with the contact points at +-e0 the wheel-rail element does not couple bounce and roll
    # (its stiffness 1 * (-e0) + 1 * e0 = 0), the springs enter as inputs
    "ddz": ("z", "dz", *WHEELSET_INPUTS), "ddtheta": ("theta", "dtheta", *WHEELSET_INPUTS),
    "h_L": _POS, "h_R": _POS, "dh_L": _VEL, "dh_R": _VEL,
    "N_L": (*_POS, *_VEL, "r_L", "dr_L"), "N_R": (*_POS, *_VEL, "r_R", "dr_R"),
    "unload_L": (*_POS, *_VEL, "r_L", "dr_L"), "unload_R": (*_POS, *_VEL, "r_R", "dr_R"),
    "contact_lost": (*_POS, *_VEL, "r_L", "r_R", "dr_L", "dr_R"),
}

_OUTPUT_META = {   # name: (unit, description)
    "z": ("m", "vertical displacement of the wheelset's centre from its static equilibrium "
          "(up positive)"),
    "theta": ("rad", "roll of the wheelset (a point at lateral y rises z - y theta)"),
    "dz": ("m/s", "rate of z"), "dtheta": ("rad/s", "rate of theta"),
    "ddz": ("m/s2", "acceleration of z"), "ddtheta": ("rad/s2", "acceleration of theta"),
    "h_L": ("m", "height of the left axle box, z - y_L theta (the plate's h_j of that support)"),
    "h_R": ("m", "height of the right axle box, z + y_R theta (the plate's h_j of that support)"),
    "dh_L": ("m/s", "rate of h_L (the plate's dh_j)"),
    "dh_R": ("m/s", "rate of h_R (the plate's dh_j)"),
    "N_L": ("N", "left wheel-rail force N0_L + k_c (r_L - u_L) + b_c (dr_L - du_L), "
            "u_L = z - e0 theta (compression positive)"),
    "N_R": ("N", "right wheel-rail force N0_R + k_c (r_R - u_R) + b_c (dr_R - du_R), "
            "u_R = z + e0 theta (compression positive)"),
    "unload_L": ("1", "unloading of the left wheel (N0_L - N_L) / N0_L (0 where N0_L = 0)"),
    "unload_R": ("1", "unloading of the right wheel (N0_R - N_R) / N0_R (0 where N0_R = 0)"),
}
WHEELSET_OUTPUTS: tuple[str, ...] = tuple(_OUTPUT_META)


def _wheelset_table() -> tuple[Variable, ...]:
    start = wagon_front_wheelset()
    table = [Variable(n, "parameter", *_parameter_meta(n), start=start[n])
             for n in WHEELSET_PARAMETERS]
    table.append(Variable(
        "start_on_inputs", "parameter", "1",
        "initial state: false = at rest in the static equilibrium on r = 0, Q = Q0 (initial "
        "inputs that differ act as steps at t0, a rail height with its damper impulse); true = "
        "riding the initial inputs' ramp r + dr (t - t0) under Q (no jump, no transient; at "
        "rest in equilibrium when dr = 0)", type="Boolean",
        start=False, variability="fixed"))
    table += [Variable(f"N0_{s}", "calculatedParameter", "N",
                       f"static {'left' if s == 'L' else 'right'} wheel load: N0_L + N0_R = Q0_L + "
                       "Q0_R + m_ws g, e0 (N0_L - N0_R) = y_L Q0_L - y_R Q0_R") for s in SIDES]
    table += [Variable(f"Q_{s}", "input", "N",
                       f"force of the {'left' if s == 'L' else 'right'} axle-box spring on the "
                       "wheelset, pushing down (the plate's output Q_j of that support; "
                       "compression positive); held over a step", start=start[f"Q0_{s}"])
              for s in SIDES]
    table += [Variable(f"r_{s}", "input", "m",
                       f"rail height under the {'left' if s == 'L' else 'right'} wheel "
                       "(positive up)", start=0.0) for s in SIDES]
    table += [Variable(f"dr_{s}", "input", "m/s",
                       f"rate of r_{s}; held over the step with r_{s} as r_{s} + dr_{s} (t - t_k)",
                       start=0.0) for s in SIDES]
    table += [Variable(n, "output", *_OUTPUT_META[n], depends=_CS_DEPENDS[n])
              for n in WHEELSET_OUTPUTS]
    table.append(Variable("contact_lost", "output", "1",
                          "true while a wheel-rail force N_L or N_R < 0 (the linear contact "
                          "pulls on the rail; a real wheel would lift)", type="Boolean",
                          variability="discrete", depends=_CS_DEPENDS["contact_lost"]))
    return tuple(table)


WHEELSET_VARIABLES: tuple[Variable, ...] = _wheelset_table()


def wheelset_me_dependencies() -> dict[str, tuple[str, ...]]:
    """Model exchange: each output's direct dependencies on the states and inputs."""
    return dict(WHEELSET_ME_DEPENDS)
