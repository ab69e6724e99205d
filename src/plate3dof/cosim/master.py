"""A co-simulation master on fmpy's FMU API (fmpy.fmi2.FMU2Slave), exact for the plate.

    cosimulate(components, connections, stop_time, step_size, start_time=0.0, outputs=None)

components: {instance: (FMU path, {variable: start value})}; connections: [(src instance,
src variable, dst instance, dst variable)]. Any acyclic graph of co-simulation FMUs runs; a
cycle (an algebraic loop, or a feedback this ordering cannot resolve) is refused with the
cycle named.

Order (Gauss-Seidel along the connection graph): the components are visited in topological
order, sources first. At every communication point t_k, and at t0 during initialization, each
component's outputs are passed to its successors before the successors' outputs are read, so
values that pass through a direct feedthrough arrive in the same instant. Initialization: each
component leaves initialization mode in that order right after its inputs were set, so the
plate sees h(t0) (fmpy's simulate_ssp starts connectors at 0). Stepping: every component steps
from t_k with its inputs of t_k. With the sources' timing convention (after doStep(t, dt) the
outputs are the values at t + dt) the plate receives h(t_k), dh(t_k) for its step from t_k,
which is what its first-order hold integrates exactly; handing it h(t_k + dt) would shift the
input by one step.

Recording: the requested outputs ('instance.variable'; default every output) at every
communication point, t0 included, each row labelled with its time, after the values of that
time have been passed on (so the plate's right-continuous outputs are recorded). The result is
a numpy structured array ('time' + columns, all float64) and can be written as CSV that
fmpy.util.read_csv reads back exactly.

Errors: every FMI call is checked. fmpy's FMU2Slave raises FMICallException for Discard, Error
and Fatal without a reason; the master re-raises it as CosimError naming the instance, the FMU
file, the call, the status and the time, with the messages the FMU logged (instances are
created with loggingOn, since pythonfmu forwards nothing otherwise). A Warning status (which
fmpy lets pass) raises too unless allow_warnings=True, and a call that returns OK but logged an
error is treated as failed. No result is returned unless every step succeeded;
instances are terminated and freed also on error.
"""
from __future__ import annotations

import atexit
import ctypes
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .status import FMULog, status_name
from .teardown import release_pythonfmu_binaries

Value = float | int | bool | str
Connection = tuple[str, str, str, str]
Components = Mapping[str, tuple[str | Path, Mapping[str, Value]]]

WARNING = 1
ERROR = 3
FATAL = 4

_VR = ctypes.c_uint32                  # fmi2ValueReference
_CTYPES = {"Real": lambda: ctypes.c_double, "Integer": lambda: ctypes.c_int,
           "Boolean": lambda: ctypes.c_int}   # fmi2Real, fmi2Integer, fmi2Boolean
_CONVERT = {"Real": float, "Integer": int, "Boolean": lambda x: int(bool(x))}


class CosimError(RuntimeError):
    """An FMU call failed (or logged an error): which instance, FMU, call, status, time, why."""

    def __init__(self, instance: str, fmu: str, call: str, status: int | None, time: float | None,
                 reasons: Sequence[str] = ()):
        self.instance, self.fmu, self.call, self.status, self.time = instance, fmu, call, status, time
        self.reasons = list(reasons)
        at = "" if time is None else f" at t = {time!r}"
        st = "raised" if status is None else f"returned {status_name(status)}"
        why = "; ".join(self.reasons) if self.reasons else "no reason logged by the FMU"
        super().__init__(f"instance {instance!r} ({fmu}): {call}{at} {st}: {why}")


# --- logging: one callback per instance, no fmpy proxy ---------------------------------------------
def _callbacks(log: FMULog):
    """fmi2CallbackFunctions whose logger writes into `log`. fmpy's addLoggerProxy is not used:
    it keeps ONE process-wide logger (the last registered), so with several instances the
    messages of one land in another's log. Without it a message that relies on printf
    arguments arrives unformatted; pythonfmu passes its messages ready-made."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(log)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    log._keep = [cb]   # the C side holds raw pointers into it
    return cb


# --- FMU files: extracted once per process ------------------------------------------------------
_EXTRACTED: dict[tuple[str, int, int], tuple[str, Any]] = {}


def _unzipped(path: Path) -> tuple[str, Any]:
    """(unzip directory, model description) of an FMU, extracted once per file version."""
    from fmpy import extract, read_model_description

    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    if key not in _EXTRACTED:
        md = read_model_description(str(path))
        _EXTRACTED[key] = (extract(str(path)), md)
    return _EXTRACTED[key]


@atexit.register
def _remove_extracted() -> None:
    for d, _ in _EXTRACTED.values():
        shutil.rmtree(d, ignore_errors=True)


# --- the connection graph ------------------------------------------------------------------------
def endpoint_problem(connection: Connection, src: Any, dst: Any) -> str | None:
    """The first rule the two ends of a connection break, or None: output -> input, one type,
    one unit (where both declare one). `src`, `dst` are anything with causality, type and unit:
    fmpy's ScalarVariable here, plate3dof.variables.Variable in the SSP writer."""
    a, va, b, vb = connection
    if src.causality != "output":
        return f"start {a}.{va} must be an output, it is a {src.causality} (not an output)"
    if dst.causality != "input":
        return f"end {b}.{vb} must be an input, it is a {dst.causality} (not an input)"
    if src.type != dst.type:
        return f"types differ ({src.type} -> {dst.type})"
    su, du = getattr(src, "unit", None), getattr(dst, "unit", None)
    if su and du and su != du:
        return f"units differ ({su} -> {du}); no unit conversion is applied"
    return None


def dependency_order(names: Iterable[str], connections: Iterable[Connection]) -> list[str]:
    """Topological order of the instances (stable: ties keep the given order). Raises ValueError
    naming a cycle."""
    names = list(names)
    succ: dict[str, list[str]] = {n: [] for n in names}
    for a, _, b, _ in connections:
        if b not in succ[a]:
            succ[a].append(b)
    state: dict[str, str] = {}
    order: list[str] = []

    def visit(n: str, path: list[str]) -> None:
        if state.get(n) == "done":
            return
        if state.get(n) == "open":
            cycle = path[path.index(n):] + [n]
            raise ValueError("the connections form a cycle " + " -> ".join(cycle) + ": an algebraic "
                             "loop or a feedback, which this Gauss-Seidel master does not iterate")
        state[n] = "open"
        for m in succ[n]:
            visit(m, path + [n])
        state[n] = "done"
        order.append(n)

    for n in names:
        visit(n, [])
    return order[::-1]


def time_points(start_time: float, stop_time: float, step_size: float) -> np.ndarray:
    """start + k step (multiplied, no drift); a last shorter step lands on stop_time exactly."""
    for name, v in (("start_time", start_time), ("stop_time", stop_time), ("step_size", step_size)):
        if not math.isfinite(v):
            raise ValueError(f"{name} = {v!r} must be finite")
    if not step_size > 0:
        raise ValueError(f"step_size = {step_size!r} must be > 0")
    if not stop_time > start_time:
        raise ValueError(f"stop_time = {stop_time!r} must be > start_time = {start_time!r}")
    n = (stop_time - start_time) / step_size
    whole = round(n)
    if abs(n - whole) <= 1e-9 * max(1.0, n):
        return start_time + step_size * np.arange(whole + 1)
    t = start_time + step_size * np.arange(math.floor(n) + 1)
    return np.append(t, stop_time)


# --- one instance --------------------------------------------------------------------------------
@dataclass(eq=False)
class _Instance:
    name: str
    path: Path
    start_values: dict[str, Value]
    unzipdir: str = ""
    md: Any = None
    fmu: Any = None
    log: FMULog = field(default_factory=FMULog)
    vars: dict[str, Any] = field(default_factory=dict)
    instantiated: bool = False
    initialized: bool = False
    fatal: bool = False
    used: bool = False
    allow_warnings: bool = False

    def call(self, what: str, fn, *args, time: float | None = None):
        """Run one FMU call; any failure (or a logged error) becomes CosimError with context."""
        from fmpy.fmi1 import FMICallException

        start = len(self.log.messages)
        try:
            result = fn(*args)
        except FMICallException as e:
            self._failed(e.function, e.status, start, time, e)
        except Exception as e:
            raise CosimError(self.name, self.path.name, what, None, time, [repr(e)]) from e
        self._check(what, result, start, time)
        return result

    def call_c(self, what: str, fn, *args, time: float | None = None) -> None:
        """Run one FMI function as fmpy loaded it (the ctypes function `what` of fmu.dll, with
        fmpy's argument types): the per-step path, without fmpy's Python wrapper, checked
        exactly as call() checks the wrapper's outcome."""
        start = len(self.log.messages)
        status = fn(*args)
        if status > WARNING:   # what fmpy's wrapper raises, as the cause: the same error chain
            from fmpy.fmi1 import FMICallException

            self._failed(what, status, start, time, FMICallException(function=what, status=status))
        self._check(what, status, start, time)

    def _failed(self, function: str, status: int, start: int, time: float | None,
                cause: BaseException | None = None):
        self.fatal = self.fatal or status >= FATAL
        raise CosimError(self.name, self.path.name, function, status, time,
                         self.log.problems(start) or self.log.problems()) from cause

    def _check(self, what: str, result, start: int, time: float | None) -> None:
        if type(result) is int and result == WARNING and not self.allow_warnings:
            raise CosimError(self.name, self.path.name, what, WARNING, time,
                             self.log.problems(start) or ["(allow_warnings=True accepts warnings)"])
        logged = (len(self.log.messages) > start
                  and [m for m in self.log.messages[start:] if m[1] >= ERROR])
        if logged:
            raise CosimError(self.name, self.path.name, what, 0, time,
                             [f"logged [{status_name(s)}] {msg}" for _, s, _, msg in logged])

    def var(self, name: str):
        v = self.vars.get(name)
        if v is None:
            raise ValueError(f"instance {self.name!r} ({self.path.name}) has no variable {name!r}")
        return v

    def set(self, names_values: Sequence[tuple[str, Value]], time: float | None = None) -> None:
        groups: dict[str, tuple[list[int], list]] = {}
        for name, value in names_values:
            v = self.var(name)
            typ = "Integer" if v.type == "Enumeration" else v.type
            conv = {"Real": float, "Integer": int, "Boolean": bool, "String": str}[typ]
            vrs, vals = groups.setdefault(typ, ([], []))
            vrs.append(v.valueReference)
            vals.append(conv(value))
        for typ, (vrs, vals) in groups.items():
            self.call(f"fmi2Set{typ}", getattr(self.fmu, f"set{typ}"), vrs, vals, time=time)

    # The per-step value transfers call fmi2Set*/fmi2Get* (the ctypes functions fmpy loaded)
    # with value-reference and value arrays made once per run: fmpy's setReal/getReal build
    # both ctypes arrays on every call (some 15 us a step for the plate's 8 + 44 values).
    def _plan_calls(self, names: Sequence[str], setting: bool):
        plan: dict[str, tuple[list[int], list[int]]] = {}
        for i, name in enumerate(names):
            v = self.var(name)
            typ = "Integer" if v.type == "Enumeration" else v.type
            if typ == "String":
                what = "set from arrays or connections" if setting else "connected or recorded"
                raise ValueError(f"{self.name}.{name} is a String: only numbers can be {what}")
            vrs, idx = plan.setdefault(typ, ([], []))
            vrs.append(v.valueReference)
            idx.append(i)
        calls = []
        for typ, (vrs, idx) in plan.items():
            buf = (_CTYPES[typ]() * len(vrs))()
            fn = getattr(self.fmu.dll, f"fmi2{'Set' if setting else 'Get'}{typ}")
            # a numpy view of the value array: one tolist() instead of a ctypes access per value
            view = np.frombuffer(buf, dtype=np.float64 if typ == "Real" else np.int32)
            calls.append((f"fmi2{'Set' if setting else 'Get'}{typ}", fn,
                          (_VR * len(vrs))(*vrs), len(vrs), buf, idx, _CONVERT[typ], view))
        return calls

    def setter(self, names: Sequence[str]):
        """A function setting `names` to a list of values (converted to each variable's type as
        set() does), one FMI call per type."""
        calls = self._plan_calls(names, setting=True)
        component = self.fmu.component

        if len(calls) == 1 and calls[0][0] == "fmi2SetReal" and calls[0][5] == list(range(len(names))):
            what, fn, vr, n, buf, _, _, view = calls[0]

            def put_reals(values: Sequence[Value], time: float | None = None) -> None:
                view[:] = values          # one numpy copy into the ctypes array
                self.call_c(what, fn, component, vr, n, buf, time=time)
            return put_reals

        def put(values: Sequence[Value], time: float | None = None) -> None:
            for what, fn, vr, n, buf, idx, conv, _ in calls:
                for j, i in enumerate(idx):
                    buf[j] = conv(values[i])
                self.call_c(what, fn, component, vr, n, buf, time=time)
        return put

    def getter(self, names: Sequence[str]):
        """A function returning the values of `names` (as floats), one FMI call per type."""
        calls = self._plan_calls(names, setting=False)
        component = self.fmu.component
        if len(calls) == 1 and calls[0][0] == "fmi2GetReal":   # the common case: Reals only
            what, fn, vr, n, buf, idx, _, view = calls[0]
            if idx == list(range(len(names))):
                def get_reals(time: float | None = None) -> list[float]:
                    self.call_c(what, fn, component, vr, n, buf, time=time)
                    return view.tolist()
                return get_reals

        # mixed types (the plate's Reals and its Boolean liftoff): one float array, each type's
        # values placed by one fancy-index assignment (a Python loop per value cost ~25 us)
        placed = [(what, fn, vr, n, buf, np.array(idx), view)
                  for what, fn, vr, n, buf, idx, _, view in calls]

        def get(time: float | None = None) -> np.ndarray:
            out = np.empty(len(names))
            for what, fn, vr, n, buf, idx, view in placed:
                self.call_c(what, fn, component, vr, n, buf, time=time)
                out[idx] = view
            return out
        return get


def _index(idx: list[int]) -> list[int] | slice:
    """A slice for contiguous columns (a plain numpy row assignment), else the list."""
    return slice(idx[0], idx[-1] + 1) if idx == list(range(idx[0], idx[0] + len(idx))) else idx


class Cosimulation:
    """Instantiated components and their connections, runnable several times (reset between
    runs). Use as a context manager, or call close(); `cosimulate` does both for one run."""

    def __init__(self, components: Components, connections: Sequence[Connection] = (),
                 allow_warnings: bool = False):
        from fmpy.fmi2 import FMU2Slave

        if not components:
            raise ValueError("components: give at least one {instance: (fmu path, start values)}")
        self.instances: dict[str, _Instance] = {}
        try:
            for name, spec in components.items():
                try:
                    path, start = spec
                except (TypeError, ValueError):
                    raise ValueError(f"components[{name!r}] must be (fmu path, start values dict)") from None
                path = Path(path)
                if not path.is_file():
                    raise ValueError(f"components[{name!r}]: FMU file {path} does not exist")
                inst = _Instance(name, path, dict(start or {}), allow_warnings=allow_warnings)
                inst.unzipdir, inst.md = _unzipped(path)
                if inst.md.coSimulation is None:
                    raise ValueError(f"components[{name!r}]: {path.name} is not a co-simulation FMU")
                inst.vars = {v.name: v for v in inst.md.modelVariables}
                inst.fmu = FMU2Slave(guid=inst.md.guid, unzipDirectory=inst.unzipdir,
                                     modelIdentifier=inst.md.coSimulation.modelIdentifier,
                                     instanceName=name)
                self.instances[name] = inst
                inst.call("fmi2Instantiate", inst.fmu.instantiate, False, _callbacks(inst.log), True)
                inst.instantiated = True
            self.connections = [tuple(c) for c in connections]
            self._check_connections()
            self.order = dependency_order(self.instances, self.connections)
        except BaseException:
            self.close()
            raise

    # --- checks -----------------------------------------------------------------------------
    def _check_connections(self) -> None:
        seen: dict[tuple[str, str], Connection] = {}
        for c in self.connections:
            if len(c) != 4:
                raise ValueError(f"connection {c!r}: use (src instance, src variable, dst instance, dst variable)")
            a, va, b, vb = c
            for inst in (a, b):
                if inst not in self.instances:
                    raise ValueError(f"connection {c!r}: no component named {inst!r}")
            if a == b:
                raise ValueError(f"connection {c!r} connects {a!r} to itself (an algebraic loop)")
            problem = endpoint_problem(c, self.instances[a].var(va), self.instances[b].var(vb))
            if problem:
                raise ValueError(f"connection {c!r}: {problem}")
            if (b, vb) in seen:
                raise ValueError(f"connection {c!r}: input {b}.{vb} is already fed by {seen[(b, vb)]!r}")
            seen[(b, vb)] = c

    def _plan(self, outputs: Sequence[str] | None):
        """Per instance in order: a getter of its connected outputs and where they go; the
        recorded columns and their getters."""
        transfers = []
        for name in self.order:
            conns = [c for c in self.connections if c[0] == name]
            if not conns:
                continue
            srcs = list(dict.fromkeys(c[1] for c in conns))
            get = self.instances[name].getter(srcs)
            dests: dict[str, list[tuple[str, int]]] = {}
            for _, va, b, vb in conns:
                dests.setdefault(b, []).append((vb, srcs.index(va)))
            puts = [(self.instances[b].setter([vb for vb, _ in pairs]), [i for _, i in pairs])
                    for b, pairs in dests.items()]
            transfers.append((name, get, puts))
        if outputs is None:
            columns = [f"{n}.{v.name}" for n in self.order for v in self.instances[n].md.modelVariables
                       if v.causality == "output" and v.type != "String"]
        else:
            columns = list(outputs)
        by_inst: dict[str, list[tuple[str, int]]] = {}
        for i, col in enumerate(columns):
            inst, _, var = col.partition(".")
            if inst not in self.instances or not var:
                raise ValueError(f"output {col!r}: use 'instance.variable' with an instance of "
                                 f"{', '.join(self.instances)}")
            by_inst.setdefault(inst, []).append((var, i))
        recorders = [(self.instances[n].getter([v for v, _ in lst]), _index([i for _, i in lst]))
                     for n, lst in by_inst.items()]
        return transfers, columns, recorders

    def _transfer(self, transfers, time: float) -> None:
        for _, get, puts in transfers:
            values = get(time)
            for put, idx in puts:
                put([values[i] for i in idx], time)

    # --- running ----------------------------------------------------------------------------
    def run(self, stop_time: float, step_size: float, start_time: float = 0.0,
            start_values: Mapping[str, Mapping[str, Value]] | None = None,
            outputs: Sequence[str] | None = None,
            inputs: Mapping[str, Sequence[float]] | None = None) -> np.ndarray:
        """One run from start_time to stop_time. start_values ({instance: {var: value}})
        override the components' own start values for this run. inputs ({'instance.input':
        values}) feed unconnected inputs from arrays, one value per communication point (t0
        included, as time_points gives them), set at each point before the outputs are passed
        on, like a connected input."""
        unknown = set(start_values or {}) - set(self.instances)
        if unknown:
            raise ValueError(f"start_values for unknown instance(s) {sorted(unknown)}")
        times = time_points(float(start_time), float(stop_time), float(step_size))
        feeds = self._feeds(inputs or {}, len(times))
        transfers, columns, recorders = self._plan(outputs)
        t0 = float(times[0])
        values = {}
        for name in self.order:   # every start value checked before any FMU is touched
            inst = self.instances[name]
            values[name] = {**inst.start_values, **((start_values or {}).get(name, {}))}
            for var in values[name]:
                v = inst.var(var)
                if v.causality not in ("parameter", "input") and not (
                        v.causality == "local" and v.variability in ("fixed", "tunable")):
                    raise ValueError(f"start value for {name}.{var}: it is {v.causality} "
                                     f"({v.variability}), only parameters and inputs can be set")
        for name in self.order:   # a fresh start for every run
            inst = self.instances[name]
            if inst.used:
                inst.call("fmi2Reset", inst.fmu.reset, time=t0)
                inst.initialized = False
            inst.used = True
            inst.call("fmi2SetupExperiment", inst.fmu.setupExperiment, None, t0, float(times[-1]), time=t0)
            inst.set(list(values[name].items()), t0)
        for name in self.order:
            inst = self.instances[name]
            inst.call("fmi2EnterInitializationMode", inst.fmu.enterInitializationMode, time=t0)
            inst.initialized = True
        # leave initialization in order, each component right after its inputs were set
        for name in self.order:
            inst = self.instances[name]
            if name in feeds:
                feeds[name][0](feeds[name][1][0], t0)
            inst.call("fmi2ExitInitializationMode", inst.fmu.exitInitializationMode, time=t0)
            self._transfer([tr for tr in transfers if tr[0] == name], t0)
        rows = np.empty((len(times), len(columns)))
        self._record(rows, 0, recorders, t0)
        steps = np.full(len(times) - 1, float(step_size))
        if not math.isclose(times[-1] - times[-2], step_size, rel_tol=1e-9):
            steps[-1] = times[-1] - times[-2]     # the last, shorter step onto stop_time
        do_steps = [(inst, inst.fmu.dll.fmi2DoStep, inst.fmu.component)
                    for inst in (self.instances[n] for n in self.order)]
        for k, dt in enumerate(steps):
            t = float(times[k])
            for inst, do_step, component in do_steps:
                inst.call_c("fmi2DoStep", do_step, component, t, float(dt), 1, time=t)
            t_next = float(times[k + 1])
            for put, rows_of in feeds.values():
                put(rows_of[k + 1], t_next)
            self._transfer(transfers, t_next)
            self._record(rows, k + 1, recorders, t_next)
        out = np.empty(len(times), dtype=[("time", float)] + [(c, float) for c in columns])
        out["time"] = times
        for i, c in enumerate(columns):
            out[c] = rows[:, i]
        return out

    def _feeds(self, inputs: Mapping[str, Sequence[float]], n_times: int):
        """{instance: (setter, rows)} for inputs fed from arrays, every name and length checked."""
        connected = {(c[2], c[3]) for c in self.connections}
        per: dict[str, tuple[list[str], list[np.ndarray]]] = {}
        for key, values in inputs.items():
            inst, _, var = str(key).partition(".")
            if inst not in self.instances or not var:
                raise ValueError(f"inputs[{key!r}]: use 'instance.variable' with an instance of "
                                 f"{', '.join(self.instances)}")
            v = self.instances[inst].var(var)
            if v.causality != "input":
                raise ValueError(f"inputs[{key!r}]: {inst}.{var} is {v.causality}, not an input")
            if (inst, var) in connected:
                raise ValueError(f"inputs[{key!r}]: {inst}.{var} is already fed by a connection")
            arr = np.asarray(values, dtype=float)
            if arr.shape != (n_times,):
                raise ValueError(f"inputs[{key!r}] has shape {arr.shape}: one value per "
                                 f"communication point is needed ({n_times}, t0 included)")
            names, arrays = per.setdefault(inst, ([], []))
            names.append(var)
            arrays.append(arr)
        return {inst: (self.instances[inst].setter(names), np.column_stack(arrays).tolist())
                for inst, (names, arrays) in per.items()}

    @staticmethod
    def _record(rows: np.ndarray, k: int, recorders, time: float) -> None:
        for get, idx in recorders:
            rows[k, idx] = get(time)

    def close(self) -> None:
        """Terminate (if initialized) and free every instance; errors here are collected and
        raised after all were freed."""
        problems = []
        for inst in reversed(list(getattr(self, "instances", {}).values())):
            if not inst.instantiated:
                continue
            try:
                if inst.initialized and not inst.fatal:
                    inst.fmu.terminate()
            except Exception as e:
                problems.append(f"{inst.name}: fmi2Terminate: {e}")
            try:
                inst.fmu.freeInstance()
            except Exception as e:
                problems.append(f"{inst.name}: fmi2FreeInstance: {e}")
            inst.instantiated = inst.initialized = False
        release_pythonfmu_binaries()   # so the process exit finds nothing to free twice (issue 22)
        self.instances = {}
        if problems:
            raise RuntimeError("freeing the FMU instances: " + "; ".join(problems))

    def __enter__(self) -> "Cosimulation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def cosimulate(components: Components, connections: Sequence[Connection], stop_time: float,
               step_size: float, start_time: float = 0.0, outputs: Sequence[str] | None = None,
               csv: str | Path | None = None,
               inputs: Mapping[str, Sequence[float]] | None = None) -> np.ndarray:
    """One co-simulation run (see the module docstring and Cosimulation.run for inputs fed
    from arrays); optionally also written as CSV."""
    with Cosimulation(components, connections) as sim:
        result = sim.run(stop_time, step_size, start_time, outputs=outputs, inputs=inputs)
    if csv is not None:
        write_csv(csv, result)
    return result


def write_csv(path: str | Path, result: np.ndarray) -> Path:
    """CSV in fmpy's layout (quoted names, one row per time) with every float written exactly
    (17 significant digits), so fmpy.util.read_csv gives back the same numbers."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)      # csv="out/road.csv" in a fresh clone
    names = result.dtype.names
    with open(path, "w") as f:
        f.write(",".join(f'"{n}"' for n in names) + "\n")
        for row in result:
            f.write(",".join(repr(float(row[n])) for n in names) + "\n")
    return path


SUPPORT_SIGNALS = tuple(f"h{j}" for j in range(1, 5)) + tuple(f"dh{j}" for j in range(1, 5))


def plate_connections(source: str = "source", plate: str = "plate",
                      rates: bool = True) -> list[Connection]:
    """source.h_j -> plate.h_j (and source.dh_j -> plate.dh_j when rates is True)."""
    names = SUPPORT_SIGNALS if rates else SUPPORT_SIGNALS[:4]
    return [(source, n, plate, n) for n in names]


def run_plate_with_source(source_fmu: str | Path, plate_fmu: str | Path,
                          source_params: Mapping[str, Value] | None = None,
                          plate_params: Mapping[str, Value] | Any = None, stop_time: float = 1.0,
                          step_size: float = 1e-3, rates: bool = True,
                          outputs: Sequence[str] | None = None) -> np.ndarray:
    """A source FMU driving the plate FMU (instances 'source' and 'plate'). plate_params may be a
    dict or a plate3dof.PlateParams; rates=False connects only h1..h4 (dh stays 0)."""
    if plate_params is not None and hasattr(plate_params, "as_dict"):
        plate_params = plate_params.as_dict()
    comps = {"source": (source_fmu, dict(source_params or {})),
             "plate": (plate_fmu, dict(plate_params or {}))}
    return cosimulate(comps, plate_connections(rates=rates), stop_time, step_size, outputs=outputs)
