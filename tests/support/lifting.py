"""A vehicle package that lifts its wheels, for the tests of the SSP runs' contact flags
(plate3dof.validity.contact_flags): the wagon of vehicle_system_native.ssp over the 10 mm-a-leg
dipped joint the shipped `dipped_joint_100kmh` variant had before issue 27 (10 mrad total dip
angle at 100 km/h: every wheel's linear load passes below 0), once with the linear contacts
(`joint_linear`: they pull) and once with unilateral wheelsets (`joint_unilateral`: the wheels
lift off), beside the shipped variant (2 mrad: every wheel stays on the rail)."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Mapping

from plate3dof.cosim.ssp import ParameterSet, System, pack_ssp
from plate3dof.cosim.ssp_packages import DIPPED_JOINT, WagonRun, vehicle_run, vehicle_ssp_system

LIFTING_ANGLE = 0.01   # total dip angle [rad], 5 mm deep over 1 m legs
LIFTING_DEPTH = LIFTING_ANGLE / 2 * DIPPED_JOINT["leg"]
LIFTING_OBSTACLES = (f"ramp(x={DIPPED_JOINT['x']!r}, height={-LIFTING_DEPTH!r}, "
                     f"length={DIPPED_JOINT['leg']!r}, side=both); "
                     f"ramp(x={DIPPED_JOINT['x'] + DIPPED_JOINT['leg']!r}, height={LIFTING_DEPTH!r}, "
                     f"length={DIPPED_JOINT['leg']!r}, side=both)")
SPEED_KMH, STOP = 100.0, 0.6   # both wheelsets past the joint (the rear one at 0.40-0.47 s)


def lifting_run(name: str) -> WagonRun:
    return WagonRun(name, "obstacles", SPEED_KMH, STOP, {"obstacles": LIFTING_OBSTACLES},
                    f"both wheelsets over a {LIFTING_ANGLE * 1e3:g} mrad dipped joint at "
                    f"{SPEED_KMH:g} km/h (lifts the wheels)")


def unilateral(system: System) -> System:
    """The system with its wheelsets' contacts unilateral (their sets renamed, unilateral = true)."""
    comps = tuple(replace(c, binding=ParameterSet(f"{c.binding.name}_unilateral",
                                                  {**c.binding.values, "unilateral": True},
                                                  f"{c.binding.description}, unilateral contacts"))
                  if c.name in ("front", "rear") else c for c in system.components)
    return replace(system, components=comps)


def lifting_ssp(path: Path, fmus: Mapping[str, Path]) -> Path:
    """vehicle_system_native packed with the variants joint_linear, joint_unilateral and the
    shipped dipped_joint_100kmh (the default), from the host's native FMUs `fmus` (by file name)."""
    shipped = vehicle_ssp_system(vehicle_run("dipped_joint_100kmh"))
    variants = {"joint_linear": vehicle_ssp_system(lifting_run("joint_linear")),
                "joint_unilateral": unilateral(vehicle_ssp_system(lifting_run("joint_unilateral"))),
                "dipped_joint_100kmh": shipped}
    return pack_ssp(path, shipped, fmus, variants)
