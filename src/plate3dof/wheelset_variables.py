"""The variable table of the wheelset FMU (one rigid wheelset with its two axle boxes on the
rail: bounce z and roll theta), built with the plate's `Variable` type.

It feeds the native wheelset FMU's config.h (plate3dof.fmu_build.native_config), its
modelDescriptions (plate3dof.fmu_build.native) and the docs (docs/native_wheelset.md): no other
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
_SIDE = {"L": "left", "R": "right"}
WHEELSET_INPUTS: tuple[str, ...] = ("Q_L", "Q_R", "r_L", "r_R", "dr_L", "dr_R")
# The rails' second derivatives (issue 27): appended to both FMUs' inputs (and to the end of
# their tables, so every other value reference stays), no output depends on them directly: the
# dependency maps below are over WHEELSET_INPUTS / SPRING_WHEELSET_INPUTS.
RAIL_ACCELERATION_INPUTS: tuple[str, ...] = ("ddr_L", "ddr_R")
WHEELSET_PARAMETERS: tuple[str, ...] = WHEELSET_PARAMETER_NAMES


def wagon_front_wheelset() -> dict[str, float]:
    """The wheelset parameters of the wagon's front axle (plate3dof.vehicles.wagon_wheelsets):
    supports 1 (left) and 4 (right) of the plate."""
    from .vehicles import wagon_wheelsets

    return wagon_wheelsets()[0].as_dict()


def _parameter_meta(name: str) -> tuple[str, str]:
    meta = WheelsetParams.__dataclass_fields__[name].metadata
    return meta["unit"], meta["description"]


WHEELSET_STATES: tuple[tuple[str, str], ...] = (("z", "dz"), ("theta", "dtheta"),
                                                ("dz", "ddz"), ("dtheta", "ddtheta"))
_STATE_NAMES = ("z", "theta", "dz", "dtheta")


def generic_output_map() -> tuple:
    """(C, D) of every FMU output (WHEELSET_OUTPUTS order) of a wheelset with every asymmetry
    present, from the library's matrices (plate3dof.wheelset.WheelsetModel: its system and
    output_matrices), so that no structural dependency hides behind a symmetric zero. C (14, 4)
    on the state, D (14, 6) on the FMU's inputs (Q_L, Q_R, r_L, r_R, dr_L, dr_R), and Dcs, the
    co-simulation D through the damper-jump rule (a rail jump J moves the state by Bdu J)."""
    import numpy as np

    from .wheelset import WheelsetModel

    m = WheelsetModel(WheelsetParams(m_ws=1300.0, J_ws=700.0, e0=0.74, y_L=1.05, y_R=0.96,
                                     k_c=8e8, b_c=6e4, Q0_L=9e4, Q0_R=7e4, g=9.81))
    sy = m.system
    Co, Du, Ddu, _ = m.output_matrices
    C = np.vstack([np.eye(4), sy.A[2:], Co])
    Du = np.vstack([np.zeros((4, 4)), sy.Bu[2:], Du])       # u = (Q - Q0, r)
    Ddu = np.vstack([np.zeros((4, 4)), sy.Bdu[2:], Ddu])    # du = (dQ, dr)
    D = np.hstack([Du, Ddu[:, 2:]])
    Dcs = D.copy()
    Dcs[:, :4] += C @ sy.Bdu
    return C, D, Dcs


def _with_contact(deps: dict[str, tuple[str, ...]],
                  inputs: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    """The contact flags depend on what N_L and N_R depend on; the unilateral force F_j
    transmitted on what N_j does."""
    both = set(deps["N_L"]) | set(deps["N_R"])
    deps["contact_lost"] = tuple(n for n in (*_STATE_NAMES, *inputs) if n in both)
    for s in SIDES:
        deps[f"F_{s}"], deps[f"contact_{s}"] = deps[f"N_{s}"], deps["contact_lost"]
    return deps


def _dependencies() -> tuple[dict[str, tuple[str, ...]], dict[str, tuple[str, ...]]]:
    """Direct dependencies of each output: co-simulation (on the inputs, the jump rule
    included) and model exchange (on the states and inputs, no jump). The contact flag
    depends on what N_L and N_R depend on."""
    C, D, Dcs = generic_output_map()
    cs, me = {}, {}
    for i, n in enumerate(WHEELSET_OUTPUTS):
        cs[n] = tuple(u for j, u in enumerate(WHEELSET_INPUTS) if Dcs[i, j] != 0)
        me[n] = tuple([s for k, s in enumerate(_STATE_NAMES) if C[i, k] != 0] +
                      [u for j, u in enumerate(WHEELSET_INPUTS) if D[i, j] != 0])
    return _with_contact(cs, WHEELSET_INPUTS), _with_contact(me, WHEELSET_INPUTS)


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

# Co-simulation: the outputs are right-continuous, as the plate's (the state just after the
# inputs of the communication point acted), and a rail jump J = r - (r_k-1 + dr_k-1 dt) gives
# the wheel the damper impulse b_c J: positions depend on no input, velocities on the rail
# heights (through that jump only), the contact forces on their own wheel's r, dr and (through
# the jump) on the other r, the accelerations on everything. No output but the accelerations
# depends on Q_L, Q_R: a loop plate -> wheelset -> plate breaks at h, dh. Model exchange: with
# the contacts at +-e0 the wheel-rail element does not couple bounce and roll.
_CS_DEPENDS, WHEELSET_ME_DEPENDS = _dependencies()


def _unilateral_table(deps: dict[str, tuple[str, ...]]) -> list[Variable]:
    """Wheel lift-off (issue 19, docs/native_wheelset.md): the switch and what the unilateral
    contact adds, for both wheelset FMUs. Appended after the linear model's variables, so their
    value references stay as they were."""
    table = [Variable("unilateral", "parameter", "1",
                      "wheel-rail contact law: false = the linear Kelvin element (a wheel can "
                      "pull on the rail); true = each wheel transmits max(0, N_j) and lifts off "
                      "while N_j < 0, with exact event times (plate3dof.unilateral's rules)",
                      type="Boolean", start=False, variability="fixed")]
    table += [Variable(f"contact_{s}", "output", "1", f"true while the {_SIDE[s]} wheel is on "
                       "the rail (always true in the linear model)", type="Boolean",
                       variability="discrete", depends=deps["contact_lost"]) for s in SIDES]
    table += [Variable(f"F_{s}", "output", "N", f"wheel-rail force transmitted at the {_SIDE[s]} "
                       f"wheel: N_{s} while it is on the rail, 0 while lifted (the linear model: "
                       f"N_{s})", depends=deps[f"N_{s}"]) for s in SIDES]
    table += [Variable(f"n_liftoff_{s}", "output", "1", f"number of lift-offs of the {_SIDE[s]} "
                       "wheel so far", variability="discrete") for s in SIDES]
    table += [Variable(f"t_flight_{s}", "output", "s", f"total time the {_SIDE[s]} wheel has been "
                       "off the rail so far") for s in SIDES]
    table += [Variable(f"zN_{s}", "local", "N", f"event indicator of the {_SIDE[s]} wheel (model "
                       f"exchange): N_{s} with unilateral = true (its zero crossings are the "
                       "contact events), 1 otherwise (no events)") for s in SIDES]
    return table


def _static_loads() -> list[Variable]:
    return [Variable(f"N0_{s}", "calculatedParameter", "N",
                     f"static {_SIDE[s]} wheel load: N0_L + N0_R = Q0_L + Q0_R + m_ws g, "
                     "e0 (N0_L - N0_R) = y_L Q0_L - y_R Q0_R") for s in SIDES]


def _rail_heights() -> list[Variable]:
    return [Variable(f"r_{s}", "input", "m", f"rail height under the {_SIDE[s]} wheel "
                     "(positive up)", start=0.0) for s in SIDES]


def _rail_rates() -> list[Variable]:
    return [Variable(f"dr_{s}", "input", "m/s",
                     f"rate of r_{s}; held over the step with r_{s} as r_{s} + dr_{s} (t - t_k)",
                     start=0.0) for s in SIDES]


def _rail_accelerations() -> list[Variable]:
    return [Variable(f"ddr_{s}", "input", "m/s2",
                     f"second derivative of r_{s} (the track source's ddh_j); co-simulation: the "
                     f"rail held over the step as r_{s} + dr_{s} tau + ddr_{s} tau^2 / 2, "
                     f"integrated exactly (0: the first-order hold r_{s} + dr_{s} tau); model "
                     "exchange: unused", start=0.0) for s in SIDES]


def _output_table(names: tuple[str, ...], meta: dict[str, tuple[str, str]],
                  deps: dict[str, tuple[str, ...]]) -> list[Variable]:
    """The outputs, the linear contact's flag and what lift-off adds: the same in both forms."""
    table = [Variable(n, "output", *meta[n], depends=deps[n]) for n in names]
    table.append(Variable("contact_lost", "output", "1",
                          "true while a wheel-rail force N_L or N_R < 0 (the linear contact "
                          "pulls on the rail; a real wheel would lift)", type="Boolean",
                          variability="discrete", depends=deps["contact_lost"]))
    return table + _unilateral_table(deps)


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
    table += _static_loads()
    table += [Variable(f"Q_{s}", "input", "N",
                       f"force of the {_SIDE[s]} axle-box spring on the wheelset, pushing down "
                       "(the plate's output Q_j of that support; compression positive); held "
                       "over a step", start=start[f"Q0_{s}"]) for s in SIDES]
    table += _rail_heights() + _rail_rates()
    table += _output_table(WHEELSET_OUTPUTS, _OUTPUT_META, _CS_DEPENDS)
    return tuple(table + _rail_accelerations())


WHEELSET_VARIABLES: tuple[Variable, ...] = _wheelset_table()


def wheelset_me_dependencies() -> dict[str, tuple[str, ...]]:
    """Model exchange: each output's direct dependencies on the states and inputs."""
    return dict(WHEELSET_ME_DEPENDS)


# ---- the motion-coupled form: the wheelset carrying the plate's two axle-box springs ----------
# (plate3dof.motion_coupling; docs/closed_loop.md says why a generic master needs it). A separate
# FMU, Plate3dofWheelsetSpring2/3, from the same model.c (WHEELSET_MOTION 1): its inputs differ
# (the plate's motion w, dw instead of the forces Q), so does its ModelStructure.
SPRING_PARAMETERS: tuple[str, ...] = ("k_L", "k_R", "b_L", "b_R")
SPRING_WHEELSET_PARAMETERS: tuple[str, ...] = WHEELSET_PARAMETER_NAMES + SPRING_PARAMETERS
SPRING_WHEELSET_INPUTS: tuple[str, ...] = ("w_L", "w_R", "r_L", "r_R", "dw_L", "dw_R", "dr_L", "dr_R")
_SPRING_META = {   # name: (unit, description)
    "k_L": ("N/m", "stiffness of the left axle-box spring (the plate's k_j of that support)"),
    "k_R": ("N/m", "stiffness of the right axle-box spring (the plate's k_j of that support)"),
    "b_L": ("N.s/m", "damping of the left axle-box damper (the plate's b_j of that support)"),
    "b_R": ("N.s/m", "damping of the right axle-box damper (the plate's b_j of that support)"),
}
_SPRING_OUTPUT_META = {
    **{n: _OUTPUT_META[n] for n in ("z", "theta", "dz", "dtheta", "ddz", "ddtheta",
                                     "h_L", "h_R", "dh_L", "dh_R")},
    "S_L": ("N", "force of the left axle-box spring-damper on the plate's body, -k_L (w_L - h_L) "
            "- b_L (dw_L - dh_L) (the plate's S_j of that support, up positive)"),
    "S_R": ("N", "force of the right axle-box spring-damper on the plate's body, -k_R (w_R - h_R) "
            "- b_R (dw_R - dh_R) (the plate's S_j of that support, up positive)"),
    **{n: _OUTPUT_META[n] for n in ("N_L", "N_R", "unload_L", "unload_R")},
}
SPRING_WHEELSET_OUTPUTS: tuple[str, ...] = tuple(_SPRING_OUTPUT_META)


def wagon_front_springs() -> dict[str, float]:
    """The axle-box springs above the wagon's front wheelset: the plate's supports 1 (left)
    and 4 (right) of plate3dof.vehicles.wagon()."""
    from .vehicles import wagon

    p = wagon()
    return {"k_L": float(p.k1), "k_R": float(p.k4), "b_L": float(p.b1), "b_R": float(p.b4)}


def spring_output_map() -> tuple:
    """(C, D) of every output of the motion-coupled wheelset (SPRING_WHEELSET_OUTPUTS order) for
    a wheelset and springs with every asymmetry present, from the library's matrices
    (plate3dof.motion_coupling.spring_wheelset_system and WheelsetModel.output_matrices): C
    (16, 4) on the state, D (16, 8) on the inputs (SPRING_WHEELSET_INPUTS order). The outputs
    are those of the state before any jump, so co-simulation and model exchange share D."""
    import numpy as np

    from .motion_coupling import spring_wheelset_system
    from .wheelset import WheelsetModel

    ws = WheelsetParams(m_ws=1300.0, J_ws=700.0, e0=0.74, y_L=1.05, y_R=0.96, k_c=8e8, b_c=6e4,
                        Q0_L=9e4, Q0_R=7e4, g=9.81)
    k, b = np.array([1.1e6, 0.9e6]), np.array([2.1e4, 1.7e4])
    sy = spring_wheelset_system(ws, k, b)
    H = WheelsetModel(ws).H
    Co, Du, Ddu, _ = WheelsetModel(ws).output_matrices      # h, dh, N, unload; u = (Q - Q0, r)
    Z, Z4 = np.zeros((2, 2)), np.zeros((4, 2))
    C = np.vstack([np.eye(4), sy.A[2:], Co[:4],
                   np.hstack([k[:, None] * H, b[:, None] * H]),   # S = -k (w - h) - b (dw - dh)
                   Co[4:]])
    D = np.vstack([np.zeros((4, 8)), np.hstack([sy.Bu[2:], sy.Bdu[2:]]), np.zeros((4, 8)),
                   np.hstack([-np.diag(k), Z, -np.diag(b), Z]),
                   np.hstack([Z4, Du[4:, 2:], Z4, Ddu[4:, 2:]])])
    return C, D


def _spring_dependencies() -> tuple[dict[str, tuple[str, ...]], dict[str, tuple[str, ...]]]:
    C, D = spring_output_map()
    cs, me = {}, {}
    for i, n in enumerate(SPRING_WHEELSET_OUTPUTS):
        cs[n] = tuple(u for j, u in enumerate(SPRING_WHEELSET_INPUTS) if D[i, j] != 0)
        me[n] = tuple([s for k, s in enumerate(_STATE_NAMES) if C[i, k] != 0] + list(cs[n]))
    return _with_contact(cs, SPRING_WHEELSET_INPUTS), _with_contact(me, SPRING_WHEELSET_INPUTS)


# Every output is computed from the state before any jump (in co-simulation: where the last
# step ended; a rail step at t_k shows in the next step's result): the motions h, dh, z, theta
# and their rates depend on no input, so a generic master that reads them right after doStep
# reads them right. S depends on w, dw directly, N on its own wheel's r, dr, the accelerations
# on every input.
_SPRING_CS_DEPENDS, SPRING_WHEELSET_ME_DEPENDS = _spring_dependencies()


def _spring_wheelset_table() -> tuple[Variable, ...]:
    start = {**wagon_front_wheelset(), **wagon_front_springs()}
    table = [Variable(n, "parameter", *_parameter_meta(n), start=start[n])
             for n in WHEELSET_PARAMETERS]
    table += [Variable(n, "parameter", *_SPRING_META[n], start=start[n]) for n in SPRING_PARAMETERS]
    table.append(Variable(
        "start_on_inputs", "parameter", "1",
        "initial state: false = at rest in the static equilibrium on w = r = 0 (initial inputs "
        "that differ act at t0: a rail height as a step with its damper impulse, w ramped in "
        "over the first step); true = riding the initial inputs' ramps w + dw (t - t0), "
        "r + dr (t - t0) (no jump, no transient; at rest in equilibrium when dw = dr = 0)",
        type="Boolean", start=False, variability="fixed"))
    table += _static_loads()
    table += [Variable(f"w_{s}", "input", "m",
                       f"height of the plate's body above the {_SIDE[s]} axle-box spring (the "
                       "plate's output w_j of that support); a continuous input: a mismatch with "
                       "where the last step's ramp ended is ramped out over the step", start=0.0)
              for s in SIDES]
    table += _rail_heights()
    table += [Variable(f"dw_{s}", "input", "m/s",
                       f"rate of w_{s} (the plate's dw_j); the step's ramp of w_{s} ends at "
                       f"w_{s} + dw_{s} dt", start=0.0) for s in SIDES]
    table += _rail_rates()
    table += _output_table(SPRING_WHEELSET_OUTPUTS, _SPRING_OUTPUT_META, _SPRING_CS_DEPENDS)
    return tuple(table + _rail_accelerations())


SPRING_WHEELSET_VARIABLES: tuple[Variable, ...] = _spring_wheelset_table()


def spring_wheelset_me_dependencies() -> dict[str, tuple[str, ...]]:
    """Model exchange: each output's direct dependencies on the states and inputs."""
    return dict(SPRING_WHEELSET_ME_DEPENDS)
