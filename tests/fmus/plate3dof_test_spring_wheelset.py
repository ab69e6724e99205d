"""Test-only FMU (pythonfmu, FMI 2.0 CS): a wheelset carrying the plate's two axle-box springs,
coupled by motion (plate3dof.motion_coupling): inputs the plate's body motion above the springs
(w, dw) and the rails (r, dr), outputs the axle-box heights and rates. Not shipped: it stands
in for the native wheelset's motion-coupled variant in tests/test_master_loops.py."""
from __future__ import annotations

import os
import sys

_RESOURCES = os.path.dirname(os.path.abspath(__file__))
if _RESOURCES not in sys.path:
    sys.path.insert(0, _RESOURCES)

import numpy as np  # noqa: E402
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real  # noqa: E402

from plate3dof.linear_system import FOHStepper, SystemState  # noqa: E402
from plate3dof.motion_coupling import post_jump_continuous, spring_wheelset_system, step_continuous  # noqa: E402
from plate3dof.variables import Variable  # noqa: E402
from plate3dof.vehicles import wagon, wagon_wheelsets  # noqa: E402
from plate3dof.wheelset import WHEELSET_PARAMETER_NAMES, WheelsetParams  # noqa: E402

_WS = wagon_wheelsets(wagon())[0].as_dict()
_P = wagon()
_SPRINGS = {"k_L": _P.k1, "k_R": _P.k4, "b_L": _P.b1, "b_R": _P.b4}
_IN = ("w_L", "w_R", "r_L", "r_R")
_RATE = ("dw_L", "dw_R", "dr_L", "dr_R")
_OUT = ("h_L", "h_R", "dh_L", "dh_R")
OUTPUTS_BEFORE_JUMPS = True
_CONTINUOUS = np.array([True, True, False, False])   # the plate's motion is continuous, rails may step
VARIABLES = tuple(
    [Variable(n, "parameter", "1", f"wheelset parameter {n}", start=_WS[n]) for n in WHEELSET_PARAMETER_NAMES]
    + [Variable(n, "parameter", "1", f"axle-box spring {n}", start=v) for n, v in _SPRINGS.items()]
    + [Variable("start_on_inputs", "parameter", "1", "start riding the initial inputs' ramp",
                type="Boolean", start=False, variability="fixed")]
    + [Variable(n, "input", "m", f"input {n}", start=0.0) for n in _IN]
    + [Variable(n, "input", "m/s", f"rate {n}", start=0.0) for n in _RATE]
    + [Variable("h_L", "output", "m", "left axle-box height"),
       Variable("h_R", "output", "m", "right axle-box height"),
       Variable("dh_L", "output", "m/s", "left axle-box rate", depends=("r_L", "r_R")),
       Variable("dh_R", "output", "m/s", "right axle-box rate", depends=("r_L", "r_R"))])


class Plate3dofTestSpringWheelset(Fmi2Slave):
    VARIABLES = VARIABLES
    author = "plate3dof tests"
    description = "wheelset with the axle-box springs, coupled by motion (test only)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.v = {var.name: var.start for var in VARIABLES}
        for var in VARIABLES:
            cls = Boolean if var.type == "Boolean" else Real
            causality = getattr(Fmi2Causality, var.causality)
            kw = dict(causality=causality, getter=lambda n=var.name: self._get(n))
            if var.causality in ("parameter", "input"):
                kw["setter"] = lambda x, n=var.name: self.v.__setitem__(n, x)
                kw["variability"] = Fmi2Variability.fixed if var.variability == "fixed" else (
                    Fmi2Variability.tunable if var.causality == "parameter" else Fmi2Variability.continuous)
            else:
                kw["variability"] = Fmi2Variability.continuous
            self.register_variable(cls(var.name, **kw))
        self.stepper: FOHStepper | None = None
        self.initialized = False

    def _u(self):
        return (np.array([self.v[n] for n in _IN], float), np.array([self.v[n] for n in _RATE], float))

    def _build(self) -> None:
        ws = WheelsetParams(**{n: float(self.v[n]) for n in WHEELSET_PARAMETER_NAMES})
        self.system = spring_wheelset_system(ws, (self.v["k_L"], self.v["k_R"]), (self.v["b_L"], self.v["b_R"]))
        self.H = np.array([[1.0, -ws.y_L], [1.0, ws.y_R]])
        self.stepper = FOHStepper(self.system)

    def _initial(self) -> None:
        u, du = self._u()
        if self.v["start_on_inputs"]:
            self.stepper.set_state(self.stepper.on_inputs(u, du))
        else:
            self.stepper.set_state(self.stepper.at_rest_state())

    def _get(self, name: str) -> float:
        if name not in _OUT:
            return self.v[name]
        if self.stepper is None:
            self._build()
        if not self.initialized:
            self._initial()
        u, _ = self._u()
        s = self.stepper.s if OUTPUTS_BEFORE_JUMPS else post_jump_continuous(self.stepper, u, _CONTINUOUS)
        q, qd = s[:2] @ self.H.T, s[2:] @ self.H.T
        return float({"h_L": q[0], "h_R": q[1], "dh_L": qd[0], "dh_R": qd[1]}[name])

    def exit_initialization_mode(self):
        self._build()
        self._initial()
        self.initialized = True

    def do_step(self, current_time, step_size):
        u, du = self._u()
        step_continuous(self.stepper, u, du, step_size, _CONTINUOUS)
        return True

    def _get_fmu_state(self):
        st = self.stepper.state
        return {"s": st.s.tolist(), "h_end": st.h_end.tolist(), "v": dict(self.v),
                "initialized": self.initialized}

    def _set_fmu_state(self, state):
        self.v = dict(state["v"])
        self._build()
        self.stepper.set_state(SystemState(np.array(state["s"]), np.array(state["h_end"])))
        self.initialized = state["initialized"]
