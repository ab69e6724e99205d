"""`plate3dof sweep`: a sweep file on Dask, one table."""
from __future__ import annotations

import sys
from pathlib import Path

from .common import DEFAULT_BUILD, PROG, UsageError, _warn_rows, _where, _one_line


# --- sweep -----------------------------------------------------------------------------------------
def cmd_sweep(args) -> int:
    from ..sweep import load_sweep, run_sweep, summary, write_table

    sw = load_sweep(args.file)
    fmu_dir = None
    if sw.method == "fmu":
        fmu_dir = Path(args.fmu_dir)
        if not fmu_dir.is_dir():
            raise FileNotFoundError(f"FMU folder {str(fmu_dir)!r} not found: run `{PROG} build` "
                                    f"or give --fmu-dir")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: needs at least 1")
    rows = run_sweep(sw, scheduler=args.scheduler, n_workers=args.workers, fmu_dir=fmu_dir,
                     chunk_size=args.chunk_size, progress=not args.no_progress)
    out = Path(args.out) if args.out else Path("out") / f"{sw.name}.csv"
    files = write_table(rows, out)
    _warn_rows(rows, _where(args))
    print(summary(rows))
    for f in files:
        print(f"wrote {f}")
    failed = sum(r["status"] != "ok" for r in rows)
    if failed == len(rows):   # nothing to show for it: an error, with the first run's reason
        print(f"{PROG} sweep: error: no run succeeded ({failed} failed; run 0: "
              f"{_one_line(RuntimeError(rows[0]['error']))})", file=sys.stderr)
        return 1
    if failed:
        print(f"{failed} run(s) failed: see the 'error' column", file=sys.stderr)
    return 0


def add_parser(sub) -> None:
    s = sub.add_parser("sweep", help="run a sweep file on Dask (local or --scheduler ADDRESS)",
                       description="Run the sweep described in FILE (TOML or JSON; see "
                       "plate3dof.sweep) on a LocalCluster of worker processes, or on the Dask "
                       "scheduler at ADDRESS. Writes one table (CSV, and Parquet with pyarrow).")
    s.add_argument("file", help="sweep file (.toml or .json)")
    s.add_argument("--out", help="table path (default out/<sweep name>.csv)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://host:8786")
    s.add_argument("--workers", type=int, help="LocalCluster worker processes (default: CPU count)")
    s.add_argument("--chunk-size", type=int, help="runs per Dask task (default: ~4 tasks a worker)")
    s.add_argument("--fmu-dir", default=str(DEFAULT_BUILD / "fmu"),
                   help="folder of the built FMUs (method fmu; default build/fmu)")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_sweep)
