"""`plate3dof run` takes the memory its own check says it will (issue 34 item 1).

The check (plate3dof.validity.check_memory with RUN_BASE_BYTES + RUN_BYTES_PER_POINT a point)
runs before the run; the run must then stay within 1.5x of that estimate. Measured as the peak
resident set of a child process (ru_maxrss, the kernel's count, not the code's). Before the fix
`run` held one structured copy of all the outputs per output column (about 16 kB a point, ten
times the estimate) and the CSV's whole text at once.
"""
from __future__ import annotations

import csv
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np

import plate3dof
from plate3dof.validity import RUN_BASE_BYTES, RUN_BYTES_PER_POINT, memory_estimate

SRC = Path(plate3dof.__file__).resolve().parents[1]

# the peak of one child, in a child of its own (ru_maxrss of RUSAGE_CHILDREN is the largest of
# all the children a process waited for: a fresh process per measurement)
MEASURE = r'''
import resource, subprocess, sys
r = subprocess.run(sys.argv[1:], capture_output=True, text=True)
sys.stderr.write(r.stderr)
print(r.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024)
'''


def peak_of_run(args: list[str], cwd: Path) -> int:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    r = subprocess.run([sys.executable, "-c", MEASURE, sys.executable, "-m", "plate3dof.cli", "run",
                        *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=600)
    rc, peak = r.stdout.split()
    assert rc == "0", r.stderr[-2000:]
    return int(peak)


def test_run_peak_memory_is_within_1_5x_of_its_checks_estimate(tmp_path):
    # 20 s at 1 ms: 20,001 points, an estimate of 168 MB; the code before the fix peaked at
    # 514 MB here (3.1x; about 18 kB a point), this code 148 MB
    stop, dt = 20.0, 1e-3
    n = int(round(stop / dt)) + 1
    estimate = memory_estimate(n, RUN_BYTES_PER_POINT, RUN_BASE_BYTES)
    out = tmp_path / "f.csv"
    peak = peak_of_run(["--stop", str(stop), "--dt", str(dt), "--out", str(out)], tmp_path)
    assert peak <= 1.5 * estimate, (peak / 1e6, estimate / 1e6)
    assert peak >= estimate / 1.5, (peak / 1e6, estimate / 1e6)   # not a needless refusal
    with out.open() as f:
        rows = sum(1 for _ in csv.reader(f))
    assert rows == n + 1                                           # every point written


def test_run_csv_is_the_library_result_written_in_chunks(tmp_path, monkeypatch):
    """The CSV, written in chunks from views of the result, holds the library's numbers exactly
    (repr round-trips) with the warnings in the first row only, across chunk boundaries."""
    from plate3dof.cli import common
    from plate3dof.outputs import OUTPUT_NAMES
    from plate3dof.scenarios import lab_plate
    from plate3dof.simulate import simulate_exact, time_grid

    monkeypatch.setattr(common, "CSV_CHUNK", 7)     # many chunks, a short last one
    t = time_grid(0.1, 1e-3)
    h = np.zeros((len(t), 4))
    h[:, 0] = 0.01
    res = simulate_exact(lab_plate("M0"), h, np.zeros_like(h), 1e-3)
    cols = {"time": res.t, **{n: res.y[:, i] for i, n in enumerate(OUTPUT_NAMES)}}
    path = common._write_csv(tmp_path / "r.csv", cols, "flag: text")
    with path.open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time", *OUTPUT_NAMES, "warnings"]
    assert len(rows) == len(t) + 1
    data = np.array([[float(v) for v in r[:-1]] for r in rows[1:]])
    assert np.array_equal(data[:, 0], res.t)
    assert np.array_equal(data[:, 1:], res.y)
    assert [r[-1] for r in rows[1:]] == ["flag: text"] + [""] * (len(t) - 1)
