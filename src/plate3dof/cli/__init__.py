"""The `plate3dof` command line: build, run, sweep, modes, plot, ride. One module a command
(plate3dof.cli.build, .run, .sweep, .modes, .plot, .ride), each adding its own parser over the
library functions that do the work; the helpers they share are plate3dof.cli.common.

Each command has --help. An error ends the command with one line on stderr, naming what was
wrong, and no traceback. One exit-status rule (docs/cli.md): 2 when the command refuses what it
was given (an option, a value, a file name or a file's content) before any run, 1 when a run
it started fails, 130 when interrupted. A run the model cannot vouch for (plate3dof.validity)
prints one `warning:` line a flag on stderr and keeps the flag in its results table.
"""
from __future__ import annotations

import argparse
import sys
from typing import Sequence

# the shared helpers, by the names the commands and users knew here (cli.UsageError, ...)
from .common import (DEFAULT_BUILD, PROG, UsageError, _Parser, _assignments,  # noqa: F401
                     _base_plate, _one_line, _overrides, _params, _plate_args, _plate_columns,
                     _print_figures, _read_csv, _refused, _value, _warn_rows, _where, _write_csv)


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
