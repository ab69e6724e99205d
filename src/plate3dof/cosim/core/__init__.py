"""The compiled stepping core of the co-simulation master (plate3dof.cosim.master).

When every FMU of a system is one of the project's native C FMUs, Cosimulation.run (core
"auto", the default) steps in compiled code: this module writes the master's own plan of a
run (the getters and setters it made, the Gauss-Seidel plan, the iterative scheme's reads,
sets and rate pairs) as a table of operations over value-reference arrays and value buffers
made once, and stepping.c (beside this file) executes the steps, calling the FMUs' C
functions directly (the function pointers of the binaries fmpy loaded) and recording into
the preallocated result rows. The same FMI calls in the same order with the same arguments
and the scheme's arithmetic as the Python master writes it: the results are bit-identical
(tests/test_master_core.py). Python keeps the set-up, the initialization, the results and
the error paths: on a failed call the core stops and the master raises its own CosimError
from the same checks (status, a Warning where not allowed, an error the FMU logged).

stepping.c is compiled once per source and compiler with the project's toolchain
(plate3dof.fmu_build.toolchain.compile_binary: the ziglang package, else the system cc for
the host) into build/core/ of the checkout (the user's cache folder for an installed package,
plate3dof.paths.build_dir). Without a compiler the Python master runs, and says so once in
the log. pythonfmu FMUs always run in the Python master: their calls enter the interpreter.
"""
from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import shutil
import tempfile
import threading
from pathlib import Path
from typing import Any, Sequence

import numpy as np

_LOG = logging.getLogger(__name__)
SOURCE = Path(__file__).resolve().parent / "stepping.c"

# operation codes and table layout: stepping.c has the same (p3_layout checks the widths)
GET_REAL, GET_INT, SET_REAL, SET_INT, SET_BOOL, DO_STEP = 1, 2, 3, 4, 5, 6
GET_STATE, SET_STATE, FREE_STATE, COPY, RAMP, FEED, RECORD = 7, 8, 9, 10, 11, 12, 13
OP_FIELDS = ("code", "inst", "when", "n", "fn", "vr", "buf", "a", "b", "c", "warn_stop", "row")
HDR = ("scheme", "nsteps", "ncols", "ninst", "max_iter", "nconn", "ngroups", "npairs",
       "u0", "y", "yn", "u", "change", "bound", "scale", "looped", "group", "pairs")
PHASES = ("pre", "step", "post", "record", "values", "save", "restore", "setu", "pass", "free")
E_OP, E_STATUS, E_START, E_STEP, E_PASSES = range(5)
RUN_OK, RUN_CALL_FAILED, RUN_NO_CONVERGENCE = 0, 1, 2
WARNING = 1   # fmi2Warning
#: the time an operation's errors name: t_k, t_{k+1} (times[k + 1]) or t_k + dt (the
#: iterative scheme's pass computes it so)
AT_T, AT_NEXT, AT_T_DT = 0, 1, 2
_CALL_CODE = {"fmi2GetReal": GET_REAL, "fmi2GetInteger": GET_INT, "fmi2GetBoolean": GET_INT,
              "fmi2SetReal": SET_REAL, "fmi2SetInteger": SET_INT, "fmi2SetBoolean": SET_BOOL}

_lock = threading.Lock()
_library: list = []        # [CDLL or None] once tried
NATIVE_TOOL = "plate3dof"  # the generationTool of the project's native FMUs


def _addr(fn) -> int:
    return ctypes.cast(fn, ctypes.c_void_p).value


def library_path() -> Path:
    """Where the compiled core of this source and compiler lives (it may not exist yet)."""
    from ...paths import build_dir
    from ...fmu_build.toolchain import LIBRARY_FLAGS, TARGETS, host_platform, runtime_compiler

    host = host_platform()
    key = hashlib.sha256(SOURCE.read_bytes())
    key.update(repr((host, runtime_compiler(host), LIBRARY_FLAGS)).encode())
    return build_dir() / "core" / key.hexdigest()[:16] / f"p3stepping{TARGETS[host].ext}"


def _compile(path: Path) -> None:
    from ...fmu_build.toolchain import compile_binary, host_platform

    path.parent.mkdir(parents=True, exist_ok=True)
    # built in a folder of its own beside the target and moved in at once: two processes
    # (a sweep's workers) compiling together each finish with a whole file
    with tempfile.TemporaryDirectory(prefix=".build-", dir=path.parent) as tmp:
        shutil.copyfile(SOURCE, Path(tmp) / SOURCE.name)
        out = Path(tmp) / path.name
        compile_binary(host_platform(), Path(tmp), [SOURCE.name], out)
        os.replace(out, path)


def library():
    """The loaded core (compiled first if needed), or None when it cannot be built (logged
    once per process)."""
    with _lock:
        if not _library:
            lib = None
            try:
                path = library_path()
                if not path.is_file():
                    _compile(path)
                lib = ctypes.CDLL(str(path))
                lib.p3_run.restype = ctypes.c_int64
                lib.p3_run.argtypes = [ctypes.c_void_p] * 12
                lib.p3_layout.restype = ctypes.c_int64
                lib.p3_layout.argtypes = [ctypes.c_int64]
                widths = [lib.p3_layout(i) for i in range(3)]
                if widths != [len(OP_FIELDS), len(HDR), len(PHASES)]:
                    raise RuntimeError(f"{path}: table layout {widths} is not this module's")
            except Exception as e:   # no compiler, a failed compile: the Python master runs
                _LOG.warning("plate3dof.cosim.core: the compiled stepping core is not available "
                             "(%s); the co-simulation master steps in Python", e)
                lib = None
            _library.append(lib)
        return _library[0]


def is_native(inst) -> bool:
    """One of the project's C FMUs (not pythonfmu, whose calls enter the interpreter)."""
    return (getattr(inst.md, "generationTool", None) == NATIVE_TOOL
            and not hasattr(inst.fmu.dll, "finalizePythonInterpreter"))


class _Tables:
    """The operation table of one run, and everything its pointers point into (kept alive)."""

    def __init__(self, sim):
        self.sim = sim
        self.index = {name: i for i, name in enumerate(sim.instances)}
        self.phases: dict[str, list[list[int]]] = {p: [] for p in PHASES}
        # per op: (phase, instance, call, time, state call), for the error messages
        self.meta: dict[str, list[tuple[str, str, str, int, bool]]] = {p: [] for p in PHASES}
        self.keep: list[Any] = []
        self.nreg = 0

    def regs(self, n: int) -> list[int]:
        out = list(range(self.nreg, self.nreg + n))
        self.nreg += n
        return out

    def _ints(self, values: Sequence[int]) -> int:
        arr = np.ascontiguousarray(values, dtype=np.int64)
        self.keep.append(arr)
        return arr.ctypes.data

    def op(self, phase: str, code: int, inst: str | None = None, when: int = AT_T, n: int = 0,
           fn=None, vr=None, buf=None, a=(), b=(), c=(), call: str = "", state: bool = False,
           row: int = 0, buf_addr: int | None = None) -> None:
        i = self.index[inst] if inst is not None else 0
        warn = bool(inst is not None and not state and not self.sim.instances[inst].allow_warnings)
        self.phases[phase].append([
            code, i, when, n, _addr(fn) if fn is not None else 0,
            ctypes.addressof(vr) if vr is not None else 0,
            buf_addr if buf_addr is not None else (ctypes.addressof(buf) if buf is not None else 0),
            self._ints(a) if len(a) else 0, self._ints(b) if len(b) else 0,
            self._ints(c) if len(c) else 0, int(warn), row])
        self.meta[phase].append((phase, inst or "", call, when, state))

    # the master's getters and setters (Instance.getter / setter) carry their call plans
    def get(self, phase: str, getter, dest: Sequence[int], when: int) -> None:
        inst = getter.inst
        for what, fn, vr, n, buf, idx, _, _ in getter.calls:
            self.op(phase, _CALL_CODE[what], inst.name, when, n, fn, vr, buf,
                    a=[dest[i] for i in idx], call=what)

    def put(self, phase: str, setter, src: Sequence[int], when: int) -> None:
        inst = setter.inst
        for what, fn, vr, n, buf, idx, _, _ in setter.calls:
            self.op(phase, _CALL_CODE[what], inst.name, when, n, fn, vr, buf,
                    a=[src[i] for i in idx], call=what)

    def transfers(self, phase: str, transfers, when: int, generic: bool = False) -> None:
        later = []
        for _, get, puts in transfers:
            r = self.regs(len(get.names))
            self.get(phase, get, r, when)
            for put, idx in puts:
                if generic:   # every output read first, then every input set
                    later.append((put, [r[i] for i in idx]))
                else:
                    self.put(phase, put, [r[i] for i in idx], when)
        for put, src in later:
            self.put(phase, put, src, when)

    def feeds(self, phase: str, feeds, row: int, when: int) -> None:
        for name, (put, rows_of) in feeds.items():
            m = np.ascontiguousarray(np.array(rows_of, dtype=float))
            self.keep.append(m)
            r = self.regs(m.shape[1])
            self.op(phase, FEED, name, when, m.shape[1], a=r, row=row, buf_addr=m.ctypes.data)
            self.put(phase, put, r, when)

    def do_steps(self, phase: str, names: Sequence[str]) -> None:
        for name in names:
            self.op(phase, DO_STEP, name, AT_T, 0, self.sim.instances[name].fmu.dll.fmi2DoStep,
                    call="fmi2DoStep")

    def record(self, recorders, ncols: int) -> None:
        for get, cols in recorders:
            r = self.regs(len(get.names))
            self.get("record", get, r, AT_NEXT)
            columns = list(range(ncols)[cols]) if isinstance(cols, slice) else list(cols)
            self.op("record", RECORD, None, AT_NEXT, len(r), a=columns, b=r)

    def table(self) -> tuple[np.ndarray, np.ndarray, list]:
        """(operations, the phases' bounds in them, the operations' meta), phase by phase."""
        ops = [row for p in PHASES for row in self.phases[p]]
        meta = [m for p in PHASES for m in self.meta[p]]
        bounds = np.cumsum([0] + [len(self.phases[p]) for p in PHASES])
        return (np.array(ops, dtype=np.int64).reshape(-1, len(OP_FIELDS)),
                bounds.astype(np.int64), meta)


class CoreRun:
    """One run's stepping in the compiled core; `step()` fills rows[1:] and the iterations,
    or raises the master's error."""

    def __init__(self, lib, sim, scheme: str, times: np.ndarray, steps: np.ndarray,
                 rows: np.ndarray, transfers, recorders, feeds, exchange: str = "ordered",
                 gs=None, gs_all=None, it=None):
        self.lib, self.sim, self.scheme = lib, sim, scheme
        self.times = np.ascontiguousarray(times, dtype=float)
        self.steps = np.ascontiguousarray(steps, dtype=float)
        if rows.dtype != np.float64 or not rows.flags.c_contiguous:   # written in place by C
            raise ValueError("the result rows must be one C-contiguous float64 array")
        self.rows = rows
        self.it = it
        T = self.t = _Tables(sim)
        names = list(sim.order)
        hdr = dict.fromkeys(HDR, 0)
        if scheme == "iterative":
            conns = sim.connections
            nc = len(conns)
            regions = {k: T.regs(nc) for k in ("u0", "y", "yn", "u", "change", "bound", "scale")}
            for k, r in regions.items():
                hdr[k] = r[0] if nc else 0

            def values(phase: str, dest: str, when: int) -> None:
                for get, idx in it.reads:      # each value to every connection it feeds
                    r = T.regs(len(get.names))
                    T.get(phase, get, r, when)
                    a = [regions[dest][c] for j, cs in enumerate(idx) for c in cs]
                    b = [r[j] for j, cs in enumerate(idx) for _ in cs]
                    T.op(phase, COPY, None, when, len(a), a=a, b=b)

            values("values", "u0", AT_T)
            self.slots = (ctypes.c_void_p * len(names))()
            slot = ctypes.sizeof(ctypes.c_void_p)
            base = ctypes.addressof(self.slots)
            for i, name in enumerate(names):
                dll = sim.instances[name].fmu.dll
                for phase, code, fn, what in (
                        ("save", GET_STATE, dll.fmi2GetFMUstate, "fmi2GetFMUstate"),
                        ("restore", SET_STATE, dll.fmi2SetFMUstate, "fmi2SetFMUstate"),
                        ("free", FREE_STATE, dll.fmi2FreeFMUstate, "fmi2FreeFMUstate")):
                    T.op(phase, code, name, AT_T, 0, fn, call=what, state=True,
                         buf_addr=base + i * slot)
            for put, idx in it.sets:
                T.put("setu", put, [regions["u"][c] for c in idx], AT_T)
            T.feeds("setu", feeds, 0, AT_T)
            T.do_steps("pass", names)
            T.feeds("pass", feeds, 1, AT_T_DT)
            T.transfers("pass", transfers, AT_T_DT)
            values("pass", "yn", AT_T_DT)
            # the unit groups of the convergence scale (_Iteration.groups), one id per connection
            group = [next(n for n, g in enumerate(it.groups) if g[i]) for i in range(nc)]
            hdr.update(scheme=1, max_iter=it.max_iterations, nconn=nc, ngroups=len(it.groups),
                       npairs=len(it.pairs), looped=T._ints([int(x) for x in it.looped] or [0]),
                       group=T._ints(group or [0]),
                       pairs=T._ints([x for p in it.pairs for x in p] or [0]))
            self.par = np.array([it.tolerance, it.abs_tolerance])
        else:
            if scheme == "gauss-seidel":
                start = [T.regs(len(e[1].names)) for e in gs_all]
                for (_, get, _, _), r in zip(gs_all, start):   # the loop's values at t_k
                    T.get("pre", get, r, AT_T)
                for name in names:
                    for i, _, plain, ramps in gs[name]:
                        get = gs_all[i][1]
                        y1 = T.regs(len(get.names))
                        T.get("step", get, y1, AT_NEXT)
                        if plain:
                            T.put("step", plain[0], [y1[j] for j in plain[1]], AT_T)
                        if ramps:
                            rr = T.regs(len(ramps[1]))
                            T.op("step", RAMP, None, AT_T, len(rr), a=rr,
                                 b=[y1[j] for j in ramps[1]], c=[start[i][j] for j in ramps[1]])
                            T.put("step", ramps[0], rr, AT_T)
                    T.do_steps("step", [name])
            else:
                T.do_steps("step", names)
            T.feeds("post", feeds, 1, AT_NEXT)
            T.transfers("post", transfers, AT_NEXT, generic=exchange == "generic")
            self.par = np.zeros(2)
        T.record(recorders, rows.shape[1])
        hdr.update(nsteps=len(self.steps), ncols=rows.shape[1], ninst=len(names))
        self.hdr = np.array([hdr[k] for k in HDR], dtype=np.int64)
        self.ops, self.bounds, self.meta = T.table()
        self.reg = np.zeros(max(T.nreg, 1))
        self.iterations = np.ones(len(self.steps), dtype=np.int64)
        self.err = np.zeros(8, dtype=np.int64)
        insts = list(sim.instances.values())
        self.counts = (ctypes.c_void_p * len(insts))(*[ctypes.addressof(i.counts) for i in insts])
        self.comp = np.array([i.fmu.component or 0 for i in insts], dtype=np.int64)

    def step(self) -> np.ndarray:
        """Run every step; returns the passes per step (1 for the fixed-step schemes)."""
        for inst in self.sim.instances.values():   # the log's count as the core reads it
            inst.counts[0] = len(inst.log.messages)
        if not len(self.steps):
            return self.iterations
        rc = self.lib.p3_run(self.ops.ctypes.data, self.bounds.ctypes.data, self.hdr.ctypes.data,
                             self.par.ctypes.data, self.times.ctypes.data, self.steps.ctypes.data,
                             self.reg.ctypes.data, self.rows.ctypes.data,
                             self.iterations.ctypes.data, ctypes.addressof(self.counts),
                             self.comp.ctypes.data, self.err.ctypes.data)
        if rc != RUN_OK:
            self._raise(int(rc))
        return self.iterations

    def _time(self, k: int, when: int) -> float:
        t = float(self.times[k])
        if when == AT_NEXT:
            return float(self.times[k + 1])
        if when == AT_T_DT:
            return t + float(self.steps[k])
        return t

    def _raise(self, rc: int) -> None:
        """The master's own error for what stopped the core: the same checks on the same
        call (master._Instance), the same message; the iterative scheme's saved states freed
        as its `finally` frees them."""
        from fmpy.fmi1 import FMICallException

        err = self.err
        k = int(err[E_STEP])
        t = float(self.times[k])
        phase = None
        try:
            if rc == RUN_NO_CONVERGENCE:   # the master's own message, from the core's arrays
                phase, n = "pass", len(self.sim.connections)
                c, b = self.hdr[HDR.index("change")], self.hdr[HDR.index("bound")]
                raise self.it.no_convergence(list(self.sim.order), int(err[E_PASSES]),
                                             self.reg[c:c + n], self.reg[b:b + n], t)
            phase, name, what, when, state = self.meta[int(err[E_OP])]
            inst = self.sim.instances[name]
            status, start, time = int(err[E_STATUS]), int(err[E_START]), self._time(k, when)
            if status > WARNING:
                inst._failed(what, status, start, time, FMICallException(function=what, status=status))
            inst._check(what, None if state else status, start, time)
            raise RuntimeError(f"the stepping core stopped at {what} of {name} without a reason")
        finally:
            # _Iteration.step: the states saved before the passes are freed on every error
            # after the saving (one that fails leaves the rest, as the Python loop does)
            if self.scheme == "iterative" and phase in ("restore", "setu", "pass"):
                from fmpy.fmi2 import fmi2FMUstate

                for name, st in zip(self.sim.order, list(self.slots)):
                    inst = self.sim.instances[name]
                    inst.call("fmi2FreeFMUstate", inst.fmu.freeFMUstate, fmi2FMUstate(st), time=t)
