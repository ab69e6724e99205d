"""The motion-coupled wagon package (vehicle_system_motion_native.ssp: rail source, two spring
wheelsets, the plate) in the project's master and in libcosim, against the continuous rail
(issue 27, items 1 and 2): the outputs as each master records them.

Reference: the 7-DOF wagon (plate3dof.vehicle_system, one exact stepper, no coupling) on the
continuous rail profile: the secant rule through the profile at dt_ref = 1/64 ms (its own
error ~1e-6 of the peaks, benchmarks/rail_input_rule.py), from the steady state of the rails'
initial ramp, as the package starts; it shares no input rule of the FMUs. Errors, max over
1 s of max |recorded - reference| / peak of the reference, per group:

- w:     the plate's displacements w, phi_x, phi_y and w1..w4 (each to its own peak);
- S ws:  the wheelsets' S_L, S_R as recorded (the springs' force on the plate, support j);
- S pl:  the plate's S_j as recorded (in libcosim stale: its inputs h_k, dh_k are those of
         the step before; the plate is not changed here, issue 27 item 6);
- dN/N0: max |N_recorded - N_reference| / N0 of the wheelsets' N_L, N_R (the goal 0.01).

Masters: the project's master (jacobi with exchange "generic": every output read right
after doStep, libcosim's order; gauss-seidel; iterative), libcosim (libcosimpy). The package's
connections are those of plate3dof.cosim.ssp_packages in the source tree on PYTHONPATH, the
FMUs built from it: run once with the tree before issue 27 (rails first-order hold, outputs
of stale inputs) and once after (ddh -> ddr, outputs at the end of the inputs' hold).

    PYTHONPATH=src python benchmarks/closed_loop_recorded.py [--dts 1,0.5] [--masters ...]
                                          # closed_loop_recorded_results.txt
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from plate3dof.cosim.ssp import SSPRunner, pack_ssp, run_ssp_libcosim
from plate3dof.cosim.ssp_packages import AXLES, packages, vehicle_run
from plate3dof.linear_system import march
from plate3dof.vehicle_system import wagon_system

sys.path.insert(0, str(Path(__file__).resolve().parent))
from vehicle_ssp import profile  # noqa: E402

STOP = 1.0
VARIANTS = ("fra4_120kmh", "german_low_160kmh")
DTS = (2.5e-4, 5e-4, 1e-3, 2e-3, 4e-3)
MASTERS = ("jacobi-generic", "gauss-seidel", "iterative", "libcosim")
DT_REF = 1e-3 / 64
MOTIONS = ["plate.w", "plate.phi_x", "plate.phi_y"] + [f"plate.w{j}" for j in range(1, 5)]
WHEELS = {f"{ws}.{n}_{side}": (n, j) for ws, _, (left, right) in AXLES
          for side, j in (("L", left), ("R", right)) for n in ("S", "N")}
PLATE_S = [f"plate.S{j}" for j in range(1, 5)]
OUTPUTS = MOTIONS + list(WHEELS) + PLATE_S


def build_fmus(folder: Path) -> dict[str, Path]:
    from plate3dof.fmu_build.native import build_natives

    models = ("plate", "source_rail", "source_obstacles", "wheelset", "wheelset_spring")
    return {p.name: p for p in build_natives(folder, models, platforms="host").values()}


def motion_package(folder: Path, fmus: dict[str, Path]) -> Path:
    (pkg,) = [p for p in packages() if p.name == "vehicle_system_motion_native"]
    return pack_ssp(folder / pkg.file_name, pkg.default, fmus, dict(pkg.variants))


def reference(name: str) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """(t, {output: values}, N0 per support) of the 7-DOF wagon on the continuous rail."""
    vs = wagon_system()
    prof = profile(vehicle_run(name))
    t = DT_REF * np.arange(int(round(STOP / DT_REF)) + 1)
    r, dr = prof.h(t), prof.dh(t)
    st = vs.stepper(vs.stepper().on_inputs(r[0], dr[0]))    # the steady state of the ramp
    rate = (prof.h(t + DT_REF) - r) / DT_REF                 # secant: the continuous rail
    y = vs.output(march(st, r, rate, DT_REF), r, dr)
    names = list(vs.output_names)
    ref = {n: y[:, names.index(n)] for n in names}
    return t, ref, np.asarray(vs.static_contact_loads)


def recorded(res, t0_row: int, dt: float, ref: dict, N0: np.ndarray) -> dict[str, float]:
    m = int(round(dt / DT_REF))
    n = len(res)
    pick = lambda key: ref[key][::m][t0_row:t0_row + n]
    err = lambda got, want: np.abs(np.asarray(got, float) - want).max() / np.abs(want).max()
    out = {"w": max(err(res[c], pick(c.split(".")[1])) for c in MOTIONS)}
    out["S ws"] = max(err(res[c], pick(f"S{j}")) for c, (q, j) in WHEELS.items() if q == "S")
    out["S pl"] = max(err(res[c], pick(c.split(".")[1])) for c in PLATE_S)
    out["dN/N0"] = max(np.abs(np.asarray(res[c], float) - pick(f"N{j}")).max() / N0[j - 1]
                       for c, (q, j) in WHEELS.items() if q == "N")
    return out


def run(ssp: Path, name: str, master: str, dt: float, runner: SSPRunner):
    if master == "libcosim":
        return run_ssp_libcosim(ssp, name, outputs=OUTPUTS, stop_time=STOP, step_size=dt), 1
    scheme, options = master, {}
    if master == "jacobi-generic":   # every output read right after doStep, as libcosim
        scheme, options = "jacobi", {"exchange": "generic"}
    return runner.run(name, stop_time=STOP, step_size=dt, outputs=OUTPUTS, scheme=scheme,
                      **options), 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dts", default=",".join(f"{d * 1e3:g}" for d in DTS), help="ms, comma-separated")
    ap.add_argument("--masters", default=",".join(MASTERS))
    ap.add_argument("--variants", default=",".join(VARIANTS))
    a = ap.parse_args(argv)
    dts = [float(x) * 1e-3 for x in a.dts.split(",")]
    with tempfile.TemporaryDirectory(prefix="plate3dof_recorded_") as tmp:
        fmus = build_fmus(Path(tmp) / "fmu")
        ssp = motion_package(Path(tmp), fmus)
        print("motion package, outputs as recorded, max |error| / peak over 1 s against the "
              "7-DOF wagon on the continuous rail (dN/N0: / static wheel load)")
        with SSPRunner(ssp) as runner:
            for name in a.variants.split(","):
                _, ref, N0 = reference(name)
                print(f"\n{name}\n  dt [ms]  master            w          S ws       S pl       dN/N0")
                for dt in dts:
                    for master in a.masters.split(","):
                        res, first = run(ssp, name, master, dt, runner)
                        e = recorded(res, first, dt, ref, N0)
                        print(f"  {dt * 1e3:5.2f}    {master:15s}  " +
                              "  ".join(f"{e[k]:9.2e}" for k in ("w", "S ws", "S pl", "dN/N0")),
                              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
