"""Stability of each scheme of the project's master on the wagon's force-coupled loop (native
plate, two native wheelsets, the obstacle source of tests/test_master_loops.py), 1 s per run:
max |S_j| over the last tenth / over the first half (below 1: decayed; the static twist load
of 3.3 kN remains), and the mean passes per step of the iterative scheme.

    PYTHONPATH=src python benchmarks/closed_loop_master.py DIR   # DIR: built FMUs (build_all)
"""
import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import numpy as np
from test_master_loops import vehicle_loop, OUTPUTS, RATES, s_peaks
from plate3dof.cosim.master import Cosimulation
comps, conns = vehicle_loop(Path(sys.argv[1]))
dts = [1e-4, 2e-4, 5e-4, 1e-3, 1.3e-3, 1.5e-3, 2e-3, 2.5e-3, 3e-3, 5e-3, 1e-2]
with Cosimulation(comps, conns) as sim:
    for scheme, ex in (("jacobi", "ordered"), ("jacobi", "generic"), ("gauss-seidel", "ordered"), ("iterative", "ordered")):
        row = []
        for dt in dts:
            try:
                first, end = s_peaks(sim.run(1.0, dt, outputs=OUTPUTS, scheme=scheme, exchange=ex, rates=RATES, max_iterations=50))
                row.append(f"{end/first:.2g}" + (f"/{sim.iterations.mean():.1f}it" if scheme == "iterative" else ""))
            except Exception as e:
                row.append("ERR:" + str(e)[-60:])
        print(f"{scheme}/{ex}: " + "  ".join(f"{dt*1e3:g}ms={r}" for dt, r in zip(dts, row)), flush=True)
