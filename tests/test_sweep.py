"""Sweeps on a 2-worker LocalCluster: through the FMUs they give what running the FMU run by run
with fmpy's own master gives, and what the batch solver gives; a failed run keeps its row."""
import json
import math

import numpy as np
import pytest

from plate3dof import lab_plate
from plate3dof.batch import FIGURE_NAMES
from plate3dof.report import key_figures
from plate3dof.scenarios import EXCITATION_CASES
from plate3dof.sweep import (SweepError, find_plate_fmu, load_sweep, read_table, run_sweep,
                             sweep_from_dict, write_table)

STOP, DT = 0.3, 1e-3
FLOATS = [k for k in FIGURE_NAMES if k != "liftoff"]


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _sweep(method: str) -> dict:
    # 3 plates x 3 cases x 3 damper values = 27 runs; b2 = -1 (in the middle) is invalid
    return {"name": f"test_{method}", "method": method, "stop_time": STOP, "step_size": DT,
            "base": {"damped": True, "source": {"kind": "heaviside", "amplitude": 0.007}},
            "vary": {"plate": ["M0", "M3", "M5"], "b2": [150.0, -1.0, 400.0],
                     "source.case": ["E0", "E3", "E5"]}}


def _one_by_one_with_fmpy(fmu, row) -> dict:
    """The same run with fmpy.simulate_fmu: a fresh instance, fmpy's master, h held constant."""
    import fmpy

    p = lab_plate(row["plate"], row["damped"]).replace(b2=row["b2"])
    amp = 0.007 * np.asarray(EXCITATION_CASES[row["source.case"]])
    names = [f"h{j}" for j in range(1, 5)] + [f"dh{j}" for j in range(1, 5)]
    sig = np.array([(0.0, *amp, 0, 0, 0, 0), (1.0, *amp, 0, 0, 0, 0)],
                   dtype=[("time", float)] + [(n, float) for n in names])
    outs = ["w", "phi_x", "phi_y", "ddw"] + [f"{s}{j}" for s in ("Q", "unload") for j in range(1, 5)]
    res = fmpy.simulate_fmu(str(fmu), start_values=p.as_dict(), input=sig, stop_time=STOP,
                            step_size=DT, output_interval=DT, output=outs)
    assert len(res) == round(STOP / DT) + 1
    return key_figures(res)


def test_fmu_sweep_on_local_cluster_equals_runs_one_by_one(client, fmu_dir):
    sw = sweep_from_dict(_sweep("fmu"))
    rows = run_sweep(sw, client=client, fmu_dir=fmu_dir, chunk_size=4, progress=False)
    assert [r["run"] for r in rows] == list(range(27))
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(ok) == 18 and len(failed) == 9
    for r in failed:   # the FMU itself refused, in its own words, naming the parameter
        assert r["b2"] == -1.0
        assert "b2 = -1.0 breaks the rule: b2 >= 0" in r["error"], r["error"]
        assert all(r[k] is None for k in FIGURE_NAMES)
    fmu = find_plate_fmu(fmu_dir)
    for r in ok:
        ref = _one_by_one_with_fmpy(fmu, r)
        for k in FLOATS:
            assert math.isclose(r[k], ref[k], rel_tol=1e-12, abs_tol=1e-15), (r["run"], k, r[k], ref[k])
        assert r["liftoff"] == ref["liftoff"]
    # each worker instantiated its plate FMU once and reset it for every further run
    per_worker = client.run(lambda: {k: v[1] for k, v in
                                     __import__("plate3dof.sweep").sweep._SIMS.items()})
    counts = [n for sims in per_worker.values() for (plate, source), n in sims.items()
              if plate.endswith(fmu.name) and source.endswith("SourceHeaviside.fmu")]
    assert 1 <= len(counts) <= 2 and sum(counts) == 27, counts
    assert max(counts) > 1


def test_fmu_and_batch_sweeps_agree(client, fmu_dir):
    fmu_rows = run_sweep(sweep_from_dict(_sweep("fmu")), client=client, fmu_dir=fmu_dir,
                         progress=False)
    batch_rows = run_sweep(sweep_from_dict(_sweep("batch")), client=client, progress=False)
    assert [r["status"] for r in fmu_rows] == [r["status"] for r in batch_rows]
    lift = set()
    for a, b in zip(fmu_rows, batch_rows):
        if a["status"] != "ok":
            assert b["error"] == "parameter b2 = -1.0 breaks the rule: b2 >= 0"
            continue
        lift.add(b["liftoff"])
        assert a["liftoff"] == b["liftoff"]
        # a run that lifts is flagged, by either method alike: the support and its first time
        assert ("contact_tension: Q" in b["warnings"]) == b["liftoff"], b["warnings"]
        assert a["warnings"].split(" (for ")[0] == b["warnings"].split(" (for ")[0]
        for k in FLOATS:
            assert math.isclose(a[k], b[k], rel_tol=1e-11, abs_tol=1e-15), (a["run"], k)
    assert lift == {True, False}   # the excitation is chosen so that both outcomes occur


def test_random_road_through_source_fmus_equals_batch(client, fmu_dir):
    """ISO 8608 roads (two seeds, two speeds): plate and source FMUs in co-simulation against
    the batch solver on the library profile, with the support geometry taken from the plate."""
    d = {"stop_time": 0.3, "step_size": DT,
         "base": {"plate": "M3", "source": {"kind": "iso8608", "road_class": "D", "n_harmonics": 256}},
         "vary": {"source.seed": [0, 1], "source.v": [10.0, 25.0]}}
    fmu_rows = run_sweep(sweep_from_dict({**d, "method": "fmu"}), client=client, fmu_dir=fmu_dir,
                         progress=False)
    batch_rows = run_sweep(sweep_from_dict({**d, "method": "batch"}), client=client, progress=False)
    assert [r["status"] for r in fmu_rows] == ["ok"] * 4 == [r["status"] for r in batch_rows]
    for a, b in zip(fmu_rows, batch_rows):
        for k in FLOATS:
            assert math.isclose(a[k], b[k], rel_tol=1e-10), (a["run"], k, a[k], b[k])
    peaks = [r["peak_w"] for r in batch_rows]
    assert len(set(peaks)) == 4   # seeds and speeds give different roads


def test_random_sampling_is_reproducible_and_within_bounds():
    d = {"sampling": "random", "samples": 40, "seed": 3, "stop_time": 0.1,
         "base": {"source": {"kind": "iso8608", "road_class": "B"}},
         "vary": {"m": {"uniform": [40.0, 60.0]}, "k3": {"loguniform": [1e4, 4e4]},
                  "source.seed": {"integers": [0, 9]}, "plate": ["M0", "M1"],
                  "source.v": {"normal": [20.0, 2.0]}}}
    a, b = sweep_from_dict(d).runs(), sweep_from_dict(d).runs()
    assert a == b and len(a) == 40
    c = sweep_from_dict({**d, "seed": 4}).runs()
    assert a != c
    assert all(40 <= r["m"] <= 60 and 1e4 <= r["k3"] <= 4e4 for r in a)
    assert {r["source.seed"] for r in a} <= set(range(10)) and len({r["source.seed"] for r in a}) > 3
    assert {r["plate"] for r in a} == {"M0", "M1"}
    grid = sweep_from_dict({"vary": {"k1": {"linspace": [1e4, 3e4, 3]}, "plate": ["M0", "M2"]}}).runs()
    assert grid == [{"k1": k, "plate": p} for k in (1e4, 2e4, 3e4) for p in ("M0", "M2")]


@pytest.mark.parametrize("d, message", [
    ({"method": "cosim"}, "method = 'cosim'"),
    ({"stop_time": -1}, "stop_time = -1 breaks the rule"),
    ({"stop_time": 0.1, "step_size": 0.03}, "whole number of steps"),
    ({"vary": {"k9": [1.0]}}, "vary.k9: not something a sweep can vary"),
    ({"vary": {"k1": []}}, "vary.k1: the list of values is empty"),
    ({"vary": {"k1": {"uniform": [1, 2]}}}, "'uniform' is not allowed with sampling = 'grid'"),
    ({"sampling": "random", "vary": {"k1": [1.0]}}, "samples = 0 breaks the rule"),
    ({"base": {"source": {"kind": "sine"}}}, "base.source.kind = 'sine' unknown"),
    ({"base": {"params": {"q": 1.0}}}, "base.params.q: not a plate parameter"),
    ({"vary": {"source.amplitud": [1.0]}}, "source.amplitud: not a parameter of the 'heaviside' source"),
    ({"steps": 3}, "unknown key 'steps'"),
])
def test_bad_sweep_descriptions_are_named(d, message):
    with pytest.raises(SweepError, match=None) as e:
        sweep_from_dict(d, "s.toml")
    assert message in str(e.value), str(e.value)
    assert str(e.value).startswith("s.toml: ")


def test_sweep_files_and_the_table(tmp_path):
    (tmp_path / "bad.toml").write_text("method = [\n")
    with pytest.raises(SweepError, match="not valid TOML"):
        load_sweep(tmp_path / "bad.toml")
    with pytest.raises(SweepError, match="not found"):
        load_sweep(tmp_path / "missing.toml")
    d = {"stop_time": 0.2, "vary": {"k1": [2e4, -3.0], "source.case": ["E1", "E4"]}}
    (tmp_path / "s.json").write_text(json.dumps(d))
    (tmp_path / "s.toml").write_text('stop_time = 0.2\n[vary]\nk1 = [2e4, -3.0]\n'
                                     '"source.case" = ["E1", "E4"]\n')
    assert load_sweep(tmp_path / "s.json").runs() == load_sweep(tmp_path / "s.toml").runs()
    from plate3dof.sweep import run_batch_chunk
    sw = load_sweep(tmp_path / "s.toml")
    rows = run_batch_chunk(sw, list(enumerate(sw.runs())))
    files = write_table(rows, tmp_path / "out" / "table")
    assert [f.suffix for f in files] == [".csv", ".parquet"]
    back = read_table(files[0])
    assert [r["status"] for r in back] == ["ok", "ok", "failed", "failed"]
    # the file shows the tables' units (peak_w in mm, angles in mrad); read back in SI
    scale = {"peak_w": ("peak_w [mm]", 1e3), "peak_phi_x": ("peak_phi_x [mrad]", 1e3),
             "peak_phi_y": ("peak_phi_y [mrad]", 1e3), "min_Q": ("min_Q [N]", 1.0),
             "max_Q": ("max_Q [N]", 1.0), "max_unload": ("max_unload", 1.0),
             "liftoff": ("liftoff", 1.0), "rms_ddw": ("rms_ddw [m/s2]", 1.0)}
    for r, b in zip(rows, back):
        for k in FIGURE_NAMES:
            if r[k] is None:
                assert b[k] == "", k
            elif scale[k][1] == 1.0:
                assert b[k] == r[k], k                            # exact round trip
            else:
                assert math.isclose(b[k], r[k], rel_tol=4e-16), k  # one rounding of * 1e3 / 1e3
    import pyarrow.parquet as pq
    t = pq.read_table(files[1]).to_pylist()
    assert len(t) == len(rows)
    for r, row in zip(rows, t):
        for k in FIGURE_NAMES:
            head, f = scale[k]
            assert row[head] == (r[k] if r[k] is None or f == 1.0 else r[k] * f), k
        assert {k: row[k] for k in ("run", "status", "error", "k1")} == \
            {k: r[k] for k in ("run", "status", "error", "k1")}
        assert row["warnings"] == r["warnings"]
    assert back[2]["error"] == "parameter k1 = -3.0 breaks the rule: k1 >= 0"


def test_start_on_inputs_standing_on_a_wavy_track(client, fmu_dir):
    """A vehicle standing (v = 0) on a harmonic track with h(t0) != 0: started in equilibrium on
    its inputs it stays at rest (no acceleration at all); started on h = 0 it meets h(t0) as a
    step, and its response is the step response of that amplitude (closed form, paper eq. 11)."""
    from plate3dof import simulate_closed_form, time_grid
    from plate3dof.excitation import Excitation
    from plate3dof.profiles import SOURCES

    src = {"kind": "harmonic", "v": 0.0, "amplitude_left": 0.004, "amplitude_right": -0.003,
           "phase_left": 1.0, "phase_right": 0.4}
    d = {"stop_time": STOP, "step_size": DT, "base": {"plate": "M1", "source": src},
         "vary": {"start_on_inputs": [True, False]}}
    for method in ("batch", "fmu"):
        on, off = run_sweep(sweep_from_dict({**d, "method": method}), client=client,
                            fmu_dir=fmu_dir, progress=False)
        assert on["start_on_inputs"] is True and off["start_on_inputs"] is False
        assert on["rms_ddw"] <= 1e-12, (method, on["rms_ddw"])
        p = lab_plate("M1")
        h0 = SOURCES["harmonic"].build({**{k: v for k, v in src.items() if k != "kind"},
                                        **{k: getattr(p, k) for k in
                                                  ("lx1", "lx2", "lx3", "lx4", "ly1", "ly2", "ly3", "ly4")}}).h(0.0)
        ref = key_figures(simulate_closed_form(p, Excitation.heaviside(h0), time_grid(STOP, DT)))
        for k in FLOATS:
            assert math.isclose(off[k], ref[k], rel_tol=1e-9, abs_tol=1e-13), (method, k)


def test_example_sweep_files_load():
    from pathlib import Path

    files = sorted((Path(__file__).resolve().parents[1] / "examples").glob("sweep_*.toml"))
    assert len(files) >= 3
    for f in files:
        sw = load_sweep(f)
        assert len(sw.runs()) >= 20 and sw.name == f.stem.removeprefix("sweep_")


def test_cli_sweep_on_a_running_scheduler_by_address(client, fmu_dir, tmp_path):
    """`plate3dof sweep --scheduler ADDRESS` runs on that cluster's workers (their reused FMU
    co-simulations count the runs) and gives the figures of the runs one by one in-process."""
    import subprocess
    import sys
    from pathlib import Path

    from plate3dof.sweep import run_local

    def runs_on_workers() -> int:
        per = client.run(lambda: sum(v[1] for v in __import__("plate3dof.sweep").sweep._SIMS.values()))
        return sum(per.values())

    text = ('method = "fmu"\nstop_time = 0.2\nstep_size = 0.001\n[base]\nplate = "M4"\n'
            'source = { kind = "heaviside", case = "E2", amplitude = 0.005 }\n'
            '[vary]\nb3 = [100.0, 200.0, 300.0]\n"source.case" = ["E2", "E4"]\n')
    (tmp_path / "s.toml").write_text(text)
    before = runs_on_workers()
    exe = Path(sys.executable).with_name("plate3dof")
    r = subprocess.run([str(exe), "sweep", str(tmp_path / "s.toml"), "--scheduler",
                        client.scheduler.address, "--fmu-dir", str(fmu_dir), "--out",
                        str(tmp_path / "t.csv"), "--no-progress"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert runs_on_workers() - before == 6
    rows = read_table(tmp_path / "t.csv")
    ref = run_local(load_sweep(tmp_path / "s.toml"), fmu_dir=fmu_dir)
    assert [x["status"] for x in rows] == ["ok"] * 6
    for a, b in zip(rows, ref):
        for k in FLOATS:
            assert math.isclose(a[k], b[k], rel_tol=1e-12, abs_tol=1e-15), k


def test_batch_solves_within_the_memory_bound(monkeypatch):
    """Split into one-run solves (a tiny memory bound), a chunk gives the same figures."""
    import plate3dof.sweep as sweep_mod
    from plate3dof.sweep import run_batch_chunk, runs_per_solve

    sw = sweep_from_dict({"stop_time": 0.2, "vary": {"plate": ["M1", "M2", "M4"], "b4": [0.0, 200.0]}})
    items = list(enumerate(sw.runs()))
    whole = run_batch_chunk(sw, items)
    assert runs_per_solve(201) > len(items)
    monkeypatch.setattr(sweep_mod, "BATCH_MEMORY", 1.0)
    assert runs_per_solve(201) == 1
    assert run_batch_chunk(sw, items) == whole


def test_find_plate_fmu_prefers_the_asked_plate_and_falls_back(fmu_dir, tmp_path):
    assert find_plate_fmu(fmu_dir).name == "Plate3dofNative2.fmu"
    assert find_plate_fmu(fmu_dir, prefer="pythonfmu").name == "Plate3dofPlate.fmu"
    only_py = tmp_path / "py"
    only_py.mkdir()
    (only_py / "Plate3dofPlate.fmu").symlink_to(fmu_dir / "Plate3dofPlate.fmu")
    assert find_plate_fmu(only_py).name == "Plate3dofPlate.fmu"
    with pytest.raises(ValueError, match="prefer = 'fast'"):
        find_plate_fmu(fmu_dir, prefer="fast")
    with pytest.raises(FileNotFoundError, match="no plate FMU"):
        find_plate_fmu(tmp_path)
