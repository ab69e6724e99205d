"""What the CLI's commands share: the usage error and its parser, NAME=VALUE values, the plate
options, the CSV tables, the warning lines and the one-line error text. Imported by plate3dof.cli
(main) and by every command module; it imports none of them, so the commands and the package
that registers them form no circle.
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

PROG = "plate3dof"
DEFAULT_BUILD = Path("build")


class UsageError(Exception):
    """Bad command-line usage (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, not argparse's usage block
        raise UsageError(message)


# --- helpers --------------------------------------------------------------------------------------
def _value(text: str) -> Any:
    """NAME=VALUE values: int, float, true/false, else the text itself."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def _assignments(items: Sequence[str] | None, what: str) -> dict[str, Any]:
    out = {}
    for item in items or ():
        name, sep, val = item.partition("=")
        if not sep or not name.strip():
            raise UsageError(f"{what} {item!r}: write NAME=VALUE")
        out[name.strip()] = _value(val)
    return out


def _plate_args(p: argparse.ArgumentParser) -> None:
    # defaults None: `run --ssp` can tell an option given from one left out
    p.add_argument("--plate", help="lab plate mass case M0..M5 of docs/model.md (default M0)")
    p.add_argument("--wagon", action="store_true", help="the two-axle railway wagon "
                   "(plate3dof.vehicles) instead of the lab plate; --set still applies")
    p.add_argument("--undamped", action="store_true", help="the plate without damping (b = 0)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a plate parameter, e.g. --set k1=25000 (repeatable)")


def _overrides(args) -> dict[str, float]:
    """--set NAME=VALUE, each a plate parameter and a real number."""
    from ..params import PARAMETER_NAMES, ParameterError

    overrides = _assignments(args.set, "--set")
    for name, v in overrides.items():
        if name not in PARAMETER_NAMES:
            raise UsageError(f"--set {name}: not a plate parameter (known: "
                             f"{', '.join(PARAMETER_NAMES)})")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise UsageError(f"--set: {ParameterError(name, v, 'must be a real number')}")
    return overrides


def _base_plate(args) -> dict[str, float] | None:
    """The named parameter set (--plate CASE or --wagon, damped unless --undamped), or None
    when neither is given."""
    from ..scenarios import MASS_CASES, lab_plate

    if getattr(args, "wagon", False):
        if args.plate:
            raise UsageError(f"--plate {args.plate} and --wagon: give one of them")
        from ..vehicles import wagon

        return wagon(damped=not args.undamped).as_dict()
    if args.plate is None and not args.undamped:
        return None
    plate = args.plate or "M0"
    if plate not in MASS_CASES:
        raise UsageError(f"--plate {plate!r}: use one of {', '.join(MASS_CASES)}")
    return lab_plate(plate, not args.undamped).as_dict()


def _params(args):
    from ..params import PlateParams
    from ..scenarios import lab_plate

    base = _base_plate(args) or lab_plate("M0").as_dict()
    return PlateParams.from_dict({**base, **_overrides(args)})


def _write_csv(path: Path, columns: dict[str, np.ndarray], warnings: str = "") -> Path:
    """A time series as CSV, numbers by repr, and a last column `warnings`: the run's flags
    (plate3dof.validity) in its first row, empty below (and empty throughout when none)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    arrays = [np.asarray(columns[n], dtype=float) for n in names]
    n_rows = len(arrays[0]) if arrays else 0
    with path.open("w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(names + ["warnings"])
        # CSV_CHUNK rows at a time: the text of a whole long run would take ~1 kB a point
        for start in range(0, n_rows, CSV_CHUNK):
            block = np.column_stack([a[start:start + CSV_CHUNK] for a in arrays])
            wr.writerows([[repr(float(v)) for v in row] + [warnings if start + i == 0 else ""]
                          for i, row in enumerate(block)])
    return path


CSV_CHUNK = 10_000   # rows of a CSV formatted at once (_write_csv): a few MB of text


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"results file {str(path)!r} not found")
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty file")
    return rows[0], rows[1:]


def _print_figures(figs: dict, units: dict | None = None) -> None:
    """Key figures in the units of the tables and plots (report.TABLE_UNITS: peak_w in mm,
    angles in mrad, loads in N; `units` adds others), so one quantity reads the same everywhere."""
    from ..report import TABLE_UNITS

    table_units = {**TABLE_UNITS, **(units or {})}
    for k, v in figs.items():
        unit, scale = table_units.get(k, ("", 1.0))
        print(f"{k:>12} = {v}" if isinstance(v, bool)
              else f"{k:>12} = {v * scale:.6g}" + (f" {unit}" if unit not in ("", "1") else ""))


def _where(args) -> str:
    return f"{PROG} {getattr(args, 'command', '') or ''}".strip()


# --- shared by the commands ---
def _warn_rows(rows: list[dict], where: str) -> None:
    """One warning line a kind of flag in a table of runs: how many runs, the first one's."""
    first: dict[str, tuple[int, str]] = {}
    count: dict[str, int] = {}
    for r in rows:
        for item in filter(None, str(r.get("warnings") or "").split(" | ")):
            code = item.partition(":")[0]
            count[code] = count.get(code, 0) + 1
            first.setdefault(code, (r.get("run", "?"), item))
    for code, (run, item) in first.items():
        print(f"{where}: warning: {count[code]} run(s) flagged {code} (see the 'warnings' "
              f"column; run {run}: {item.partition(': ')[2]})", file=sys.stderr)


# --- errors ---
def _one_line(e: BaseException) -> str:
    from ..params import ParameterError

    msg = str(e) if isinstance(e, (ParameterError, UsageError, FileNotFoundError, ValueError,
                                   RuntimeError)) and str(e) else f"{type(e).__name__}: {e}"
    return " ".join(msg.split())


def _refused(e: BaseException) -> bool:
    """Whether an error refuses what the user gave (exit 2): bad usage, a value breaking a
    rule (ParameterError, a sweep file's SweepError), a file that is not there. Anything else
    is a run that failed (exit 1)."""
    from ..params import ParameterError
    from ..sweep import SweepError

    return isinstance(e, (UsageError, ParameterError, SweepError, FileNotFoundError))


# --- tables ---
def _plate_columns(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray] | None:
    """The plate's output columns, with an SSP instance prefix ('plate.w') removed."""
    from ..outputs import OUTPUT_NAMES

    if all(n in columns for n in OUTPUT_NAMES):
        return {n: columns[n] for n in OUTPUT_NAMES}
    prefixes = {c.rpartition(".")[0] for c in columns if "." in c}
    for pre in sorted(prefixes):
        if all(f"{pre}.{n}" in columns for n in ("w", "w1", "w2", "w3", "w4")):
            return {n: columns[f"{pre}.{n}"] for n in OUTPUT_NAMES if f"{pre}.{n}" in columns}
    return None
