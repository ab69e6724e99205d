"""The paper's scenario matrix on the lab plate of docs/model.md: 6 mass cases x 6 excitation cases
x damping on/off = 72 runs. The plate's weights are ours (the paper gives none), as docs/model.md says.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .excitation import Excitation
from .params import Body, PlateParams

# Lab plate (docs/model.md, our choice): aluminium 1.0 m x 0.6 m x 0.02 m, 32.4 kg; two 8 kg weights
PLATE = dict(m=32.4, a=1.0, w=0.6, t=0.02)
WEIGHT_MASS = 8.0
LAB_SUPPORTS = dict(lx=0.45, ly=0.25, k=20e3, b=150.0)

MASS_CASES: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "M0": ((0.25, 0.0), (-0.25, 0.0)),    # symmetric
    "M1": ((0.25, 0.2), (-0.25, 0.2)),    # left half: ey > 0
    "M2": ((0.3, 0.15), (0.3, -0.15)),    # front half: ex > 0
    "M3": ((0.3, 0.2), (0.1, 0.1)),       # one corner
    "M4": ((0.3, 0.2), (-0.3, -0.2)),     # diagonal: T = C, Dxy != 0
    "M5": ((0.3, 0.2), (-0.1, 0.2)),      # general
}
MASS_DESCRIPTIONS = {"M0": "symmetric", "M1": "left half", "M2": "front half",
                     "M3": "one corner", "M4": "diagonal", "M5": "general"}

# The matrix's step height: 5 mm, a physical amplitude (a kerb-like step of the lab test, close
# to the plate's 5.9 mm static deflection), so that wheel loads and lift-off mean something.
# The response is linear in it: divide by PAPER_AMPLITUDE for the unit-step response.
PAPER_AMPLITUDE = 0.005   # m

EXCITATION_CASES: dict[str, tuple[float, float, float, float]] = {
    "E0": (1.0, 1.0, 1.0, 1.0),
    "E1": (1.0, 0.0, 0.0, 1.0),
    "E2": (0.0, 0.0, 1.0, 1.0),
    "E3": (1.0, 0.0, 0.0, 0.0),
    "E4": (1.0, 1.0, 0.0, 1.0),
    "E5": (1.0, 0.0, 1.0, 0.0),
}


def lab_bodies(mass_case: str) -> list[Body]:
    try:
        positions = MASS_CASES[mass_case]
    except KeyError:
        raise ValueError(f"mass_case {mass_case!r} unknown: use one of {', '.join(MASS_CASES)}") from None
    plate = Body.box(PLATE["m"], PLATE["a"], PLATE["w"], PLATE["t"])
    return [plate] + [Body.point(WEIGHT_MASS, X, Y) for X, Y in positions]


def lab_plate(mass_case: str = "M0", damped: bool = True) -> PlateParams:
    bodies = lab_bodies(mass_case)
    s = LAB_SUPPORTS
    return PlateParams.from_bodies(bodies[0], bodies[1:], lx=s["lx"], ly=s["ly"], k=s["k"],
                                   b=s["b"] if damped else 0.0)


def excitation_case(case: str, amplitude: float = PAPER_AMPLITUDE, t0: float = 0.0) -> Excitation:
    """The paper's step of `amplitude` [m] (default its 5 mm) at t0 under the supports of `case`."""
    try:
        mask = np.asarray(EXCITATION_CASES[case])
    except KeyError:
        raise ValueError(f"excitation case {case!r} unknown: use one of {', '.join(EXCITATION_CASES)}") from None
    return Excitation.heaviside(amplitude * mask, t0)


@dataclass(frozen=True)
class Scenario:
    mass_case: str
    excitation_case: str
    damped: bool

    @property
    def name(self) -> str:
        return f"{self.mass_case}_{self.excitation_case}_{'damped' if self.damped else 'undamped'}"

    @property
    def params(self) -> PlateParams:
        return lab_plate(self.mass_case, self.damped)

    @property
    def excitation(self) -> Excitation:
        """The Heaviside of the case, PAPER_AMPLITUDE high, at t = 0."""
        return excitation_case(self.excitation_case, PAPER_AMPLITUDE)


def paper_matrix() -> list[Scenario]:
    """All 72 runs, damped first."""
    return [Scenario(m, e, d) for d in (True, False) for m in MASS_CASES for e in EXCITATION_CASES]
