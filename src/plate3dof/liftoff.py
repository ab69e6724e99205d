"""Lift-off of the railway wagon over a dipped rail joint, linear against unilateral wheels
(issue 19, docs/liftoff.md; printed by examples/liftoff.py). A study on top of the vehicle model
(plate3dof.vehicle_system) and its unilateral contacts (plate3dof.unilateral). No FMI import.
"""
from __future__ import annotations

import numpy as np

from .vehicle_system import simulate_vehicle, wagon_system

# --- the wagon over a dipped rail joint ------------------------------------------------------------------
DIPPED_JOINT = "ramp(x={x}, height={d}, length={L}, side=left); ramp(x={x2}, height={u}, length={L}, side=left)"


def dipped_joint_rails(vs, v: float, depth: float = 0.003, half_length: float = 1.0,
                       x: float = 10.0, dt: float = 5e-4, after: float = 0.3):
    """Rails r, dr (N, 4) of a dipped joint of the left rail (a V: down `depth` over
    `half_length`, back up over the same) at distance x, for a wagon at speed v [m/s], sampled
    at dt until `after` s past the rear wheelset's passage."""
    from .profiles.base import Vehicle
    from .profiles.obstacles import ObstacleCourse

    p = vs.plate
    geom = dict(lx=tuple(getattr(p, f"lx{j}") for j in range(1, 5)),
                ly=tuple(getattr(p, f"ly{j}") for j in range(1, 5)))
    course = ObstacleCourse.parse(Vehicle(v=v, **geom), DIPPED_JOINT.format(
        x=x, d=-depth, L=half_length, x2=x + half_length, u=depth))
    T = (x + 2 * half_length + max(geom["lx"])) / v + after
    t = dt * np.arange(int(np.ceil(T / dt)) + 1)
    return t, course.h(t), course.dh(t)


def liftoff_table(speeds_kmh=(80, 100, 120, 140, 160), depth: float = 0.003,
                  half_length: float = 1.0, dt: float = 5e-4) -> list[dict[str, float]]:
    """The wagon over the dipped joint, linear against unilateral wheels, per speed: the
    largest wheel unloading dN/N0 (linear: of the linear force; unilateral: of the force
    transmitted, 1 = lift-off), the springs' dQ/Q0 in both, the total flight time of the
    wheels, the number of lift-offs, and the landing force (the largest N/N0 of a wheel in the
    10 ms after it closes again; the linear run's largest N/N0 beside it)."""
    vs = wagon_system()
    N0 = vs.static_contact_loads
    rows = []
    for kmh in speeds_kmh:
        t, r, dr = dipped_joint_rails(vs, kmh / 3.6, depth, half_length, dt=dt)
        lin = simulate_vehicle(vs, r, dr, dt)
        uni = simulate_vehicle(vs, r, dr, dt, unilateral=True)
        F = np.column_stack([uni[f"F{i}"] for i in range(1, 5)])
        N_lin = np.column_stack([lin[f"N{i}"] for i in range(1, 5)])
        # landing: the largest force of a wheel within 10 ms after it closes again
        landings = [np.max(F[(t >= e.t) & (t <= e.t + 0.01), e.element]) / N0[e.element]
                    for e in uni.events if e.closing]
        landing = float(max(landings)) if landings else float("nan")
        rows.append({
            "speed_kmh": float(kmh),
            "dN/N0 linear": float(np.max((N0 - N_lin) / N0)),
            "dN/N0 unilateral": float(np.max((N0 - F) / N0)),
            "dQ/Q0 linear": float(max(lin[f"unload{j}"].max() for j in range(1, 5))),
            "dQ/Q0 unilateral": float(max(uni[f"unload{j}"].max() for j in range(1, 5))),
            "flight_ms": 1e3 * float(sum(uni[f"t_flight{i}"][-1] for i in range(1, 5))),
            "lift_offs": float(sum(uni[f"n_liftoff{i}"][-1] for i in range(1, 5))),
            "N/N0 max linear": float(np.max(N_lin / N0)),
            "landing N/N0": landing,
        })
    return rows
