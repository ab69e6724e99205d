"""The shell shared by every track-profile source FMU (fmu_src/plate3dof_src_*.py).

A source script is a subclass with SPEC = one plate3dof.profiles.SourceSpec (its variable table
and its profile builder) and nothing else. Registration comes from SPEC.variables; the profile
is built from the parameter values when first needed after they changed; outputs are the
profile at the current communication time:

- after setup/initialization: h(t0), dh(t0);  after doStep(t, dt): h(t + dt), dh(t + dt)

(the timing convention each source states in its description). Like the plate FMU, a callback
never raises (pythonfmu would turn the exception into fmi2Fatal): a bad parameter is logged with
status error, outputs read NaN, and every doStep is refused with fmi2Discard naming the reason.
"""
from __future__ import annotations

import ctypes
import math
from typing import Any, ClassVar

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from ..params import ParameterError
from ..profiles.tables import SourceSpec

def keep_namespace(namespace: dict) -> None:
    """Call as keep_namespace(globals()) at module level of an FMU script.

    pythonfmu 0.7.0's class loader (findClass in its export library) runs the script again in
    the module's namespace on every fmi2Instantiate and then Py_DECREFs that namespace dict,
    which PyModule_GetDict only lent it. A script whose namespace has few other references
    (a source script defines no function) loses the dict at the first instantiation: the next
    fmi2Instantiate in the process fails ("module has no attribute ''") and the interpreter
    later crashes. Run at module level, this adds one reference at import and one on each
    re-run, just before the loader takes its one away."""
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(namespace))


_TYPES = {"Real": Real, "Integer": Integer, "String": String}
_CONVERT = {"Real": float, "Integer": int, "String": str}
_STATE_VERSION = 1


class SourceSlave(Fmi2Slave):
    SPEC: ClassVar[SourceSpec]
    VARIABLES: ClassVar[tuple] = ()
    author = "plate3dof"

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        spec = getattr(cls, "SPEC", None)
        if spec is None:
            raise TypeError(f"{cls.__name__}: a source FMU class needs SPEC (a SourceSpec)")
        if cls.__name__ != spec.model_name:   # the FMU file is named after the class
            raise TypeError(f"class {cls.__name__} must be named {spec.model_name} (its SPEC's model name)")
        cls.VARIABLES = spec.variables
        cls.description = spec.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._params: dict[str, Any] = {v.name: v.start for v in self.SPEC.parameters}
        self._types = {v.name: v.type for v in self.SPEC.parameters}
        self._outputs = [v.name for v in self.VARIABLES if v.causality == "output"]
        self._time = 0.0
        self._initialized = False
        self._profile = None
        self._profile_key: tuple | None = None
        self._values = [math.nan] * len(self._outputs)
        self._values_key: tuple | None = None
        self._failure: str | None = None
        for v in self.VARIABLES:
            self._register(v)

    # --- registration from the one table ----------------------------------------------------
    def _register(self, v) -> None:
        kw: dict[str, Any] = dict(causality=getattr(Fmi2Causality, v.causality),
                                  description=v.description)
        if v.causality == "output":
            i = self._outputs.index(v.name)
            kw.update(variability=Fmi2Variability.continuous, getter=lambda: self._output(i))
        else:
            kw.update(variability=getattr(Fmi2Variability, v.variability or "fixed"),
                      getter=lambda: self._params[v.name],
                      setter=lambda value: self._set(v.name, value))
        self.register_variable(_TYPES[v.type](v.name, **kw))

    def _set(self, name: str, value) -> None:
        if self._initialized:
            self.log(f"parameter {name} is fixed: it cannot change after initialization "
                     f"(value {value!r} ignored)", Fmi2Status.error)
            return
        try:
            self._params[name] = _CONVERT[self._types[name]](value)
        except Exception as e:
            self._fail(f"parameter {name} = {value!r} is not a {self._types[name]}: {e!r}")

    # --- the profile and its values -----------------------------------------------------------
    def _key(self) -> tuple:
        return tuple(self._params.values())

    def _evaluate(self) -> None:
        """Outputs at the current time; on a bad parameter: NaN, logged once, failure kept."""
        key = self._key()
        if self._values_key == (self._time, key):
            return
        self._values_key = (self._time, key)
        if self._profile_key != key:
            self._profile, self._profile_key, self._failure = None, key, None
            try:
                self._profile = self.SPEC.build(self._params, self.resources).stepper()
            except ParameterError as e:
                self._fail(str(e))     # the library's message, numbers as the C core prints them
            except Exception as e:   # never let an exception become fmi2Fatal
                self._fail(f"{self.SPEC.name} source: building the profile failed: {e!r}")
        if self._profile is None:
            self._values = [math.nan] * len(self._outputs)
            return
        try:
            h, dh = self._profile.h_dh(self._time)   # one cos/sin pass for both (random tracks)
            self._values = [float(x) for x in (*h, *dh)]
        except Exception as e:
            self._fail(f"{self.SPEC.name} source failed at t = {self._time!r}: {e!r}")

    def _fail(self, msg: str) -> None:
        if self._failure != msg:
            self.log(msg, Fmi2Status.error)
        self._failure = msg
        self._values = [math.nan] * len(self._outputs)

    def _output(self, i: int) -> float:
        self._evaluate()
        return self._values[i]

    # --- FMI life cycle -----------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None):
        self._time = float(start_time)

    def exit_initialization_mode(self):
        self._evaluate()
        self._initialized = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not (step_size > 0 and math.isfinite(step_size)):
            self.log(f"do_step at t = {current_time!r} refused (fmi2Discard): communication step "
                     f"size {step_size!r} breaks the rule: step size > 0 and finite", Fmi2Status.error)
            return False
        self._time = current_time + step_size
        self._evaluate()
        if self._failure is not None:
            self.log(f"do_step at t = {current_time!r} refused (fmi2Discard): {self._failure}",
                     Fmi2Status.error)
            return False
        return True

    # --- FMU state: time and parameters are all of it ------------------------------------------
    def _get_fmu_state(self):
        return {"version": _STATE_VERSION, "time": self._time, "initialized": self._initialized,
                "params": dict(self._params)}

    def _set_fmu_state(self, state):
        if state.get("version") != _STATE_VERSION:
            self._fail(f"FMU state version {state.get('version')!r}, expected {_STATE_VERSION}")
            return
        self._params = dict(state["params"])
        self._time = float(state["time"])
        self._initialized = bool(state["initialized"])
        self._values_key = None
