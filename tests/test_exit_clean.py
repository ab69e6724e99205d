"""Python scripts that ran the pythonfmu FMUs exit cleanly (issue 22).

The crash: pythonfmu 0.7.0 releases its interpreter state twice at process exit, once in the
C++ static destructors and once more from its library destructor function, in the freed block
(plate3dof.cosim.teardown, docs/fmus.md). The child is tests/exit_pattern.py: several pythonfmu
FMUs in one process through the project's master, instances reused and freed.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CHILD = ROOT / "tests" / "exit_pattern.py"
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="the teardown order is glibc's (Linux)")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), *filter(None, [env.get("PYTHONPATH")])])
    return env


def _child(fmu_dir: Path, *flags: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(CHILD), str(fmu_dir), *flags], env=_env(),
                          capture_output=True, text=True, timeout=600)


def test_the_first_binary_stays_loaded_and_its_state_is_released(fmu_dir):
    """The mechanism, read from memory, deterministic. After every instance was freed, fmpy has
    dlclosed every binary, yet the first pythonfmu binary loaded (SourceISO8608, which defines
    libstdc++'s unique symbols for the later ones and so became NODELETE) is still there. Without
    the release its static pyState still owns the control block, use count 1: exit() frees that
    block in the static destructors and pythonfmu's fini function then decrements the freed block
    (the abort at exit, about 1 in 100). With the project's release the pointer is empty before exit."""
    states = {}
    for flags in ((), ("--no-release",)):
        r = _child(fmu_dir, "--state", *flags)
        # without the release the child may abort at exit (after printing): the bug itself
        assert r.returncode == 0 or flags, r.stderr[-2000:]
        states[flags] = [json.loads(line) for line in r.stdout.splitlines()[1:]]
    kept = states[("--no-release",)]
    assert [Path(s["binary"]).name for s in kept] == ["SourceISO8608.so"]
    assert kept[0]["ctrl"] != 0 and kept[0]["use"] == 1
    assert kept[0]["ptr"] - kept[0]["ctrl"] == 16   # make_shared: the PyState right after its counts
    released = states[()]
    assert [Path(s["binary"]).name for s in released] == ["SourceISO8608.so"]
    assert released[0]["ptr"] == released[0]["ctrl"] == 0 and released[0]["use"] is None


#: child runs of the pattern in the suite: the deterministic check above is the proof; these
#: show the whole process exiting cleanly with the same results. The rate itself (0 of 500 with
#: the release, 3 of 500 without) is measured by benchmarks/exit_crash.py, 0.8 CPU-s a run.
CHILD_RUNS = 20


def test_the_crashing_pattern_exits_cleanly_in_child_processes(fmu_dir):
    """Child processes (two at a time), each the pattern that aborted at exit without the
    release in 6 of 600 runs ("corrupted double-linked list", exit status 134 = SIGABRT: 3 of a
    first 100, 3 of 500; docs/native_hosts.md). Every one must exit 0 and print the same results."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(lambda _: _child(fmu_dir), range(CHILD_RUNS)))
    bad = [(r.returncode, r.stderr.strip().splitlines()[-1:]) for r in runs if r.returncode != 0]
    assert bad == [], f"{len(bad)} of {CHILD_RUNS} exited abnormally: {bad[:5]}"
    outputs = {r.stdout for r in runs}
    assert len(outputs) == 1 and len(outputs.pop().split()) == 4


LIVE = """
import sys
from plate3dof.cosim.master import Cosimulation, plate_connections
from plate3dof.cosim.teardown import release_pythonfmu_binaries
d = sys.argv[1]
comp = {"source": (d + "/SourceHeaviside.fmu", {"case": 3, "amplitude": 0.01}),
        "plate": (d + "/Plate3dofPlate.fmu", {})}
sim = Cosimulation(comp, plate_connections())
before = sim.run(0.02, 1e-3)
released = release_pythonfmu_binaries()          # both instances alive
after = sim.run(0.02, 1e-3)                      # the same instances, reset and run again
with Cosimulation(comp, plate_connections()) as fresh:   # new instances after the release
    again = fresh.run(0.02, 1e-3)
print(len(released), before.tobytes() == after.tobytes() == again.tobytes(), flush=True)
# sim is left open: the atexit release runs with its instances alive
"""


def test_release_leaves_live_instances_usable(fmu_dir):
    """The release with instances alive: they run on bit for bit, new instances can be made,
    and the process exits 0 with instances never freed."""
    r = subprocess.run([sys.executable, "-c", LIVE, str(fmu_dir)], env=_env(),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["2", "True"]
