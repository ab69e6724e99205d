"""A measured two-track profile from a table (distance, left, right), interpolated by PCHIP.

PCHIP (piecewise cubic Hermite, shape-preserving) passes through every sample, has a
continuous first derivative (so dh exists and is exact: the derivative of the interpolant)
and invents no bumps higher than the data. Beyond the table's ends the track is held at the
end value (dh = 0). CSV: a header line `distance,left,right` (any names, three columns, metres),
'#' comment lines allowed, distance strictly increasing.
"""
from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from scipy.interpolate import PchipInterpolator

from ..params import ParameterError
from .base import LEFT, TrackProfile, Vehicle

EXAMPLE_CSV = "example_track_profile.csv"   # shipped in plate3dof/data and in the FMU resources


def example_csv_path() -> Path:
    # this package by its own name (in an FMU a private one: plate3dof.fmu_build.build)
    return Path(str(resources.files(__name__.partition(".")[0]) / "data" / EXAMPLE_CSV))


def read_table(path: str | Path) -> np.ndarray:
    """(N, 3) array distance, left, right from a CSV file; errors name the file and the rule."""
    path = Path(path)
    if not path.is_file():
        raise ParameterError("file", str(path), "the profile table file must exist")
    try:
        data = np.loadtxt(path, delimiter=",", comments="#", skiprows=_header_lines(path), ndmin=2)
    except ValueError as e:
        raise ParameterError("file", str(path), f"rows are three numbers distance,left,right ({e})") from None
    return data


def _header_lines(path: Path) -> int:
    """Number of leading lines that are comments or the (non-numeric) header."""
    n = 0
    with open(path) as f:
        for line in f:
            text = line.strip()
            if text.startswith("#") or not text:
                n += 1
                continue
            try:
                [float(x) for x in text.split(",")]
                return n
            except ValueError:
                return n + 1
    return n


@dataclass(frozen=True, eq=False)
class MeasuredTrack(TrackProfile):
    vehicle: Vehicle
    table: np.ndarray   # (N, 3): distance [m], left [m], right [m]

    def __post_init__(self) -> None:
        t = np.asarray(self.table, dtype=float)
        if t.ndim != 2 or t.shape[1] != 3 or t.shape[0] < 2:
            raise ParameterError("file", t.shape, "the table has at least two rows of distance,left,right")
        if not np.all(np.isfinite(t)):
            raise ParameterError("file", "non-finite entry", "all table entries are finite")
        if not np.all(np.diff(t[:, 0]) > 0):
            raise ParameterError("file", "distance column", "distance is strictly increasing")
        object.__setattr__(self, "table", t)
        spl = tuple(PchipInterpolator(t[:, 0], t[:, c], extrapolate=False) for c in (1, 2))
        object.__setattr__(self, "_spl", spl)
        object.__setattr__(self, "_dspl", tuple(p.derivative() for p in spl))
        object.__setattr__(self, "_ddspl", tuple(p.derivative(2) for p in spl))

    @classmethod
    def from_csv(cls, vehicle: Vehicle, path: str | Path) -> "MeasuredTrack":
        return cls(vehicle, read_table(path))

    def _clamped(self, s: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(s, dtype=float), self.table[0, 0], self.table[-1, 0])

    def z(self, side: int, s: np.ndarray) -> np.ndarray:
        return self._spl[0 if side == LEFT else 1](self._clamped(s))

    def dz(self, side: int, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        d = self._dspl[0 if side == LEFT else 1](self._clamped(s))
        outside = (s < self.table[0, 0]) | (s > self.table[-1, 0])
        return np.where(outside, 0.0, d)

    def ddz(self, side: int, s: np.ndarray) -> np.ndarray:
        """The PCHIP's second derivative, piecewise linear (discontinuous at the samples: the
        right-hand value there); 0 beyond the table."""
        s = np.asarray(s, dtype=float)
        d = self._ddspl[0 if side == LEFT else 1](self._clamped(s))
        outside = (s < self.table[0, 0]) | (s > self.table[-1, 0])
        return np.where(outside, 0.0, d)
