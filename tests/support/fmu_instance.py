"""One FMU instance for the native-FMU tests: FMI 2 or 3, co-simulation or model exchange,
its variables by name, its messages in a log (native_support.FMULogs)."""
from __future__ import annotations

from functools import lru_cache
from typing import Iterable, Sequence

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
    variable name, Real/Float64 in either version."""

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
