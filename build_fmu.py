#!/usr/bin/env python3
"""Build every FMU of the project (fmu_src/plate3dof_*.py, the generated source scripts, and
the native FMUs of fmu_src/native/ for every platform) into build/fmu/ (or --out DIR), then the
SSP packages into the sibling folder ssp/ (build/ssp/ by default)."""
from __future__ import annotations

import argparse
from pathlib import Path

from plate3dof.fmu_build.build import build_all
from plate3dof.paths import build_dir

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=build_dir() / "fmu",
                    help="output folder (default: build/fmu)")
    ap.add_argument("--native", default="all", choices=["all", "host", "none"],
                    help="native plate FMUs for all platforms (default), the host only, or none")
    args = ap.parse_args()
    for name, path in build_all(args.out, native=None if args.native == "none" else args.native).items():
        print(f"{name}: {path}")
    # the SSP packages (plate3dof.cosim.ssp_packages), packed with the FMUs just built
    from plate3dof.cosim.ssp_packages import build_ssps
    for path in build_ssps(args.out, args.out.parent / "ssp"):
        print(f"SSP: {path}")
