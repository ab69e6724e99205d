"""Make a non-OK FMU status impossible to miss.

fmpy.fmi2.FMU2Slave raises fmpy.fmi1.FMICallException for any status above Warning, but its
message has no reason ("fmi2DoStep failed with status 2 (discard)"), and fmpy.simulate_fmu
catches a Discard from doStep and returns a silently truncated result. The plate FMU refuses
bad parameters, non-finite inputs and step sizes <= 0 with Discard from fmi2DoStep and logs the
reason with status error; pythonfmu only forwards log messages when the FMU was instantiated
with loggingOn (fmpy: debug_logging=True). Use:

    log = FMULog()
    res = simulate_checked(fmu_path, log=log, stop_time=2.0, ...)   # raises FMUCallError
    with fmi_errors(log):                                             # around FMU2Slave calls
        fmu.doStep(t, dt)
    check_status(status, "fmi2DoStep", log)                          # for a raw status code
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from typing import Any, Iterator

from .teardown import release_pythonfmu_binaries

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
DISCARD = 2


def status_name(status: int) -> str:
    return f"fmi2{STATUS_NAMES[status]}" if 0 <= status < len(STATUS_NAMES) else f"status {status}"


_PROXY_TARGET: list = []   # the callbacks fmpy's logger proxy calls now (FMULog.callbacks)


class FMULog:
    """Keeps every message an FMU logs: (instance, status, category, message). Pass it as
    fmpy.simulate_fmu(logger=log), or FMU2Slave.instantiate(callbacks=log.callbacks(),
    loggingOn=True)."""

    def __init__(self) -> None:
        self.messages: list[tuple[str, int, str, str]] = []

    def __call__(self, env: Any, instance: bytes | None, status: int, category: bytes | None,
                 message: bytes | None) -> None:
        dec = (lambda b: b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b or ""))
        self.messages.append((dec(instance), int(status), dec(category), dec(message)))

    def callbacks(self):
        """fmi2CallbackFunctions with this log as the logger, for FMU2Slave.instantiate."""
        from ctypes import byref
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy import calloc, free
        from fmpy.logging import addLoggerProxy

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(self)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))       # fmpy's proxy formats the variadic C message
        self._keep = getattr(self, "_keep", []) + [cb]   # the C side holds raw pointers
        # fmpy's proxy keeps ONE Python logger for the whole process, the one set last, and
        # calls it for every proxied instance (fmpy's default callbacks too): it must outlive
        # this log, or a later FMU that logs (a warning from an fmpy.simulate_fmu run, say)
        # calls freed memory (measured: a segfault, or a RecursionError inside CVode)
        _PROXY_TARGET[:] = [cb]
        return cb

    def problems(self, start: int = 0) -> list[str]:
        """Messages logged with status Warning or worse (from message number `start` on)."""
        return [f"[{status_name(s)}] {inst}: {msg}"
                for inst, s, _, msg in self.messages[start:] if s >= 1]

    def clear(self) -> None:
        self.messages.clear()


class FMUCallError(RuntimeError):
    """An FMU call returned Discard, Error or Fatal; carries the FMU's logged reasons."""

    def __init__(self, function: str, status: int, reasons: list[str] | None = None):
        self.function, self.status, self.reasons = function, status, list(reasons or [])
        why = ("; ".join(self.reasons) if self.reasons else
               "no reason logged (instantiate with loggingOn / debug_logging=True to see it)")
        super().__init__(f"{function} returned {status_name(status)}: {why}")


def check_status(status: int, function: str, log: FMULog | None = None) -> None:
    """Raise FMUCallError if a raw FMI 2 status is Discard, Error or Fatal."""
    if status >= DISCARD:
        raise FMUCallError(function, status, log.problems() if log else None)


@contextmanager
def fmi_errors(log: FMULog | None = None) -> Iterator[None]:
    """Turn fmpy's FMICallException into FMUCallError with the FMU's logged reasons."""
    from fmpy.fmi1 import FMICallException

    start = len(log.messages) if log else 0
    try:
        yield
    except FMICallException as e:   # the reasons logged during this call (else all earlier ones)
        why = (log.problems(start) or log.problems()) if log else None
        raise FMUCallError(e.function, e.status, why) from e


def simulate_checked(filename: str, log: FMULog | None = None, **kwargs: Any):
    """fmpy.simulate_fmu that raises FMUCallError instead of returning a truncated result.

    Turns on debug_logging (pythonfmu forwards no message otherwise) and collects the messages
    in `log` (a new FMULog if None). Afterwards runs plate3dof.cosim.teardown's
    release_pythonfmu_binaries, so the script's exit cannot abort (docs/fmus.md)."""
    import fmpy

    log = log if log is not None else FMULog()
    kwargs.setdefault("debug_logging", True)
    kwargs["logger"] = log
    try:
        with fmi_errors(log):
            result = fmpy.simulate_fmu(filename, **kwargs)
    finally:   # fmpy has freed the instance (when it returned): a clean process exit (issue 22)
        release_pythonfmu_binaries()
    stop = kwargs.get("stop_time")
    if stop is None:
        md = kwargs.get("model_description") or fmpy.read_model_description(filename)
        de = md.defaultExperiment
        start = float(kwargs.get("start_time") or (de.startTime if de and de.startTime else 0.0))
        stop = de.stopTime if de is not None and de.stopTime is not None else start + 1.0
    stop = float(stop)
    t_end = float(result["time"][-1]) if len(result) else -math.inf
    if t_end < stop and not math.isclose(t_end, stop, rel_tol=1e-9, abs_tol=1e-12):
        raise FMUCallError("fmi2DoStep", DISCARD, log.problems() or
                           [f"simulation stopped at t = {t_end!r} before stop_time = {stop!r}"])
    return result
