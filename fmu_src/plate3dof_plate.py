"""The plate FMU (FMI 2.0 co-simulation, pythonfmu): a thin shell over plate3dof's exact stepper.

Every variable comes from plate3dof.variables.PLATE_VARIABLES. The physics is the library's:
ExactStepper for the step and OutputMap for the outputs (applied as the two matrices
plate3dof.cosim.affine samples from them, one product each per step), PlateParams for
validation. This shell only keeps the FMI bookkeeping: parameter values, the last inputs, the
cached output vector, the FMU state and the error reporting.

Outputs at a communication point are right-continuous: computed from the state just after the
inputs set for that time have acted (stepper.post_jump(h)), with those h and dh. With
continuous_inputs the step is plate3dof.motion_coupling.step_spread and the outputs those of the
state before any jump (as the native plate).

Errors never raise out of a callback (pythonfmu 0.7.0 turns a Python exception into fmi2Fatal and
leaves the instance unusable): they are logged through the FMI logger with status error and
do_step returns False, which pythonfmu reports as fmi2Discard. See README "The plate FMU".
"""
from __future__ import annotations

import math

# In the FMU, plate3dof and pythonfmu below are the FMU's own copies under a private package
# name: the build rewrites these imports and loads that package first (plate3dof.fmu_build.build,
# OWN_PACKAGE_LOADER), so that the FMU never touches the importing process's modules.
import numpy as np  # noqa: E402
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real  # noqa: E402
from pythonfmu.enums import Fmi2Status  # noqa: E402
from pythonfmu.default_experiment import DefaultExperiment  # noqa: E402

from plate3dof.cosim.affine import AffinePlate  # noqa: E402
from plate3dof.model import PlateModel  # noqa: E402
from plate3dof.outputs import OUTPUT_NAMES, OutputMap  # noqa: E402
from plate3dof.params import PARAMETER_NAMES, ParameterError, PlateParams, check_point, format_value  # noqa: E402
from plate3dof.unilateral import UnilateralStepper, plate_contacts, transmitted  # noqa: E402
from plate3dof.variables import INPUT_NAMES, PLATE_VARIABLES  # noqa: E402
from plate3dof.validity import sampling_flags, short_run_flags, static_load_flags  # noqa: E402

_CAUSALITY = {c.name: c for c in Fmi2Causality}
_VARIABILITY = {v.name: v for v in Fmi2Variability}
_STATE_VERSION = 2   # 2: with the contact state (lift-off)


def _contiguous(vrs: list[int], what: str) -> slice:
    if vrs != list(range(vrs[0], vrs[0] + len(vrs))):
        raise ValueError(f"the {what} of the variable table must be contiguous and in order")
    return slice(vrs[0], vrs[0] + len(vrs))


class Plate3dofPlate(Fmi2Slave):
    """3-DOF rigid plate (bounce w, roll phi_x, pitch phi_y) on four spring-damper supports."""

    VARIABLES = PLATE_VARIABLES
    author = "plate3dof"
    description = ("Rigid plate on four spring-damper supports, 3 DOF (bounce w, roll phi_x, "
                   "pitch phi_y), with mass, support and excitation asymmetry; exact "
                   "first-order-hold step with the damper-jump rule (plate3dof)")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=2.0, step_size=1e-3)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._values: list = []          # value of every variable, by value reference
        self._vr: dict[str, int] = {}
        for v in self.VARIABLES:
            self._register(v)
        vr = self._vr
        self._par_vr = [(n, vr[n]) for n in PARAMETER_NAMES]
        self._in = _contiguous([vr[n] for n in INPUT_NAMES], "inputs h1..h4, dh1..dh4")
        self._h = slice(self._in.start, self._in.start + 4)
        self._out = _contiguous([vr[n] for n in OUTPUT_NAMES], "outputs")
        self._q0 = [vr[f"Q0_{j}"] for j in range(1, 5)]
        self._Q = slice(vr["Q1"], vr["Q4"] + 1)
        self._liftoff = vr["liftoff"]
        # lift-off (parameter unilateral): plate3dof.unilateral's stepper, the contact state here
        self._unilateral = vr["unilateral"]
        self._contact = [vr[f"contact{j}"] for j in range(1, 5)]
        self._F = slice(vr["F1"], vr["F4"] + 1)
        self._n_lift = [vr[f"n_liftoff{j}"] for j in range(1, 5)]
        self._t_fl = [vr[f"t_flight{j}"] for j in range(1, 5)]
        self._z = [vr[f"z{j}"] for j in range(1, 5)]
        kinds = {v.name: v for v in self.VARIABLES}
        self._real_vrs = frozenset(vr[n] for n, v in kinds.items() if v.type == "Real")
        self._bool_vrs = frozenset(vr[n] for n, v in kinds.items() if v.type == "Boolean")
        self._settable = {vr[n]: v.causality for n, v in kinds.items()
                          if v.causality in ("parameter", "input")}
        self._fixed = frozenset(vr[n] for n, v in kinds.items() if v.variability == "fixed")
        # internal state (all of it goes into the FMU state)
        self._time = 0.0
        self._initialized = False
        self._failure: str | None = None   # a parameter problem: every step is refused
        self._params_dirty = True          # rebuild model, stepper, output map before use
        self._stale = True                 # outputs need recomputing (inputs or state changed)
        self._plate: AffinePlate | None = None
        self._x = np.zeros(18)             # (s, h_end | h, dh): the stepper state, then the inputs
        self._stop_time = None             # the experiment's, for the short-run flag
        self._flagged_steps: set[float] = set()   # step sizes already judged (one log each)
        self._params = None                # the validated PlateParams (for the flags)
        self._pw = None                    # unilateral: plate3dof.unilateral.PiecewiseLinear
        self._closed = np.ones(4, dtype=bool)   # unilateral: contact state, lift-offs, flights
        self._n_liftoff = np.zeros(4, dtype=int)
        self._t_flight = np.zeros(4)

    # --- registration from the one variable table ---------------------------------------------
    def _register(self, v) -> None:
        vr = len(self._values)
        self._vr[v.name] = vr
        self._values.append(v.start if v.start is not None else (False if v.type == "Boolean" else 0.0))
        variability = v.variability or ("tunable" if "arameter" in v.causality
                                        else "discrete" if v.type == "Boolean" else "continuous")
        cls = {"Real": Real, "Boolean": Boolean}[v.type]
        kwargs = dict(causality=_CAUSALITY[v.causality], variability=_VARIABILITY[variability],
                      description=v.description, getter=lambda: self._get(vr))
        if v.causality in ("parameter", "input"):
            kwargs["setter"] = lambda value: self._set(vr, value)
        self.register_variable(cls(v.name, **kwargs))

    # --- model (re)building -------------------------------------------------------------------
    def _rebuild(self) -> None:
        """Rebuild model, stepper and output map from the parameter values; keep the state."""
        self._params_dirty = False
        self._stale = True
        vals = self._values
        try:
            p = PlateParams(**{n: float(vals[i]) for n, i in self._par_vr})
            xA, yA = check_point(float(vals[self._vr["xA"]]), float(vals[self._vr["yA"]]))
            if vals[self._unilateral] and vals[self._vr["continuous_inputs"]]:   # two input rules
                raise ParameterError("unilateral = true with continuous_inputs = true: lift-off "
                                     "steps keep the exact damper-jump rule; set "
                                     "continuous_inputs = false")
        except ParameterError as e:
            self._failure = str(e)      # the library's message, numbers as the C core prints them
            self._plate = None
            for i in self._q0:
                vals[i] = math.nan
            return
        self._failure = None
        self._params = p
        self._flagged_steps = set()
        model = PlateModel(p)
        self._plate = AffinePlate(OutputMap(model, xA, yA),   # the state self._x[:10] stays
                                  continuous=bool(vals[self._vr["continuous_inputs"]]))
        self._pw = plate_contacts(model) if self._values[self._unilateral] else None
        for i, q in zip(self._q0, model.static_loads):
            vals[i] = float(q)

    def _initial_state(self) -> np.ndarray:
        on_inputs = bool(self._values[self._vr["start_on_inputs"]])
        ramp = bool(self._values[self._vr["start_on_ramp"]])
        dh0 = np.array(self._values[self._h.stop:self._in.stop]) if ramp else None
        return self._plate.initial_state(on_inputs, np.array(self._values[self._h]), dh0)

    # --- outputs: one OutputMap evaluation per change of inputs or state ------------------------
    def _refresh(self) -> None:
        if self._params_dirty:
            self._rebuild()
        vals = self._values
        if self._plate is None:
            vals[self._out] = [math.nan] * (self._out.stop - self._out.start)
            vals[self._liftoff] = False
            vals[self._F] = [math.nan] * 4
        else:
            x = self._x
            if not self._initialized:  # initialization mode: outputs from the initial state
                x[:10] = self._initial_state()
            x[10:] = vals[self._in]
            if self._pw is None:
                vals[self._out] = self._plate.outputs(x).tolist()
                vals[self._F] = vals[self._Q]          # the linear model transmits Q_j
                closed, n_lift, t_fl, z = [True] * 4, [0.0] * 4, [0.0] * 4, [1.0] * 4
            else:
                closed, n_lift, t_fl = self._unilateral_outputs(x)
                z = vals[self._Q]
            vals[self._liftoff] = min(vals[self._Q]) < 0
            for i, c, n, tf, zj in zip(self._contact, closed, n_lift, t_fl, z):
                vals[i] = bool(c)
            for i, v in zip(self._n_lift, n_lift):
                vals[i] = float(v)
            for i, v in zip(self._t_fl, t_fl):
                vals[i] = float(v)
            for i, v in zip(self._z, z):
                vals[i] = float(v)
        self._stale = False

    # --- lift-off: plate3dof.unilateral -------------------------------------------------------
    def _stepper(self) -> UnilateralStepper:
        """The library's unilateral stepper at the current state and contact state."""
        st = UnilateralStepper(self._pw, self._x[:6], self._x[6:10], self._time)
        st.closed = self._closed.copy()
        st.n_liftoff = self._n_liftoff.copy()
        st.t_flight = self._t_flight.copy()
        return st

    def _unilateral_outputs(self, x: np.ndarray):
        """Outputs at the communication point: the state and contact set just after the current
        inputs acted (the clipped jump rule), as simulate_exact(unilateral=True) reports them."""
        vals = self._values
        h, dh = x[10:14], x[14:18]
        st = self._stepper()
        if not self._initialized:   # initialization: the contact set of the initial state
            st.closed = self._pw.Q(x[:6], x[6:10], np.zeros(4)) >= 0
        s = st.apply_inputs(h, dh)
        y = self._plate.omap(s[None], h[None], dh[None])
        F = transmitted(self._plate.omap.model, y, st.closed[None], self._plate.omap.xA,
                        self._plate.omap.yA)
        vals[self._out] = y[0].tolist()
        vals[self._F] = F[0].tolist()
        return st.closed, st.n_liftoff, st.t_flight

    def _get(self, vr: int):
        if self._stale or self._params_dirty:
            self._refresh()
        return self._values[vr]

    def _set(self, vr: int, value) -> None:
        causality = self._settable.get(vr)
        if causality is None:
            self._log_error(f"variable {self._name(vr)} cannot be set (it is not a parameter or input)")
            return
        if vr in self._fixed and self._initialized:
            self._log_error(f"parameter {self._name(vr)} is fixed: it cannot change after "
                            f"initialization (value {value!r} ignored)")
            return
        self._values[vr] = value
        self._stale = True
        if causality == "parameter":
            self._params_dirty = True

    def _name(self, vr: int) -> str:
        return self.vars[vr].name if vr in self.vars else f"#{vr}"

    def _log_error(self, msg: str) -> None:
        self.log(msg, Fmi2Status.error)

    def _log_flags(self, flags) -> None:
        """The library's validity flags (plate3dof.validity) as fmi2Warning-category messages:
        the run goes on, the importer's log says what the model cannot vouch for."""
        for f in flags:
            self.log(f"results outside the model's validity: {f}", Fmi2Status.warning)

    # --- the FMI value interface: fast paths, never raising -------------------------------------
    def get_real(self, vrs):
        try:
            if self._stale or self._params_dirty:
                self._refresh()
            if not self._real_vrs.issuperset(vrs):
                bad = [self._name(vr) for vr in vrs if vr not in self._real_vrs]
                self._log_error(f"get_real on non-Real variables {bad}: NaN returned")
                vals = self._values
                return [float(vals[vr]) if vr in self._real_vrs else math.nan for vr in vrs]
            vals = self._values
            return [vals[vr] for vr in vrs]
        except Exception as e:  # never let an exception become fmi2Fatal
            self._log_error(f"get_real failed: {e!r}")
            return [math.nan] * len(vrs)

    def get_boolean(self, vrs):
        try:
            if self._stale or self._params_dirty:
                self._refresh()
            return [bool(self._values[vr]) if vr in self._bool_vrs else False for vr in vrs]
        except Exception as e:
            self._log_error(f"get_boolean failed: {e!r}")
            return [False] * len(vrs)

    def set_real(self, vrs, values):
        try:
            ins, vals = self._in, self._values
            for vr, value in zip(vrs, values):
                if ins.start <= vr < ins.stop:   # the hot path: inputs
                    vals[vr] = value
                elif vr in self._real_vrs:
                    self._set(vr, value)
                else:
                    self._log_error(f"set_real on non-Real variable {self._name(vr)} ignored")
            self._stale = True
        except Exception as e:
            self._fail(f"set_real failed: {e!r}")

    def set_boolean(self, vrs, values):
        try:
            for vr, value in zip(vrs, values):
                if vr in self._bool_vrs:
                    self._set(vr, bool(value))
                else:
                    self._log_error(f"set_boolean on non-Boolean variable {self._name(vr)} ignored")
        except Exception as e:
            self._fail(f"set_boolean failed: {e!r}")

    def get_integer(self, vrs):
        self._log_error(f"get_integer: this FMU has no Integer variables ({list(vrs)})")
        return [0] * len(vrs)

    def get_string(self, vrs):
        self._log_error(f"get_string: this FMU has no String variables ({list(vrs)})")
        return [""] * len(vrs)

    def set_integer(self, vrs, values):
        self._log_error(f"set_integer: this FMU has no Integer variables ({list(vrs)})")

    def set_string(self, vrs, values):
        self._log_error(f"set_string: this FMU has no String variables ({list(vrs)})")

    def _fail(self, msg: str) -> None:
        self._failure = msg
        self._log_error(msg)

    # --- FMI life cycle -----------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None):
        self._time = float(start_time)
        self._stop_time = None if stop_time is None else float(stop_time)

    def exit_initialization_mode(self):
        try:
            self._refresh()
            if self._failure is None:
                self._x[:10] = self._initial_state()
                if self._pw is not None:   # closed on the initial state at rest (before any jump)
                    self._closed = self._pw.Q(self._x[:6], self._x[6:10], np.zeros(4)) >= 0
                self._stale = True
                flags = static_load_flags(self._params)
                if self._stop_time is not None and self._stop_time > self._time:
                    flags += short_run_flags(self._params, self._stop_time - self._time)
                self._log_flags(flags)
            else:  # refused here already; every step is refused until the parameters are valid
                self._log_error(f"invalid parameters, the FMU will not step: {self._failure}")
            self._initialized = True
        except Exception as e:
            self._fail(f"exit_initialization_mode failed: {e!r}")
            self._initialized = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            if not (step_size > 0 and math.isfinite(step_size)):
                return self._refuse(current_time, f"communication step size {step_size!r} breaks "
                                    "the rule: step size > 0 and finite")
            if self._params_dirty:
                self._rebuild()
            if self._failure is not None:
                return self._refuse(current_time, self._failure)
            vals = self._values
            u = vals[self._in]
            if not all(map(math.isfinite, u)):
                bad = next(i for i, x in enumerate(u) if not math.isfinite(x))
                return self._refuse(current_time, f"input {INPUT_NAMES[bad]} = {format_value(u[bad])} breaks "
                                    "the rule: inputs must be finite")
            if step_size not in self._flagged_steps:   # judged once a step size: no per-step cost
                self._flagged_steps.add(step_size)
                self._log_flags(sampling_flags(self._params, step_size))
            x = self._x
            x[10:] = u
            if self._pw is None:
                x[:10] = self._plate.step_matrix(step_size) @ x
            else:
                self._unilateral_step(current_time, step_size)
            self._time = current_time + step_size
            self._stale = True
            return True
        except Exception as e:  # an exception here would become fmi2Fatal
            return self._refuse(current_time, f"step failed: {e!r}")

    def _unilateral_step(self, t: float, dt: float) -> None:
        """The library's step through every contact event (ZenoError: refused by the caller,
        the state untouched); each event logged."""
        x = self._x
        st = self._stepper()
        st.t = t
        st.apply_inputs(x[10:14], x[14:18])
        st.step(x[10:14], x[14:18], dt)
        x[:6], x[6:10] = st.s, st.h_end
        self._closed, self._n_liftoff, self._t_flight = st.closed, st.n_liftoff, st.t_flight
        for e in st.events:
            self.log(f"contact event at t = {e.t!r} s: support {e.element + 1} "
                     f"{'closes (lands)' if e.closing else 'opens (lifts off)'}", Fmi2Status.ok,
                     "logAll")

    def _refuse(self, t: float, msg: str) -> bool:
        self._log_error(f"do_step at t = {t!r} refused (fmi2Discard): {msg}")
        return False

    # --- FMU state: everything, JSON-serialisable, bit-identical --------------------------------
    def _get_fmu_state(self):
        return {"version": _STATE_VERSION, "time": self._time, "initialized": self._initialized,
                "values": list(self._values), "stepper": self._x[:10].tolist(),
                "failure": self._failure, "closed": self._closed.tolist(),
                "n_liftoff": self._n_liftoff.tolist(), "t_flight": self._t_flight.tolist()}

    def _set_fmu_state(self, state):
        try:
            if state.get("version") != _STATE_VERSION:
                raise ValueError(f"FMU state version {state.get('version')!r}, "
                                 f"expected {_STATE_VERSION}")
            values = list(state["values"])
            if len(values) != len(self._values):
                raise ValueError(f"FMU state has {len(values)} values, expected {len(self._values)}")
            self._values = values
            self._time = float(state["time"])
            self._initialized = bool(state["initialized"])
            z = np.array(state["stepper"], dtype=float)
            if z.shape != (10,):
                raise ValueError(f"FMU state: stepper state needs 10 numbers, got {z.shape}")
            closed = np.array(state["closed"], dtype=bool)
            n_lift = np.array(state["n_liftoff"], dtype=int)
            t_fl = np.array(state["t_flight"], dtype=float)
            if closed.shape != (4,) or n_lift.shape != (4,) or t_fl.shape != (4,):
                raise ValueError("FMU state: the contact state needs 4 values each")
            self._rebuild()
            self._x[:10] = z
            self._closed, self._n_liftoff, self._t_flight = closed, n_lift, t_fl
            self._failure = state["failure"] if self._failure is None else self._failure
            self._stale = True
        except Exception as e:
            self._fail(f"set FMU state failed: {e!r}")
