"""The one table of FMU variables (name, causality, unit, description, ...).

It feeds the FMU registration (fmu_src/), the modelDescription fixes (build_fmu.py), the SSP
connectors (ssp) and the docs: no other place lists the variables. Other FMUs of the project
(the track-profile sources) build their tables with the same `Variable` type.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .model import PlateModel
from .outputs import OUTPUTS, OutputMap
from .params import PARAMETER_NAMES, PlateParams, parameter_meta
from .scenarios import lab_plate


class Variable(NamedTuple):
    name: str
    causality: str            # parameter | calculatedParameter | input | output
    unit: str                 # SI unit, "1" for dimensionless
    description: str
    type: str = "Real"        # Real | Integer | Boolean | String
    start: float | int | bool | str | None = None
    variability: str | None = None   # default: tunable for parameters, continuous otherwise
    depends: tuple[str, ...] = ()    # outputs: the inputs they depend on directly


def check_value(var: Variable, value: object) -> object:
    """A user's value for `var`, by its FMI type, as the FMU would hold it: Real a finite real
    number (float), Integer a whole number (int; 3.0 counts, 1.5 does not), Boolean true/false,
    String text. Otherwise ParameterError naming the variable, the value and the rule."""
    from .params import ParameterError, _is_real

    if var.type == "Real":
        if not _is_real(value):
            raise ParameterError(var.name, value, "must be a real number")
        if not np.isfinite(float(value)):  # type: ignore[arg-type]
            raise ParameterError(var.name, value, "must be finite")
        return float(value)  # type: ignore[arg-type]
    if var.type == "Integer":
        if not (_is_real(value) and np.isfinite(float(value))  # type: ignore[arg-type]
                and float(value) == int(value)):  # type: ignore[arg-type]
            raise ParameterError(var.name, value, "must be an integer")
        return int(value)  # type: ignore[arg-type]
    if var.type == "Boolean":
        if not isinstance(value, (bool, np.bool_)):
            raise ParameterError(var.name, value, "must be true or false")
        return bool(value)
    if not isinstance(value, str):
        raise ParameterError(var.name, value, "must be text")
    return value


def by_name(table: tuple[Variable, ...]) -> dict[str, Variable]:
    return {v.name: v for v in table}


SUPPORTS = (1, 2, 3, 4)
INPUT_NAMES = tuple(f"h{j}" for j in SUPPORTS) + tuple(f"dh{j}" for j in SUPPORTS)

# The FMU's defaults: the lab plate of docs/model.md, symmetric case M0, damped.
DEFAULT_PARAMS: PlateParams = lab_plate("M0", damped=True)


def generic_output_map() -> OutputMap:
    """The output map of a parameter set with every asymmetry present, so that no structural
    dependency hides behind a symmetric zero (the dependencies of the modelDescriptions)."""
    rng = np.random.default_rng(0)
    p = PlateParams.from_supports(m=50.0, Jx=2.0, Jy=3.0, Dxy=0.3, ex=0.05, ey=-0.04,
                                  lx=rng.uniform(0.4, 0.6, 4), ly=rng.uniform(0.2, 0.3, 4),
                                  k=rng.uniform(1e4, 3e4, 4), b=rng.uniform(100, 200, 4))
    return OutputMap(PlateModel(p), xA=0.1, yA=0.2)


def _generic_dependencies() -> dict[str, tuple[str, ...]]:
    """Direct input dependencies of each output (co-simulation: the jump rule included)."""
    deps = {}
    for name, (on_h, on_dh) in generic_output_map().dependencies().items():
        deps[name] = tuple(f"h{j}" for j in SUPPORTS if on_h[j - 1]) + \
            tuple(f"dh{j}" for j in SUPPORTS if on_dh[j - 1])
    return deps


def _plate_table() -> tuple[Variable, ...]:
    deps = _generic_dependencies()
    table = [Variable(n, "parameter", **parameter_meta(n), start=getattr(DEFAULT_PARAMS, n))
             for n in PARAMETER_NAMES]
    table += [
        Variable("xA", "parameter", "m", "x of the general body point A, from T (paper eq. 1)", start=0.0),
        Variable("yA", "parameter", "m", "y of the general body point A, from T (paper eq. 1)", start=0.0),
        Variable("start_on_inputs", "parameter", "1",
                 "initial state: false = at rest in the h = 0 equilibrium (a step at t0 acts as "
                 "the paper's Heaviside); true = at rest in equilibrium on the initial inputs "
                 "(a road profile starts without a jump)", type="Boolean", start=False,
                 variability="fixed"),
        Variable("start_on_ramp", "parameter", "1",
                 "with start_on_inputs: riding the initial ramp h(t0) + dh(t0) (t - t0) (the "
                 "steady response to it, no transient) instead of at rest on h(t0); for moving "
                 "rails, where the wheelsets start so too (false: at rest)",
                 type="Boolean", start=False, variability="fixed"),
        Variable("continuous_inputs", "parameter", "1",
                 "co-simulation input interpretation: false = a mismatch between new inputs and "
                 "where the last step's hold h + dh (t - t_k) ended is a true step of h (the "
                 "damper-jump rule); true = the inputs are another component's continuous states "
                 "(a closed loop): over each step h ramps from where the last step ended to h + dh "
                 "dt with no damper jump, so w, dw and the accelerations depend on no input and "
                 "a generic master reads them right after doStep (model exchange: no effect)",
                 type="Boolean", start=False, variability="fixed"),
    ]
    table += [Variable(f"Q0_{j}", "calculatedParameter", "N",
                       f"static load of support {j} (compression positive; the four sum to m g)")
              for j in SUPPORTS]
    table += [Variable(f"h{j}", "input", "m", f"road or rail height under support {j} (positive up)",
                       start=0.0) for j in SUPPORTS]
    table += [Variable(f"dh{j}", "input", "m/s", f"rate of h{j}; held over the step with h{j} as "
                       f"h{j} + dh{j} (t - t_k)", start=0.0) for j in SUPPORTS]
    table += [Variable(o.name, "output", o.unit, o.description, depends=deps[o.name]) for o in OUTPUTS]
    table.append(Variable("liftoff", "output", "1", "true while any wheel load Q_j < 0 (the linear "
                          "model keeps contact; this flags where a real wheel would lift)",
                          type="Boolean", variability="discrete", depends=INPUT_NAMES))
    table += _unilateral_table(deps)
    return tuple(table)


def _unilateral_table(deps: dict[str, tuple[str, ...]]) -> list[Variable]:
    """Lift-off (issue 19, docs/liftoff.md): the switch and what the unilateral model adds.
    Appended after the linear model's variables, so their value references stay as they were."""
    table = [Variable("unilateral", "parameter", "1",
                      "contact law: false = the linear model (a support can pull); true = each "
                      "support transmits max(0, Q_j) and lifts off while Q_j < 0, with exact "
                      "event times (plate3dof.unilateral)", type="Boolean", start=False,
                      variability="fixed")]
    table += [Variable(f"contact{j}", "output", "1", f"true while support {j} is closed (always "
                       "true in the linear model)", type="Boolean", variability="discrete",
                       depends=INPUT_NAMES) for j in SUPPORTS]
    table += [Variable(f"F{j}", "output", "N", f"force transmitted by support {j}: Q{j} while "
                       f"it is closed, 0 while open (the linear model: Q{j})",
                       depends=deps[f"Q{j}"]) for j in SUPPORTS]
    table += [Variable(f"n_liftoff{j}", "output", "1", f"number of lift-offs of support {j} so "
                       "far", variability="discrete") for j in SUPPORTS]
    table += [Variable(f"t_flight{j}", "output", "s", f"total time support {j} has been open so "
                       "far") for j in SUPPORTS]
    table += [Variable(f"z{j}", "local", "N", f"event indicator of support {j} (model exchange): "
                       f"Q{j} with unilateral = true (its zero crossings are the contact events), "
                       "1 otherwise (no events)") for j in SUPPORTS]
    return table


PLATE_VARIABLES: tuple[Variable, ...] = _plate_table()
