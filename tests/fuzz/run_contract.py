"""The contract fuzz campaign of issue 33: tests/fuzz/contract_fuzz.c (ASan + UBSan) against
the plate and the wheelsets, FMI 2 and 3, each built from its own sources/.

    PYTHONPATH=src python tests/fuzz/run_contract.py [--plate 100000] [--others 20000]
        [--chunk 5000] [--seed 1] [--jobs 2] [--log results.jsonl] [--models ...]

--plate sequences per FMI version for the plate, --others per FMU for every other model. Each
FMU's run is cut into chunks of --chunk sequences with seeds seed, seed + 1, ... (so a chunk is
reproducible alone: contract_fuzz SEED N TOL); every finished chunk is appended to --log as one
JSON line, and the table (one markdown row per FMU, the counters summed) is printed at the end.
Exit 1 if any chunk found something (a finding, a sanitizer report, a hung call).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # tests/: fuzz_support

from fuzz_support import (CONTRACT_MODELS, build_contract_fuzzer, counters, run,  # noqa: E402
                          sanitizer_report)

# one step against two half steps, steps without an event (the fuzzer loosens it to 1e-6 where a
# Boolean output changed over the step): the plate's exact stepper 1e-12 of each output's
# magnitude, the wheelsets' (wheel-rail stiffness 1e9 N/m: exponentials of large norm) 1e-10
SPLIT_TOL = {"plate": 1e-12, "plate_unilateral": 1e-12, "wheelset": 1e-10,
             "wheelset_spring": 1e-10, "wheelset_unilateral": 1e-10}
FINDINGS = ("forbidden", "refused", "changed", "unlogged", "nonfinite", "nominal",
            "deriv_mismatch", "set_get", "count_mismatch", "past_stop", "dirder",
            "dirder_refused", "dirder_refused_param", "adjoint", "split", "roundtrip",
            "cross_type", "tampered_accepted", "null_accepted", "null_n0_refused", "slow",
            "memory")
INFO = ("calls", "errors", "fd_checks", "fd_kinks_matched", "fd_kinks_skipped",
        "adjoint_checks", "splits", "roundtrips", "deserialized", "tampered_refused",
        "bytes_swept", "cross_type_refused", "null_checks", "long_steps", "zeno_refused")


def chunk(exe: Path, model: str, version: int, seed: int, n: int) -> dict:
    t0 = time.perf_counter()
    r = run(exe, str(seed), str(n), repr(SPLIT_TOL[model]))
    c = counters(r.stdout)
    return {"model": model, "version": version, "seed": seed, "n": n, "rc": r.returncode,
            "wall": time.perf_counter() - t0, "sanitizer": sanitizer_report(r.stderr),
            "counters": c, "stderr": r.stderr[-2000:] if r.returncode else ""}


def table(results: list[dict]) -> str:
    rows = ["| model | FMI | sequences | calls | errors | FD checks (kinks matched / skipped) "
            "| splits | round trips | states deserialized (tampered refused, bits swept) | "
            "NULL checks | long steps | Zeno-refused steps | sanitizer | hung | " +
            " | ".join(FINDINGS) + " | wall |",
            "| --- " * (14 + len(FINDINGS)) + "|"]
    keys = sorted({(r["model"], r["version"]) for r in results},
                  key=lambda k: (CONTRACT_MODELS.index(k[0]) if k[0] in CONTRACT_MODELS else 99, k[1]))
    for model, version in keys:
        rs = [r for r in results if (r["model"], r["version"]) == (model, version)]
        s = {k: sum(r["counters"].get(k, 0) for r in rs) for k in (*FINDINGS, *INFO, "sequences",
                                                                 "hung")}
        rows.append(
            f"| {model} | {version} | {s['sequences']:,} | {s['calls']:,} | {s['errors']:,} | "
            f"{s['fd_checks']:,} ({s['fd_kinks_matched']:,} / {s['fd_kinks_skipped']:,}) | "
            f"{s['splits']:,} | {s['roundtrips']:,} | {s['deserialized']:,} "
            f"({s['tampered_refused']:,}, {s['bytes_swept']:,}) | {s['null_checks']:,} | "
            f"{s['long_steps']:,} | {s['zeno_refused']:,} | {sum(1 for r in rs if r['sanitizer'])} | "
            f"{s['hung']} | " +
            " | ".join(f"{s[k]:,}" for k in FINDINGS) +
            f" | {sum(r['wall'] for r in rs):.0f} s |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plate", type=int, default=100_000)
    ap.add_argument("--others", type=int, default=20_000)
    ap.add_argument("--chunk", type=int, default=5_000)
    ap.add_argument("--models", nargs="*", default=list(CONTRACT_MODELS))
    ap.add_argument("--versions", nargs="*", type=int, default=[2, 3])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--log", type=Path, default=None)
    ap.add_argument("--build-dir", type=Path, default=None,
                    help="keep the programs here; with --reuse, run those already built")
    ap.add_argument("--reuse", action="store_true")
    a = ap.parse_args(argv)
    results = []
    with tempfile.TemporaryDirectory(prefix="plate3dof_contract_") as tmp:
        where = a.build_dir or Path(tmp)

        def exe_of(m: str, v: int) -> Path:
            built = where / f"{m}{v}" / f"contract_{m}_{v}"
            if a.reuse and built.exists():
                return built
            return build_contract_fuzzer(m, v, where / f"{m}{v}")
        exes = {(m, v): exe_of(m, v) for m in a.models for v in a.versions}
        jobs = []
        for (m, v), exe in exes.items():
            total = a.plate if m == "plate" else a.others
            starts = range(0, total, a.chunk)
            for i, start in enumerate(starts):
                # (the fraction of this FMU's run done before the chunk: the sort key)
                jobs.append((i / len(starts), exe, m, v, a.seed + i, min(a.chunk, total - start)))
        # in proportion over the FMUs: a campaign cut short has covered every FMU alike
        jobs = [j[1:] for j in sorted(jobs, key=lambda j: (j[0], j[2], j[3]))]
        with ThreadPoolExecutor(max_workers=a.jobs) as pool:
            for fut in as_completed([pool.submit(chunk, *j) for j in jobs]):
                res = fut.result()
                results.append(res)
                if a.log:
                    with a.log.open("a") as f:
                        f.write(json.dumps(res) + "\n")
                print(f"{res['model']} {res['version']} seed {res['seed']}: rc {res['rc']}, "
                      f"{res['wall']:.0f} s", file=sys.stderr, flush=True)
    print(table(results))
    bad = any(r["rc"] != 0 or r["sanitizer"] for r in results)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
