"""The time series of one run: Result (the plate: plate3dof.simulate, plate3dof.unilateral,
plate3dof.batch) and VehicleResult (the plate on its carriers: plate3dof.vehicle_system). Their
own module, so the runners and the unilateral contacts that fill them import it and not each
other.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .outputs import OUTPUT_INDEX, OUTPUT_NAMES, lift_off


@dataclass
class Result:
    """Time series of one run. y[:, i] is output OUTPUT_NAMES[i]."""

    t: np.ndarray   # (N,)
    s: np.ndarray   # (N, 6) states just after the inputs at t were applied
    h: np.ndarray   # (N, 4)
    dh: np.ndarray  # (N, 4)
    y: np.ndarray   # (N, n_outputs)
    # unilateral runs (plate3dof.unilateral): contact1..4, F1..4, n_liftoff1..4, t_flight1..4
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    events: tuple = ()   # unilateral runs: the ContactEvents in time order

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.extra:
            return self.extra[name]
        return self.y[:, OUTPUT_INDEX[name]]

    @property
    def liftoff(self) -> np.ndarray:
        return lift_off(self.y)

    def liftoff_flags(self) -> list:
        """Whether the run left the linear model (validity.liftoff_flags, the rule every entry
        point applies): a linear run whose wheel load Q_j passed below 0 (contact_tension,
        naming the support, its first time and the least Q), a unilateral run whose support
        lifted off (liftoff). [] when neither happened."""
        from .validity import liftoff_flags

        return liftoff_flags(self, self.t, unilateral="contact1" in self.extra)

    def as_structured(self) -> np.ndarray:
        """numpy structured array with 'time' and every output (fmpy's result layout)."""
        dtype = [("time", float)] + [(n, float) for n in (*OUTPUT_NAMES, *self.extra)]
        out = np.empty(len(self.t), dtype=dtype)
        out["time"] = self.t
        for i, n in enumerate(OUTPUT_NAMES):
            out[n] = self.y[:, i]
        for n, v in self.extra.items():
            out[n] = v
        return out


@dataclass
class VehicleResult:
    """Time series of one run: y[:, i] is output names[i]; s right after the inputs at t acted."""

    t: np.ndarray
    s: np.ndarray
    r: np.ndarray
    dr: np.ndarray
    y: np.ndarray
    names: tuple[str, ...]
    # unilateral runs (plate3dof.unilateral): contact1.., F1.., n_liftoff1.., t_flight1..
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    events: tuple = ()

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.extra:
            return self.extra[name]
        return self.y[:, self.names.index(name)]
