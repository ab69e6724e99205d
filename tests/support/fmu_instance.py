"""One FMU instance for the native-FMU tests: FMI 2 or 3, co-simulation or model exchange,
its variables by name, its messages in a log (native_support.FMULogs)."""
from __future__ import annotations

from functools import lru_cache
import ctypes
from typing import Iterable, Mapping, Sequence

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave

_CLASSES = {(2, "cs"): FMU2Slave, (2, "me"): FMU2Model, (3, "cs"): FMU3Slave,
            (3, "me"): FMU3Model}


@lru_cache(maxsize=None)
def unzipped(path: str):
    """The FMU extracted once per process, and its model description."""
    return extract(path), read_model_description(path)


class FMUInstance:
    """Instantiated with logging on (`logs`); `get(names)` and `set(names, values)` by
    variable name, Real/Float64 in either version; the initialization calls and the model-
    exchange state calls that differ between FMI 2 and 3 behind one name."""

    def __init__(self, path: str, version: int, kind: str = "cs", instance_name: str = "fmu"):
        from native_support import FMULogs

        self.version, self.kind = version, kind
        self.dir, self.md = unzipped(str(path))
        ident = (self.md.coSimulation if kind == "cs" else self.md.modelExchange).modelIdentifier
        self.fmu = _CLASSES[version, kind](guid=self.md.guid, unzipDirectory=self.dir,
                                          modelIdentifier=ident, instanceName=instance_name)
        self.logs = FMULogs(self.fmu, version)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.t = 0.0

    def get(self, names: Sequence[str]) -> np.ndarray:
        vrs = [self.vr[n] for n in names]
        return np.array(self.fmu.getReal(vrs) if self.version == 2 else self.fmu.getFloat64(vrs))

    def set(self, names: Sequence[str], values: Iterable[float]) -> None:
        vrs, values = [self.vr[n] for n in names], [float(v) for v in values]
        self.fmu.setReal(vrs, values) if self.version == 2 else self.fmu.setFloat64(vrs, values)

    def enter_initialization(self, params: Mapping[str, float] | None = None,
                             **flags: bool) -> None:
        """Initialization mode at t = 0 (FMI 2: setupExperiment first), then the Real
        parameters and the Boolean ones (`flags`) by name."""
        if self.version == 2:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=0.0)
        if params:
            self.set(list(params), list(params.values()))
        for name, value in flags.items():
            self.fmu.setBoolean([self.vr[name]], [value])

    def derivative(self, unknowns: Sequence[str], knowns: Sequence[str],
                   seed: Sequence[float]) -> np.ndarray:
        """getDirectionalDerivative of the unknowns along seed on the knowns, by name."""
        u, k = [self.vr[n] for n in unknowns], [self.vr[n] for n in knowns]
        if self.version == 2:
            return np.array(self.fmu.getDirectionalDerivative(u, k, list(seed)))
        return np.array(self.fmu.getDirectionalDerivative(u, k, list(seed), len(u)))

    @property
    def n_states(self) -> int:
        return len(self.md.derivatives)

    def states(self) -> np.ndarray:
        x = (ctypes.c_double * self.n_states)()
        self.fmu.getContinuousStates(x, self.n_states)
        return np.array(x)

    def set_states(self, x: Sequence[float]) -> None:
        self.fmu.setContinuousStates((ctypes.c_double * self.n_states)(*x), self.n_states)

    def state_derivatives(self) -> np.ndarray:
        dx = (ctypes.c_double * self.n_states)()
        if self.version == 2:
            self.fmu.getDerivatives(dx, self.n_states)
        else:
            self.fmu.getContinuousStateDerivatives(dx, self.n_states)
        return np.array(dx)
