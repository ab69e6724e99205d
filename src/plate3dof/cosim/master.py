"""A co-simulation master on fmpy's FMU API (fmpy.fmi2.FMU2Slave), exact for the plate.

    cosimulate(components, connections, stop_time, step_size, start_time=0.0, outputs=None)

components: {instance: (FMU path, {variable: start value})}; connections: [(src instance,
src variable, dst instance, dst variable)]. Any graph of co-simulation FMUs runs whose every
cycle passes through an output without direct feedthrough (the modelDescription's
ModelStructure): a feedback loop, broken there (the run's log, Cosimulation.messages, says
where). A cycle through direct feedthrough only (an algebraic loop) is refused with its
connections named. Schemes (Cosimulation.run): Jacobi (default), Gauss-Seidel and an
iterative scheme with FMU state rollback; see run(). Components in a feedback loop leave
initialization only after the values around the loop agree, so that each starts in one
consistent equilibrium of the whole (for FMUs whose initial state follows their inputs, such
as the plate and the wheelset with start_on_inputs).

Order: at every communication point t_k, and at t0 during initialization, the connected
outputs are read in an order in which every output comes after the inputs it depends on
directly were set (sources first), so values that pass through a direct feedthrough arrive in
the same instant. Initialization: each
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

Stepping: with native C FMUs only, the steps of every scheme run in compiled code
(plate3dof.cosim.core), which makes the calls this module plans, in its order, with its value
buffers, and stops at a failed call for this module's checks to raise the error; results and
errors are the same bit for bit. run(core="python") takes the Python loop below, the reference.
"""
from __future__ import annotations

import atexit
import ctypes
import logging
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .status import FMULog, status_name
from .teardown import release_pythonfmu_binaries

_LOG = logging.getLogger(__name__)
SCHEMES = ("jacobi", "gauss-seidel", "iterative")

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
def _callbacks(log: FMULog, counts=None):
    """fmi2CallbackFunctions whose logger writes into `log`. fmpy's addLoggerProxy is not used:
    it keeps ONE process-wide logger (the last registered), so with several instances the
    messages of one land in another's log. Without it a message that relies on printf
    arguments arrives unformatted; pythonfmu passes its messages ready-made. `counts` (two
    int64, the instance's): the number of messages and of those logged with status Error or
    worse, kept up to date for the compiled stepping core (plate3dof.cosim.core), which checks
    them around every call as _Instance.call_c checks the log."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    def logger(env, instance, status, category, message) -> None:
        log(env, instance, status, category, message)
        if counts is not None:
            counts[0] = len(log.messages)
            if status >= ERROR:
                counts[1] += 1

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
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


Feedthrough = Mapping[str, Mapping[str, frozenset[str] | set[str]]]
"""{instance: {output: the inputs it depends on directly}} (the modelDescription's ModelStructure)."""


def feedthrough_of(md: Any) -> dict[str, frozenset[str]]:
    """Direct input dependencies of each output from fmpy's model description. FMI 2: an output
    without a `dependencies` attribute depends on every input; an empty one on none."""
    inputs = frozenset(v.name for v in md.modelVariables if v.causality == "input")
    deps = {}
    for u in md.outputs:
        if u.dependencies is None:
            deps[u.variable.name] = inputs
        else:
            deps[u.variable.name] = frozenset(d.name for d in u.dependencies if d.name in inputs)
    return deps


@dataclass(frozen=True)
class LoopPlan:
    """How a connection graph with feedback runs: the order of the connected outputs at a
    communication point (each read after every input it depends on directly was set), the
    feedback loops (sets of instances) and where each is broken (outputs without direct
    feedthrough), and the order in which Gauss-Seidel steps the instances."""

    outputs: list[tuple[str, str]]
    loops: list[list[str]]
    breaks: dict[int, list[str]]
    step_order: list[str]

    def log_lines(self) -> list[str]:
        return [f"feedback loop {' <-> '.join(loop)}: broken at {', '.join(self.breaks[i])} "
                "(outputs without direct feedthrough)" for i, loop in enumerate(self.loops)]


def _sccs(nodes: Sequence[str], succ: Mapping[str, Sequence[str]]) -> list[list[str]]:
    """Strongly connected components (Tarjan), each in the given node order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in succ.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(sorted(comp, key=list(nodes).index))

    for v in nodes:
        if v not in index:
            visit(v)
    return out


def _stable_topological(nodes: Sequence[str], edges: Iterable[tuple[str, str]]) -> list[str]:
    """Kahn's order, ties (and any remaining cycle) in the given node order."""
    nodes = list(nodes)
    pred: dict[str, set[str]] = {n: set() for n in nodes}
    for a, b in edges:
        if a != b:
            pred[b].add(a)
    order: list[str] = []
    left = list(nodes)
    while left:
        ready = [n for n in left if not (pred[n] - set(order))] or left[:1]
        order.append(ready[0])
        left.remove(ready[0])
    return order


def loop_plan(names: Sequence[str], connections: Sequence[Connection], feedthrough: Feedthrough) -> LoopPlan:
    """The exchange order of the connected outputs and the feedback loops of a connection graph.
    A cycle that passes through direct feedthrough only (an algebraic loop) raises ValueError
    naming its connections; a feedback loop is broken at outputs without direct feedthrough."""
    names = list(names)
    fed_by: dict[tuple[str, str], tuple[str, str]] = {(b, vb): (a, va) for a, va, b, vb in connections}
    outs = list(dict.fromkeys((a, va) for a, va, _, _ in connections))
    node = {o: f"{o[0]}.{o[1]}" for o in outs}
    succ: dict[str, list[str]] = {node[o]: [] for o in outs}
    # output (a, va) -> output (b, vo) when va feeds an input of b that vo depends on directly
    for a, va, b, vb in connections:
        for vo, deps in feedthrough.get(b, {}).items():
            if vb in deps and (b, vo) in node:
                succ[node[(a, va)]].append(node[(b, vo)])
    for comp in _sccs([node[o] for o in outs], succ):
        if len(comp) > 1 or comp[0] in succ[comp[0]]:
            chain = _cycle_path(comp, succ)
            links = []
            for x, y in zip(chain, chain[1:]):
                a, _, va = x.partition(".")
                b, _, vo = y.partition(".")
                vb = next(vb for (bb, vb), src in fed_by.items()
                          if bb == b and src == (a, va) and vb in feedthrough[b][vo])
                links.append(f"{x} -> {b}.{vb} (feeds {y} directly)")
            raise ValueError("algebraic loop through direct feedthrough: " + ", ".join(links) +
                             ": no output on it can be read before the inputs it depends on are "
                             "set; break it with an output that has no direct feedthrough")
    by_node = {node[o]: o for o in outs}
    ordered = [by_node[n] for n in _stable_topological(list(succ), [(x, y) for x in succ for y in succ[x]])]
    # feedback loops between instances, broken where an output has no direct feedthrough
    inst_succ: dict[str, list[str]] = {n: [] for n in names}
    for a, _, b, _ in connections:
        if b not in inst_succ[a]:
            inst_succ[a].append(b)
    loops = [c for c in _sccs(names, inst_succ) if len(c) > 1]
    breaks: dict[int, list[str]] = {}
    keep: list[tuple[str, str]] = []
    for a, va, b, _ in connections:
        i = next((i for i, c in enumerate(loops) if a in c and b in c), None)
        if i is None:
            keep.append((a, b))
            continue
        # inputs of a fed from inside its loop: an output depending on none of them breaks it
        inner = {vb for aa, _, bb, vb in connections if bb == a and aa in loops[i]}
        if not feedthrough.get(a, {}).get(va, frozenset()) & inner:
            breaks.setdefault(i, [])
            if f"{a}.{va}" not in breaks[i]:
                breaks[i].append(f"{a}.{va}")
            keep.append((a, b))   # Gauss-Seidel: a steps first, b then uses a's new value
    return LoopPlan(ordered, loops, breaks, _stable_topological(names, keep))


def _cycle_path(comp: Sequence[str], succ: Mapping[str, Sequence[str]]) -> list[str]:
    """One closed path inside a strongly connected component, from its first node."""
    inside = set(comp)
    start = comp[0]
    prev: dict[str, str] = {}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in succ[v]:
            if w == start:
                path = [v]
                while path[-1] != start:
                    path.append(prev[path[-1]])
                return [start] + path[::-1][1:] + [start] if v != start else [start, start]
            if w in inside and w not in prev:
                prev[w] = v
                queue.append(w)
    return [start, start]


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
    counts: Any = field(default_factory=lambda: (ctypes.c_int64 * 2)())   # see _callbacks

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
            return self._planned(put_reals, names, calls)

        def put(values: Sequence[Value], time: float | None = None) -> None:
            for what, fn, vr, n, buf, idx, conv, _ in calls:
                for j, i in enumerate(idx):
                    buf[j] = conv(values[i])
                self.call_c(what, fn, component, vr, n, buf, time=time)
        return self._planned(put, names, calls)

    def _planned(self, fn, names: Sequence[str], calls):
        """A getter or setter carrying its plan (the compiled core makes the same calls)."""
        fn.inst, fn.names, fn.calls = self, list(names), calls
        return fn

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
                return self._planned(get_reals, names, calls)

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
        return self._planned(get, names, calls)


def _index(idx: list[int]) -> list[int] | slice:
    """A slice for contiguous columns (a plain numpy row assignment), else the list."""
    return slice(idx[0], idx[-1] + 1) if idx == list(range(idx[0], idx[0] + len(idx))) else idx


class _Iteration:
    """The iterative scheme's step: passes from the saved FMU states until the connected values
    at t_k + dt agree between two passes (see Cosimulation.run)."""

    def __init__(self, sim: "Cosimulation", transfers, rates: Mapping[str, str], tolerance: float,
                 max_iterations: int, abs_tolerance: float = 0.0):
        self.sim, self.transfers = sim, transfers
        self.abs_tolerance = abs_tolerance
        self.tolerance, self.max_iterations = tolerance, max_iterations
        conns = sim.connections
        for inst in sim.instances.values():
            if not getattr(inst.md.coSimulation, "canGetAndSetFMUstate", False):
                raise ValueError(f"scheme 'iterative' needs FMU state rollback: instance "
                                 f"{inst.name!r} ({inst.path.name}) cannot get and set its FMU state")
        by_src: dict[str, list[str]] = {}
        for a, va, _, _ in conns:
            if va not in by_src.setdefault(a, []):
                by_src[a].append(va)
        self.reads = [(sim.instances[a].getter(vs), [[i for i, c in enumerate(conns) if c[:2] == (a, v)]
                                                     for v in vs]) for a, vs in by_src.items()]
        into = {(b, vb): i for i, (_, _, b, vb) in enumerate(conns)}
        self.pairs: list[tuple[int, int]] = []   # (connection into the value, into its rate)
        for key, rate in rates.items():
            for what, name in (("key", key), ("value", rate)):
                if tuple(str(name).partition(".")[::2]) not in into:
                    raise ValueError(f"rates: the {what} {name!r} must be a connected input "
                                     "('instance.variable')")
            self.pairs.append((into[tuple(str(key).partition(".")[::2])],
                               into[tuple(str(rate).partition(".")[::2])]))
        # only the connections inside a feedback loop are iterated: the others carry values
        # known at t_k (a source's h and dh), which stay as they are
        loop_of = {n: i for i, loop in enumerate(sim.plan.loops) for n in loop}
        self.looped = np.array([a in loop_of and loop_of.get(b) == loop_of[a] for a, _, b, _ in conns])
        self.pairs = [(i, j) for i, j in self.pairs if self.looped[i]]
        self.sets = []
        for b in dict.fromkeys(c[2] for c in conns):
            names = [vb for (_, _, bb, vb) in conns if bb == b]
            self.sets.append((sim.instances[b].setter(names), [into[(b, vb)] for vb in names]))
        # the convergence scale: the running peak of all connections of one unit (an input
        # that stays near 0 is measured against its kind's peak, not against its own)
        units = [getattr(sim.instances[a].var(va), "unit", None) or f"#{i}"
                 for i, (a, va, _, _) in enumerate(conns)]
        self.groups = [np.array([u == w for w in units]) for u in dict.fromkeys(units)]
        self.scale = np.zeros(len(conns))

    def values(self, t: float) -> np.ndarray:
        """The value on every connection now."""
        y = np.empty(len(self.sim.connections))
        for get, idx in self.reads:
            for value, conns in zip(get(t), idx):
                y[conns] = value
        return y

    def _peak(self, y: np.ndarray) -> None:
        for g in self.groups:
            self.scale[g] = max(float(np.max(self.scale[g])), float(np.max(np.abs(y[g]))))

    def step(self, do_steps, feeds, k: int, t: float, dt: float) -> int:
        insts = [inst for inst, _, _ in do_steps]
        u0 = self.values(t)
        self._peak(u0)
        saved = [inst.call("fmi2GetFMUstate", inst.fmu.getFMUstate, time=t) for inst in insts]
        try:
            y = self.pass_(do_steps, feeds, k, t, dt, None)   # the first pass: Jacobi
            passes = 1
            while True:
                self._peak(y)
                for inst, st in zip(insts, saved):
                    inst.call("fmi2SetFMUstate", inst.fmu.setFMUstate, st, time=t)
                u = np.where(self.looped, 0.5 * (u0 + y), u0)   # the mean over the step
                for i, j in self.pairs:       # a value with its rate: start value, secant rate
                    u[i] = u0[i]
                    u[j] = (y[i] - u0[i]) / dt
                y_new = self.pass_(do_steps, feeds, k, t, dt, u)
                passes += 1
                change = np.where(self.looped, np.abs(y_new - y), 0.0)
                bound = np.maximum(self.tolerance * self.scale, self.abs_tolerance)
                y = y_new
                if np.all(change <= bound):
                    return passes
                if passes >= self.max_iterations:
                    raise self.no_convergence([i.name for i in insts], passes, change, bound, t)
        finally:
            for inst, st in zip(insts, saved):
                inst.call("fmi2FreeFMUstate", inst.fmu.freeFMUstate, st, time=t)

    def no_convergence(self, names: Sequence[str], passes: int, change: np.ndarray,
                       bound: np.ndarray, t: float) -> CosimError:
        """The error of a step that did not converge (also the compiled core's)."""
        j = int(np.argmax(change - bound))
        a, va, b, vb = self.sim.connections[j]
        return CosimError(", ".join(names), "-", "iterative step", None, t,
                          [f"no convergence in {passes} passes: {a}.{va} -> {b}.{vb} "
                           f"still changed by {change[j]:.3g} (tolerance {bound[j]:.3g} = "
                           f"tolerance x the peak of its unit); use a smaller step or more iterations"])

    def pass_(self, do_steps, feeds, k: int, t: float, dt: float, u) -> np.ndarray:
        """One pass: the inputs u over the step (if given), every doStep from t, the exchange at
        t + dt in the plan's order; returns the values on the connections at t + dt."""
        if u is not None:
            for put, idx in self.sets:
                put(list(u[idx]), t)
            for put, rows_of in feeds.values():
                put(rows_of[k], t)
        for inst, do_step, component in do_steps:
            inst.call_c("fmi2DoStep", do_step, component, t, dt, 1, time=t)
        for put, rows_of in feeds.values():
            put(rows_of[k + 1], t + dt)
        self.sim._transfer(self.transfers, t + dt)
        return self.values(t + dt)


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
                inst.call("fmi2Instantiate", inst.fmu.instantiate, False,
                          _callbacks(inst.log, inst.counts), True)
                inst.instantiated = True
            self.connections = [tuple(c) for c in connections]
            self._check_connections()
            self.feedthrough = {n: feedthrough_of(i.md) for n, i in self.instances.items()}
            self.plan = loop_plan(list(self.instances), self.connections, self.feedthrough)
            # without feedback the order is the dependency order of before (same columns)
            self.order = (self.plan.step_order if self.plan.loops
                          else dependency_order(self.instances, self.connections))
            self.messages: list[str] = list(self.plan.log_lines())
            self.rate_pairs = self._detected_rates()
            if self.rate_pairs:
                self.messages.append("rates (Gauss-Seidel and iterative: a value with its secant "
                                     "rate over the step): " + ", ".join(
                                         f"{r} of {v}" for v, r in self.rate_pairs.items()))
            for line in self.messages:
                _LOG.info(line)
            self.iterations = np.zeros(0, dtype=int)
            self.core: str | None = None   # the stepping of the last run: "c" or "python"
        except BaseException:
            self.close()
            raise

    def _detected_rates(self) -> dict[str, str]:
        """{'instance.X': 'instance.dX'} for the inputs inside a feedback loop that come with
        their rate: X and dX both connected from the loop, dX's unit X's unit per second (the
        plate's h_j, dh_j; the wheelset's w, dw). Such an input is a first-order hold
        X + dX (t - t_k) over the step, which Gauss-Seidel and the iterative scheme feed as the
        value at t_k with the secant rate to the value at t_k + dt."""
        loop_of = {n: i for i, loop in enumerate(self.plan.loops) for n in loop}
        looped = {(b, vb) for a, _, b, vb in self.connections
                  if a in loop_of and loop_of.get(b) == loop_of[a]}
        pairs = {}
        for b, vb in sorted(looped, key=lambda x: self.connections.index(
                next(c for c in self.connections if c[2:] == x))):
            rate = (b, "d" + vb)
            if rate in looped:
                u, du = (getattr(self.instances[b].var(n), "unit", None) for n in (vb, rate[1]))
                if u and du == f"{u}/s":
                    pairs[f"{b}.{vb}"] = f"{b}.{rate[1]}"
        return pairs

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
        """The connected outputs in the loop plan's order (each read after the inputs it
        depends on directly were set), grouped into runs of one instance: a getter of those
        outputs and where they go; the recorded columns and their getters."""
        runs: list[tuple[str, list[str]]] = []
        for name, var in self.plan.outputs:
            if runs and runs[-1][0] == name:
                runs[-1][1].append(var)
            else:
                runs.append((name, [var]))
        transfers = [self._transfer_of(name, srcs, None) for name, srcs in runs]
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

    def _transfer_of(self, name: str, srcs: Sequence[str], dst: str | None):
        """(name, getter of srcs, [(setter, indices)]) for the connections from those outputs
        (to instance dst only, if given)."""
        srcs = list(srcs)
        get = self.instances[name].getter(srcs)
        dests: dict[str, list[tuple[str, int]]] = {}
        for a, va, b, vb in self.connections:
            if a == name and va in srcs and (dst is None or b == dst):
                dests.setdefault(b, []).append((vb, srcs.index(va)))
        puts = [(self.instances[b].setter([vb for vb, _ in pairs]), [i for _, i in pairs])
                for b, pairs in dests.items()]
        return name, get, puts

    def _transfer(self, transfers, time: float) -> None:
        for _, get, puts in transfers:
            values = get(time)
            for put, idx in puts:
                put([values[i] for i in idx], time)

    # --- running ----------------------------------------------------------------------------
    def run(self, stop_time: float, step_size: float, start_time: float = 0.0,
            start_values: Mapping[str, Mapping[str, Value]] | None = None,
            outputs: Sequence[str] | None = None,
            inputs: Mapping[str, Sequence[float]] | None = None, scheme: str = "jacobi",
            tolerance: float = 1e-9, max_iterations: int = 20,
            rates: Mapping[str, str] | None = None, abs_tolerance: float = 1e-12,
            exchange: str = "ordered", core: str = "auto") -> np.ndarray:
        """One run from start_time to stop_time. start_values ({instance: {var: value}})
        override the components' own start values for this run. inputs ({'instance.input':
        values}) feed unconnected inputs from arrays, one value per communication point (t0
        included, as time_points gives them), set at each point before the outputs are passed
        on, like a connected input.

        scheme: "jacobi" (every component steps from t_k with its inputs of t_k), "gauss-seidel"
        (components step one after another in self.plan.step_order, each with the newest
        outputs of the members of its feedback loop already stepped: the owner of the outputs
        without direct feedthrough steps first; an input that comes with its rate keeps its
        value of t_k and gets the secant rate to the new value, a held input gets the new
        value, inputs from outside the loop keep their values of t_k), or "iterative" (each
        step repeated from the saved FMU states until the values on the connections inside
        feedback loops at t_k + dt change by at most tolerance times the running peak of their
        unit (or abs_tolerance, in SI units: the rounding floor near rest), at most
        max_iterations passes, else CosimError; over the step an input that comes with its
        rate gets its value at t_k and the secant rate to its value at t_k + dt (a first-order
        hold through both ends), any other loop input the mean of its two end values).
        self.iterations holds the passes per step. rates ({'instance.h1': 'instance.dh1'}): the
        inputs that come with their rate; None: self.rate_pairs, detected from the connections
        (X and dX both fed inside a loop, dX in X's unit per second; listed in self.messages).

        exchange: "ordered" (each output read after the inputs it depends on directly were set)
        or "generic" (Jacobi only: every connected output read right after doStep, then every
        input set, as libcosim and most SSP runners do: outputs with direct feedthrough then
        carry the previous step's inputs; offered to reproduce such masters).

        core: "auto" (the compiled stepping core, plate3dof.cosim.core, when every FMU is one
        of the project's native C FMUs and the core could be compiled; else Python), "python"
        (this module's loop, the reference) or "c" (the compiled core, else ValueError). Both
        give bit-identical results and the same errors; self.core says which ran."""
        if core not in ("auto", "python", "c"):
            raise ValueError(f"core = {core!r} must be 'auto', 'python' or 'c'")
        if exchange not in ("ordered", "generic"):
            raise ValueError(f"exchange = {exchange!r} must be 'ordered' or 'generic'")
        if exchange == "generic" and scheme != "jacobi":
            raise ValueError(f"exchange = 'generic' is a Jacobi master's order (scheme = {scheme!r})")
        if scheme not in SCHEMES:
            raise ValueError(f"scheme = {scheme!r} must be one of {', '.join(SCHEMES)}")
        if not (isinstance(max_iterations, int) and max_iterations >= 2):
            raise ValueError(f"max_iterations = {max_iterations!r} must be an integer >= 2")
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance = {tolerance!r} must be finite and > 0")
        if not (math.isfinite(abs_tolerance) and abs_tolerance >= 0):
            raise ValueError(f"abs_tolerance = {abs_tolerance!r} must be finite and >= 0")
        unknown = set(start_values or {}) - set(self.instances)
        if unknown:
            raise ValueError(f"start_values for unknown instance(s) {sorted(unknown)}")
        lib = self._core_library(core)   # before any FMU is touched (core = 'c' may refuse)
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
        # leave initialization in order, each component right after its inputs were set; the
        # members of a feedback loop stay in initialization mode until the values around the
        # loop agree (every component then starts in one consistent equilibrium)
        looped = {n for loop in self.plan.loops for n in loop}
        for name in self.order:
            inst = self.instances[name]
            if name in feeds:
                feeds[name][0](feeds[name][1][0], t0)
            if name in looped:
                continue
            inst.call("fmi2ExitInitializationMode", inst.fmu.exitInitializationMode, time=t0)
            self._transfer([tr for tr in transfers if tr[0] == name], t0)
        if looped:
            self._initial_loop(transfers, looped, t0, tolerance, max_iterations)
            for name in self.order:
                if name in looped:
                    inst = self.instances[name]
                    inst.call("fmi2ExitInitializationMode", inst.fmu.exitInitializationMode, time=t0)
            self._transfer(transfers, t0)
        rows = np.empty((len(times), len(columns)))
        self._record(rows, 0, recorders, t0)
        steps = np.full(len(times) - 1, float(step_size))
        if not math.isclose(times[-1] - times[-2], step_size, rel_tol=1e-9):
            steps[-1] = times[-1] - times[-2]     # the last, shorter step onto stop_time
        by_name = {n: (self.instances[n], self.instances[n].fmu.dll.fmi2DoStep,
                       self.instances[n].fmu.component) for n in self.order}
        do_steps = [by_name[n] for n in self.order]
        self.iterations = np.ones(len(steps), dtype=int)
        rates = self.rate_pairs if rates is None else dict(rates)
        gs_all = it = None
        if scheme == "gauss-seidel":
            gs = self._gauss_seidel_plan(rates)
            gs_all = [entry for name in self.order for entry in gs[name]]
            gs = {name: [(gs_all.index(e), e[1], e[2], e[3]) for e in gs[name]]
                  for name in self.order}
        if scheme == "iterative":
            it = _Iteration(self, transfers, rates, tolerance, max_iterations, abs_tolerance)
        self.core = "c" if lib is not None else "python"
        if lib is not None:   # the same steps in compiled code (plate3dof.cosim.core)
            from .core import CoreRun

            self.iterations = CoreRun(lib, self, scheme, times, steps, rows, transfers,
                                      recorders, feeds, exchange, gs if scheme == "gauss-seidel"
                                      else None, gs_all, it).step()
            steps = steps[:0]   # nothing left for the Python loop
        for k, dt in enumerate(steps):
            t = float(times[k])
            t_next = float(times[k + 1])
            if scheme == "jacobi":
                for inst, do_step, component in do_steps:
                    inst.call_c("fmi2DoStep", do_step, component, t, float(dt), 1, time=t)
            elif scheme == "gauss-seidel":
                start = [get(t) for _, get, _, _ in gs_all]   # the loop's values at t_k
                for name in self.order:
                    for i, _, plain, ramps in gs[name]:
                        y0, y1 = start[i], gs_all[i][1](t_next)
                        if plain:
                            plain[0]([y1[j] for j in plain[1]], t)
                        if ramps:
                            ramps[0]([(y1[j] - y0[j]) / dt for j in ramps[1]], t)
                    inst, do_step, component = by_name[name]
                    inst.call_c("fmi2DoStep", do_step, component, t, float(dt), 1, time=t)
            else:
                self.iterations[k] = it.step(do_steps, feeds, k, t, float(dt))
                self._record(rows, k + 1, recorders, t_next)
                continue
            for put, rows_of in feeds.values():
                put(rows_of[k + 1], t_next)
            if exchange == "generic":   # read everything first, then set everything
                read = [(get(t_next), puts) for _, get, puts in transfers]
                for values, puts in read:
                    for put, idx in puts:
                        put([values[i] for i in idx], t_next)
            else:
                self._transfer(transfers, t_next)
            self._record(rows, k + 1, recorders, t_next)
        if scheme == "iterative" and len(self.iterations):
            line = (f"iterative scheme: {int(self.iterations.sum())} passes over "
                    f"{len(self.iterations)} "
                    f"steps (mean {self.iterations.mean():.2f}, max {int(self.iterations.max())})")
            self.messages.append(line)
            _LOG.info(line)
        out = np.empty(len(times), dtype=[("time", float)] + [(c, float) for c in columns])
        out["time"] = times
        for i, c in enumerate(columns):
            out[c] = rows[:, i]
        return out

    def _core_library(self, core: str):
        """The compiled core's library for this system when it is to run, else None."""
        if core == "python":
            return None
        from . import core as _core

        foreign = [f"{n} ({i.path.name})" for n, i in self.instances.items() if not _core.is_native(i)]
        if foreign:
            if core == "c":
                raise ValueError("core = 'c' needs the project's native C FMUs only; not native: "
                                 + ", ".join(foreign))
            return None
        lib = _core.library()
        if lib is None and core == "c":
            raise ValueError("core = 'c': the compiled stepping core is not available (the log "
                             "says why)")
        return lib

    def _gauss_seidel_plan(self, rates: Mapping[str, str]):
        """Per instance: [(source, getter, plain, ramps)] for the connections into it from the
        members of its feedback loop that step before it. Inputs are the values at the start
        of the step they are set for (FMI): an input with its rate (`rates`) keeps its value of
        t_k and gets the secant rate to the source's new value, (y(t_k + dt) - y(t_k)) / dt, so
        its first-order hold ends where the source now is; a held input without a rate gets the
        new value (plain: (setter, indices), ramps: (setter of the rates, indices)). Inputs
        from outside the loop (a track source) keep their values of t_k, as in Jacobi: the
        sources' outputs after doStep are already those of t_k + dt."""
        loop_of = {n: i for i, loop in enumerate(self.plan.loops) for n in loop}
        pairs = {tuple(k.partition(".")[::2]): tuple(v.partition(".")[::2]) for k, v in rates.items()}
        for key, rate in rates.items():
            for what, end in (("key", key), ("value", rate)):
                if tuple(str(end).partition(".")[::2]) not in {c[2:] for c in self.connections}:
                    raise ValueError(f"rates: the {what} {end!r} must be a connected input "
                                     "('instance.variable')")
        done: list[str] = []
        plan = {}
        for name in self.order:
            plan[name] = []
            for src in done:
                if src not in loop_of or loop_of.get(name) != loop_of[src]:
                    continue
                conns = [(va, vb) for a, va, b, vb in self.connections if a == src and b == name]
                if not conns:
                    continue
                srcs = list(dict.fromkeys(va for va, _ in conns))
                fed = {vb: srcs.index(va) for va, vb in conns}
                rated = {pairs[(name, vb)][1]: fed[vb] for vb in fed if (name, vb) in pairs}
                plain = [vb for vb in fed if (name, vb) not in pairs and vb not in rated]
                inst = self.instances[name]
                plan[name].append((src, self.instances[src].getter(srcs),
                                   plain and (inst.setter(plain), [fed[vb] for vb in plain]),
                                   rated and (inst.setter(list(rated)), list(rated.values()))))
            done.append(name)
        return plan

    def _initial_loop(self, transfers, looped: set[str], t0: float, tolerance: float,
                      max_iterations: int) -> None:
        """Exchange the values around the feedback loops (all still in initialization mode)
        until they agree: each component's initial outputs follow from its inputs."""
        mine = [tr for tr in transfers if tr[0] in looped]
        last = None
        for _ in range(max(max_iterations, 100)):
            values = []
            for _, get, puts in mine:
                v = get(t0)
                values.extend(v)
                for put, idx in puts:
                    put([v[i] for i in idx], t0)
            values = np.asarray(values, dtype=float)
            if last is not None and np.all(np.abs(values - last) <= tolerance * (1.0 + np.abs(values))):
                return
            last = values
        raise CosimError(", ".join(sorted(looped)), "-", "initialization", None, t0,
                         [f"the values around the feedback loop did not agree after "
                          f"{max(max_iterations, 100)} exchanges"])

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
