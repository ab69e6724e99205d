"""Travelling obstacles: the vehicle drives over a sequence of obstacles on the track(s).

The paper's "jump down from the wedges" and "passing over a system of road obstacles". Each
obstacle starts at distance x along the track (from where the geometric centre C is at t = 0,
minus s0) and lies on the left track, the right one or both. With u = s - x:

    step(x, height)            z = height for u >= 0 (height < 0: a step down)
    ramp(x, height, length)    z rises linearly to height over [0, length), then stays
    wedge(x, height, length)   z rises linearly to height over [0, length), then drops to 0
                               (the jump down from the wedge at u = length)
    bump(x, height, length)    z = height (1 - cos(2 pi u / length)) / 2 on [0, length]
    pothole(x, depth, length)  z = -depth on [0, length) (sharp edges)

Steps are right-continuous (the value at the edge is the value after it). dz/ds is exact where
it exists; at a sharp edge it is the right-hand value (a step's impulse acts through the
plate's jump rule, not through dh). The text form, for FMU string parameters, is
"wedge(x=1.0, height=0.03, length=0.5); bump(x=4, height=0.02, length=0.6, side=left)".
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..params import ParameterError
from .base import SIDE_NAMES, TrackProfile, Vehicle, finite, positive, reached

KINDS: dict[str, tuple[str, ...]] = {   # kind -> required fields besides x
    "step": ("height",),
    "ramp": ("height", "length"),
    "wedge": ("height", "length"),
    "bump": ("height", "length"),
    "pothole": ("depth", "length"),
}


@dataclass(frozen=True)
class Obstacle:
    kind: str
    x: float
    height: float = 0.0     # depth for a pothole (positive down)
    length: float = 0.0
    side: str = "both"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ParameterError("obstacles", self.kind, f"obstacle kind is one of {', '.join(KINDS)}")
        finite("x", self.x)
        finite("height", self.height)
        if "length" in KINDS[self.kind]:
            positive(f"{self.kind}.length", self.length)
        if self.side not in SIDE_NAMES:
            raise ParameterError("obstacles", self.side, f"side is one of {', '.join(SIDE_NAMES)}")

    def z(self, s: np.ndarray) -> np.ndarray:
        u = np.asarray(s, dtype=float) - self.x
        after_start = reached(u, 0.0)
        before_end = ~reached(u, self.length)
        inside = after_start & before_end
        H, L = self.height, self.length
        if self.kind == "step":
            return np.where(after_start, H, 0.0)
        if self.kind == "ramp":
            return np.where(inside, H * u / L, np.where(after_start, H, 0.0))
        if self.kind == "wedge":
            return np.where(inside, H * u / L, 0.0)
        if self.kind == "bump":
            return np.where(inside, 0.5 * H * (1.0 - np.cos(2 * np.pi * u / L)), 0.0)
        return np.where(inside, -H, 0.0)      # pothole

    def dz(self, s: np.ndarray) -> np.ndarray:
        u = np.asarray(s, dtype=float) - self.x
        inside = reached(u, 0.0) & ~reached(u, self.length)
        H, L = self.height, self.length
        if self.kind in ("ramp", "wedge"):
            return np.where(inside, H / L, 0.0)
        if self.kind == "bump":
            return np.where(inside, np.pi * H / L * np.sin(2 * np.pi * u / L), 0.0)
        return np.zeros_like(u)                # step, pothole: flat between the edges

    def ddz(self, s: np.ndarray) -> np.ndarray:
        """Curvature: the bump's 2 pi^2 H / L^2 cos(2 pi u / L) inside, 0 elsewhere (ramps and
        wedges are piecewise linear, steps and potholes flat between their edges)."""
        u = np.asarray(s, dtype=float) - self.x
        if self.kind != "bump":
            return np.zeros_like(u)
        inside = reached(u, 0.0) & ~reached(u, self.length)
        H, L = self.height, self.length
        return np.where(inside, 2 * np.pi ** 2 * H / L ** 2 * np.cos(2 * np.pi * u / L), 0.0)


_ITEM = re.compile(r"^\s*(\w+)\s*\((.*)\)\s*$")


def parse_obstacles(text: str) -> tuple[Obstacle, ...]:
    """'kind(x=.., height=.., length=.., side=..); ...' -> obstacles. Empty text: none."""
    out = []
    for item in filter(str.strip, text.split(";")):
        m = _ITEM.match(item)
        if not m:
            raise ParameterError("obstacles", item, "each obstacle reads kind(key=value, ...)")
        kind = m.group(1).lower()
        if kind not in KINDS:
            raise ParameterError("obstacles", item, f"obstacle kind is one of {', '.join(KINDS)}")
        fields: dict[str, str] = {}
        for pair in filter(str.strip, m.group(2).split(",")):
            if "=" not in pair:
                raise ParameterError("obstacles", item, f"'{pair.strip()}' is not key=value")
            key, value = (p.strip() for p in pair.split("=", 1))
            fields[key] = value
        allowed = {"x", "side", *KINDS[kind]}
        unknown = set(fields) - allowed
        missing = allowed - set(fields) - {"side"}
        if unknown or missing:
            raise ParameterError("obstacles", item, f"{kind} takes {', '.join(sorted(allowed))} "
                                 f"(side optional); unknown {sorted(unknown)}, missing {sorted(missing)}")
        try:
            num = {k: float(v) for k, v in fields.items() if k != "side"}
        except ValueError:
            raise ParameterError("obstacles", item, "x, height, depth and length are numbers") from None
        out.append(Obstacle(kind, num["x"], num.get("height", num.get("depth", 0.0)),
                            num.get("length", 0.0), fields.get("side", "both").lower()))
    return tuple(out)


def format_obstacles(obstacles: tuple[Obstacle, ...]) -> str:
    """The text form parse_obstacles reads back."""
    items = []
    for o in obstacles:
        keys = {"x": o.x, **{f: (o.height if f in ("height", "depth") else o.length) for f in KINDS[o.kind]}}
        body = ", ".join(f"{k}={v!r}" for k, v in keys.items())
        items.append(f"{o.kind}({body}, side={o.side})")
    return "; ".join(items)


@dataclass(frozen=True)
class ObstacleCourse(TrackProfile):
    vehicle: Vehicle
    obstacles: tuple[Obstacle, ...]

    @classmethod
    def parse(cls, vehicle: Vehicle, text: str) -> "ObstacleCourse":
        return cls(vehicle, parse_obstacles(text))

    def _sum(self, side: int, s: np.ndarray, attr: str) -> np.ndarray:
        out = np.zeros(np.shape(s))
        for o in self.obstacles:
            if side in SIDE_NAMES[o.side]:
                out = out + getattr(o, attr)(s)
        return out

    def z(self, side: int, s: np.ndarray) -> np.ndarray:
        return self._sum(side, s, "z")

    def dz(self, side: int, s: np.ndarray) -> np.ndarray:
        return self._sum(side, s, "dz")

    def ddz(self, side: int, s: np.ndarray) -> np.ndarray:
        return self._sum(side, s, "ddz")
