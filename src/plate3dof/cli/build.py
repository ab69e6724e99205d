"""`plate3dof build`: the FMUs (pythonfmu and native) and the SSP packages."""
from __future__ import annotations

import sys
from pathlib import Path

from .common import DEFAULT_BUILD, UsageError


# --- build ----------------------------------------------------------------------------------------
def cmd_build(args) -> int:
    from ..fmu_build.build import build_all

    out = Path(args.out)
    fmus = build_all(out / "fmu", Path(args.fmu_src) if args.fmu_src else None,
                     native=_native_platforms(args.native))
    for name, path in fmus.items():
        print(f"FMU  {name}: {path}")
    if args.no_ssp:
        return 0
    try:
        from ..cosim.ssp_packages import build_ssps
    except ImportError:
        print("SSP  (no SSP build available in plate3dof.cosim: skipped)", file=sys.stderr)
        return 0
    ssps = build_ssps(out / "fmu", out / "ssp")
    for name, path in (ssps.items() if isinstance(ssps, dict) else ((Path(p).stem, p) for p in ssps)):
        print(f"SSP  {name}: {path}")
    return 0


def _native_platforms(text: str) -> str | list[str] | None:
    """--native all | host | none | a comma-separated platform list (as build_native takes)."""
    from ..fmu_build.toolchain import TARGETS

    if text in ("all", "host"):
        return text
    if text == "none":
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in TARGETS]
    if unknown or not names:
        raise UsageError(f"--native {text!r}: use all, host, none or a comma-separated list of "
                         f"{', '.join(TARGETS)}")
    return names


def add_parser(sub) -> None:
    b = sub.add_parser("build", help="build the FMUs (and the SSP packages)",
                       description="Build every fmu_src/plate3dof_*.py, the source FMUs and the native (C) FMUs of "
                       "fmu_src/native into OUT/fmu and the SSP packages into OUT/ssp.")
    b.add_argument("--out", default=str(DEFAULT_BUILD), help="output folder (default build/)")
    b.add_argument("--fmu-src", help="folder of the FMU scripts (default: the project's fmu_src/; the "
                   "source FMUs' scripts are generated, whatever the folder)")
    b.add_argument("--native", default="all", metavar="all|host|none|PLATFORM,...",
                   help="native (C) FMUs for every platform (default), for this machine only, "
                   "none, or a comma-separated list (x86_64-linux, aarch64-linux, "
                   "x86_64-windows, x86_64-darwin, aarch64-darwin)")
    b.add_argument("--no-ssp", action="store_true", help="build the FMUs only")
    b.set_defaults(func=cmd_build)
