"""The `plate3dof` command line: build, run, sweep, modes, plot, ride. One module a command
(plate3dof.cli.build, .run, .sweep, .modes, .plot, .ride), each adding its own parser over the
library functions that do the work; the helpers they share live here.

Each command has --help. An error ends the command with one line on stderr, naming what was
wrong, and no traceback. One exit-status rule (docs/cli.md): 2 when the command refuses what it
was given (an option, a value, a file name or a file's content) before any run, 1 when a run
it started fails, 130 when interrupted. A run the model cannot vouch for (plate3dof.validity)
prints one `warning:` line a flag on stderr and keeps the flag in its results table.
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
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    with path.open("w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(names + ["warnings"])
        wr.writerows([[repr(float(v)) for v in row] + [warnings if i == 0 else ""]
                      for i, row in enumerate(data)])
    return path


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"results file {str(path)!r} not found")
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty file")
    return rows[0], rows[1:]


def _print_figures(figs: dict) -> None:
    """Key figures in the units of the tables and plots (report.TABLE_UNITS: peak_w in mm,
    angles in mrad, loads in N), so one quantity reads the same everywhere."""
    from ..report import TABLE_UNITS

    for k, v in figs.items():
        unit, scale = TABLE_UNITS.get(k, ("", 1.0))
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


# --- the parser ---
def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog=PROG, description="3-DOF rigid plate on four spring-damper supports: build "
                 "the FMUs and SSPs, run a scenario, sweep many, show modes, plot results.")
    from .. import __version__

    ap.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    import importlib

    for command in COMMANDS:   # each command module adds its own parser
        importlib.import_module(f"{__name__}.{command}").add_parser(sub)
    return ap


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


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    where = f"{PROG} {command}" if command in ("build", "run", "sweep", "modes", "plot", "ride") else PROG
    try:
        args = parser.parse_args(argv)
    except UsageError as e:
        print(f"{where}: error: {_one_line(e)} (see {where} --help)", file=sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"{where}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - the one clear line, no traceback
        if _refused(e):   # one rule for bad options and bad values alike: exit 2
            print(f"{where}: error: {_one_line(e)} (see {where} --help)", file=sys.stderr)
            return 2
        print(f"{where}: error: {_one_line(e)}", file=sys.stderr)
        return 1


COMMANDS = ("build", "run", "sweep", "modes", "plot", "ride")


def __getattr__(name: str):
    """The command modules, and their functions by their old names (cli.cmd_run,
    cli._plot_table, ...), imported on first use."""
    import importlib

    if name in COMMANDS:
        return importlib.import_module(f"{__name__}.{name}")
    for command in COMMANDS[:-1]:
        module = importlib.import_module(f"{__name__}.{command}")
        if name in vars(module):
            return vars(module)[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
