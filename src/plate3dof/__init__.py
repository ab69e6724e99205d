"""plate3dof: a rigid plate on four spring-damper supports (bounce w, roll phi_x, pitch phi_y).

The physics, with no FMI import: parameters, matrices, statics, modes, the exact stepper, the
closed form of paper eq. 11, and a solve_ivp reference. See docs/model.md for the equations.

The names that need scipy (the stepper: scipy.linalg; simulate: scipy.integrate) are imported on
first use (PEP 562), so `import plate3dof.<submodule>` costs only what that submodule needs: the
pythonfmu FMUs import only their path, and a C host running them does not carry scipy.integrate
and its scipy.fft/_uarray into the interpreter shutdown (docs/native_hosts.md, "exit crash").
`from plate3dof import X` works for every name of __all__ as before.
"""
from importlib import import_module
from typing import Any

from .closed_form import ClosedForm
from .excitation import Excitation
from .model import PlateModel
from .modes import frequency_response, modes
from .outputs import OUTPUT_NAMES, OUTPUTS, OutputMap
from .params import Body, ParameterError, PlateParams, mass_properties
from .scenarios import lab_plate, paper_matrix

__version__ = "0.1.0"

# name -> submodule, imported on first access (none of these names is also a submodule's)
_LAZY = {
    "ExactStepper": "stepper", "StepperState": "stepper",
    "Result": "results", "simulate_closed_form": "simulate", "simulate_exact": "simulate",
    "simulate_ivp": "simulate", "time_grid": "simulate",
}

__all__ = [
    "Body", "ClosedForm", "Excitation", "ExactStepper", "OUTPUTS", "OUTPUT_NAMES", "OutputMap",
    "ParameterError", "PlateModel", "PlateParams", "Result", "StepperState", "frequency_response",
    "lab_plate", "mass_properties", "modes", "paper_matrix", "simulate_closed_form",
    "simulate_exact", "simulate_ivp", "time_grid",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value   # later lookups do not come here again
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
