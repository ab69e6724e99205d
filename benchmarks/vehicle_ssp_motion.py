"""The motion-coupled vehicle SSP (vehicle_system_motion_native.ssp of
plate3dof.cosim.ssp_packages, docs/closed_loop.md) in libcosim, with the native wheelset that
carries the axle-box springs (Plate3dofWheelsetSpring2.fmu, docs/native_wheelset.md).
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

from plate3dof.cosim.ssp import pack_ssp, run_ssp_libcosim  # noqa: E402
from plate3dof.cosim.ssp_packages import vehicle_motion_ssp_system, vehicle_run  # noqa: E402

# the one definition lives in the library (vehicle_system_motion_native.ssp); kept under the
# benchmark's old name
motion_system = vehicle_motion_ssp_system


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
