"""The long fuzz run of the native FMUs (issue 17): every model of FUZZ_MODELS, FMI 2 and 3,
through tests/fuzz/fmi_fuzz.c built with AddressSanitizer + UndefinedBehaviorSanitizer.

    PYTHONPATH=src python tests/fuzz/run_fuzz.py --sequences 100000 [--models plate ...]
        [--others 10000] [--seed 1] [--jobs 2]

--sequences for the plate, --others for every other model. Prints one markdown table row per
binary (the table in docs/native_hosts.md) and exits 1 if any run found something: a sanitizer
report, a call the standard forbids accepted, an Error that changed the instance, an unlogged
Error, a non-finite value read with OK, a lifecycle state off the table, a growing heap.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # tests/: fuzz_support

from fuzz_support import FUZZ_MODELS, build_fuzzer, counters, run, sanitizer_report  # noqa: E402

FINDINGS = ("forbidden", "changed", "unlogged", "nonfinite", "mismatch")


def one(model: str, version: int, n: int, seed: int, tmp: Path) -> tuple[str, bool]:
    exe = build_fuzzer(model, version, tmp / f"{model}{version}")
    t0 = time.perf_counter()
    r = run(exe, "fuzz", str(seed), str(n))
    wall = time.perf_counter() - t0
    c = counters(r.stdout)
    report = sanitizer_report(r.stderr)
    bad = bool(report) or r.returncode != 0 or any(c.get(k, 1) for k in FINDINGS)
    heap = f"{c.get('heap_first', 0)} / {c.get('heap_max', 0)} / {c.get('heap_last', 0)}"
    row = (f"| {model} | {version} | {c.get('sequences', 0):,} | {c.get('calls', 0):,} | "
           f"{c.get('errors', 0):,} | {c.get('deserialized', 0):,} ({c.get('forged_refused', 0):,} "
           f"refused) | {report or 0} | " + " | ".join(str(c.get(k, '?')) for k in FINDINGS) +
           f" | {heap} | {wall:.0f} s |")
    if bad:
        row += f"\n<!-- rc {r.returncode}: {r.stderr[-1500:]} -->"
    return row, bad


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequences", type=int, default=100_000)
    ap.add_argument("--others", type=int, default=10_000)
    ap.add_argument("--models", nargs="*", default=list(FUZZ_MODELS))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    print("| model | FMI | sequences | calls | errors | states deserialized (forged ones "
          "refused) | sanitizer reports | " + " | ".join(FINDINGS) +
          " | live heap first / max / last (bytes) | wall |")
    print("| --- " * (7 + len(FINDINGS) + 2) + "|")
    bad = False
    with tempfile.TemporaryDirectory(prefix="plate3dof_fuzz_") as tmp, \
            ThreadPoolExecutor(max_workers=a.jobs) as pool:
        jobs = [pool.submit(one, m, v, a.sequences if m == "plate" else a.others, a.seed,
                            Path(tmp)) for m in a.models for v in (2, 3)]
        for j in jobs:
            row, b = j.result()
            bad |= b
            print(row, flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
