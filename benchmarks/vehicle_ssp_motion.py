"""Experiment, not a shipped package: the vehicle SSP coupled by motion both ways (docs/closed_loop.md)
in libcosim, with the native wheelset that carries the axle-box springs
(Plate3dofWheelsetSpring2.fmu, docs/native_wheelset.md).
The dipped joint at 100 km/h from the flat start (the 7-DOF model at rest is the reference):
displacement errors at 1 and 0.5 ms, and the decay of the plate's S_j after the joint at 1.5 ms
(inside the force-coupled package's unstable window) and at 10 ms.

    PYTHONPATH=src python benchmarks/vehicle_ssp_motion.py NATIVE_FMU_DIR
"""
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from vehicle_ssp import GROUPS, reference  # noqa: E402

from plate3dof.cosim.ssp import Component, ParameterSet, System, pack_ssp, run_ssp_libcosim  # noqa: E402
from plate3dof.cosim.ssp_packages import AXLES, NATIVE, _plate, vehicle_run, wagon_set  # noqa: E402
from plate3dof.profiles.tables import OBSTACLES  # noqa: E402
from plate3dof.vehicles import wagon, wagon_wheelsets  # noqa: E402
from plate3dof.wheelset_variables import SPRING_WHEELSET_VARIABLES  # noqa: E402

SPRING_WHEELSET_FMU = "Plate3dofWheelsetSpring2.fmu"


def motion_system(run, ws_fmu: str = SPRING_WHEELSET_FMU) -> System:
    p = wagon()
    ps = wagon_set(run)
    comps = [Component("track", NATIVE.source_fmu(OBSTACLES), OBSTACLES.variables, ps)]
    cons = []
    for (name, _, (l, r)), wp in zip(AXLES, wagon_wheelsets(p)):
        comps.append(Component(name, ws_fmu, SPRING_WHEELSET_VARIABLES, ParameterSet(
            f"spring_{name}", {**wp.as_dict(), "k_L": p.k[l - 1], "k_R": p.k[r - 1],
                               "b_L": p.b[l - 1], "b_R": p.b[r - 1], "start_on_inputs": True})))
        for side, j in (("L", l), ("R", r)):
            cons += [("track", f"h{j}", name, f"r_{side}"), ("track", f"dh{j}", name, f"dr_{side}"),
                     (name, f"h_{side}", "plate", f"h{j}"), (name, f"dh_{side}", "plate", f"dh{j}"),
                     ("plate", f"w{j}", name, f"w_{side}"), ("plate", f"dw{j}", name, f"dw_{side}")]
    comps.append(_plate(ps, NATIVE))
    return System("vehicle_motion", tuple(comps), tuple(cons), run.stop_time, 1e-3)


def main() -> None:
    run = vehicle_run("dipped_joint_100kmh")
    with tempfile.TemporaryDirectory() as tmp:
        fmus = {q.name: q for q in Path(sys.argv[1]).glob("*.fmu")}
        ssp = pack_ssp(Path(tmp) / "motion.ssp", motion_system(run), fmus)
        cols = list(GROUPS["w"]) + list(GROUPS["S"])
        for dt in (1e-3, 5e-4):
            lc = run_ssp_libcosim(ssp, outputs=cols, stop_time=1.5, step_size=dt)
            ref = reference(run, dt, 1.5, np.zeros(14))
            e = max(np.abs(lc[c] - ref[nm][1:1 + len(lc)]).max() / np.abs(ref[nm]).max()
                    for c, nm in GROUPS["w"].items())
            print(f"dt {dt * 1e3:g} ms: displacement error {e:.2e} of the peak")
        for dt in (1.5e-3, 1e-2):
            lc = run_ssp_libcosim(ssp, outputs=cols, stop_time=dt * round(3.0 / dt), step_size=dt)
            S = np.abs(np.column_stack([lc[c] for c in GROUPS["S"]])).max(axis=1)
            n = len(S)
            print(f"dt {dt * 1e3:g} ms: max |S_j| first half {S[:n // 2].max():.0f} N, "
                  f"last fifth {S[-n // 5:].max():.0f} N")


if __name__ == "__main__":
    main()
