"""References that do not share the FMUs' rail-input rule (issue 27, item 6).

The wheelset FMUs took the rail as r_k + dr_k tau over each step and jumped to r_{k+1} at the
next sample; the docs' accuracy had been measured against the monolithic 7-DOF wagon run with
that same rule, so the rule's own error never showed. The references of
benchmarks/closed_loop_tables.py are the monolithic model (plate3dof.vehicle_system, no FMI)
on the continuous rail (1/64 of the step, a first-order hold through the profile's samples
there) and the exact first-order hold through the co-simulation's samples. Here:

- the model run with the hold-then-jump rule is off both references by more than the spring
  force goal (0.2 % of the peak) and, against the continuous rail, the wheel-load goal (0.01
  of N0): a check against them fails on that rule; the first-order hold through the samples
  is within the force goal of the continuous rail (the goal can be met);
- the motion package (vehicle_system_motion_native.ssp) in the project's master, Jacobi, at
  1 ms on FRA 4 at 120 km/h meets the displacement (2e-4 of the peak) and spring-force goals
  against the first-order-hold reference, its outputs as recorded (the plate's Q_j, the
  wheelsets' S_L, S_R).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from plate3dof.cosim.ssp import SSPRunner, pack_ssp
from plate3dof.cosim.ssp_packages import packages, vehicle_run
from plate3dof.linear_system import SystemState
from plate3dof.vehicle_system import simulate_vehicle

from support.cache import cached_build, copy_of

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from closed_loop_tables import (GOAL_DISP, GOAL_N, GOAL_Q, MOTION, References, aligned,  # noqa: E402
                                errors, outputs_of)

DT, STOP = 1e-3, 0.5
RUN = vehicle_run("fra4_120kmh")


def spring_error(y: dict, ref: dict) -> float:
    return max(np.abs(y[f"S{j}"] - ref[f"S{j}"]).max() / np.abs(ref[f"S{j}"]).max()
               for j in range(1, 5))


def test_hold_then_jump_rule_fails_against_both_references():
    ref = References(RUN, STOP, fine=DT / 64, cache=False)
    n = len(ref.grid(DT))
    r, dr = ref.rails(DT)
    cont, foh = ref.continuous(DT), ref.foh(DT)
    # the same model with the FMUs' old rule: FOHStepper's r_k + dr_k tau, then the jump
    old = simulate_vehicle(ref.vs, r[:n], dr[:n], DT, state=SystemState(ref.s0, r[0].copy()))
    old = {k: old[k] for k in ref.names}
    assert spring_error(old, cont) > 1.5 * GOAL_Q        # 0.44 % of the peak
    assert spring_error(old, foh) > 1.5 * GOAL_Q
    N = max(np.abs(old[f"N{j}"] - cont[f"N{j}"]).max() / ref.N0[j - 1] for j in range(1, 5))
    assert N > 2 * GOAL_N                                 # 0.052
    # what the references are not: the hold through the samples is within the force goal of
    # the continuous rail (0.18 %)
    assert spring_error(foh, cont) < GOAL_Q


@pytest.fixture(scope="module")
def motion_ssp(tmp_path_factory) -> Path:
    from plate3dof.fmu_build.native import DEFAULT_MODELS, build_natives

    out = tmp_path_factory.mktemp("ref_fmu")
    built = cached_build("native2-host", lambda d: build_natives(d, DEFAULT_MODELS, (2,), "host"),
                         fallback=out)
    fmus = {p.name: p for p in (built if built == out else copy_of(built, out)).glob("*.fmu")}
    (pkg,) = [p for p in packages() if p.name == MOTION]
    return pack_ssp(tmp_path_factory.mktemp("ref_ssp") / pkg.file_name, pkg.default, fmus,
                    dict(pkg.variants))


def test_motion_package_jacobi_meets_the_goals_against_the_first_order_hold(motion_ssp):
    ref = References(RUN, STOP, fine=DT, cache=False)   # the hold at DT needs no finer run
    n = len(ref.grid(DT))
    with SSPRunner(motion_ssp) as runner:
        res = runner.run(RUN.name, stop_time=STOP, step_size=DT, outputs=outputs_of(MOTION),
                         scheme="jacobi")
    rec = aligned(res, DT, n)
    e = errors(rec, ref.foh(DT), ref.N0, MOTION)
    assert e["disp"] <= GOAL_DISP, e
    assert e["Q"] <= GOAL_Q, e        # the plate's Q_j as recorded
    assert e["S_ws"] <= GOAL_Q, e     # the wheelsets' S_L, S_R as recorded
