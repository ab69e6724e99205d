"""The benchmark script runs in quick mode (so it cannot rot). No assertion on speed: only that
every item ran and measured something, and that the batch solver and lsim agreed."""
import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_benchmark_quick_mode_runs(tmp_path, fmu_dir):
    out = tmp_path / "bench.json"
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick",
                        "--fmu-dir", str(fmu_dir), "--json", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(out.read_text())
    assert res["quick"] is True and res["machine"]
    items = {i["number"]: i for i in res["items"]}
    assert sorted(items) == list(range(1, 15))
    for n, it in items.items():
        assert f"{n}. " in r.stdout
        assert it["ratio"] is not None and math.isfinite(it["ratio"]) and it["ratio"] > 0, it
    assert items[2]["values"]["deviation"] <= 1e-9           # same results as lsim
    assert items[2]["values"]["stats_deviation"] <= 1e-12    # statistics = the histories' own
    assert items[10]["values"]["grid_error"] < 1e-2            # the spectral grid resolves the PSDs
    assert items[1]["values"]["plate_us"] > 0 and items[3]["values"]["runs"] >= 8
    assert items[5]["values"]["copy_us"] > 0 and items[7]["values"]["steps"] > 0
    assert len(items[6]["values"]["pythonfmu_exit_statuses"]) >= 1
    assert items[13]["values"]["events"] == 4                  # the dipped joint's lift-offs ran
    assert items[14]["values"]["rail_us"] > 0 and items[14]["values"]["obstacles_us"] > 0
    assert "Performance" not in r.stdout   # quick mode leaves the README alone unless asked
