"""The `plate3dof` command line: build, run, sweep, modes, plot.

Each command has --help. An error ends the command with one line on stderr, naming what was
wrong, and a non-zero exit status (2 for bad usage, 1 for anything else); no traceback.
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
    # defaults None: `run --ssp` can tell an option given from one left out (and refuse it)
    p.add_argument("--plate", help="lab plate mass case M0..M5 of docs/model.md (default M0)")
    p.add_argument("--undamped", action="store_true", help="the lab plate without damping (b = 0)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a plate parameter, e.g. --set k1=25000 (repeatable)")


def _params(args):
    from .scenarios import MASS_CASES, lab_plate
    from .params import PlateParams

    from .params import PARAMETER_NAMES, ParameterError

    plate = args.plate or "M0"
    if plate not in MASS_CASES:
        raise UsageError(f"--plate {plate!r}: use one of {', '.join(MASS_CASES)}")
    overrides = _assignments(args.set, "--set")
    for name, v in overrides.items():   # a word where a number belongs is bad usage (exit 2)
        if name not in PARAMETER_NAMES:
            raise UsageError(f"--set {name}: not a plate parameter (known: "
                             f"{', '.join(PARAMETER_NAMES)})")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise UsageError(f"--set: {ParameterError(name, v, 'must be a real number')}")
    return PlateParams.from_dict({**lab_plate(plate, not args.undamped).as_dict(), **overrides})


def _write_csv(path: Path, columns: dict[str, np.ndarray]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    with path.open("w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(names)
        wr.writerows([[repr(float(v)) for v in row] for row in data])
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
    from .report import KEY_UNITS

    for k, v in figs.items():   # SI units; unitless figures bare
        unit = KEY_UNITS.get(k, "")
        print(f"{k:>12} = {v}" if isinstance(v, bool)
              else f"{k:>12} = {v:.6g}" + (f" {unit}" if unit not in ("", "1") else ""))


# --- build ----------------------------------------------------------------------------------------
def cmd_build(args) -> int:
    from .cosim.build import build_all

    out = Path(args.out)
    fmus = build_all(out / "fmu", Path(args.fmu_src) if args.fmu_src else None,
                     native=None if args.native == "none" else args.native)
    for name, path in fmus.items():
        print(f"FMU  {name}: {path}")
    if args.no_ssp:
        return 0
    try:
        from .cosim.ssp_packages import build_ssps
    except ImportError:
        print("SSP  (no SSP build available in plate3dof.cosim: skipped)", file=sys.stderr)
        return 0
    ssps = build_ssps(out / "fmu", out / "ssp")
    for name, path in (ssps.items() if isinstance(ssps, dict) else ((Path(p).stem, p) for p in ssps)):
        print(f"SSP  {name}: {path}")
    return 0


# --- run --------------------------------------------------------------------------------------------
# options of a scenario run (not of --ssp) and of an SSP run (not of a scenario), by dest
SCENARIO_OPTIONS = {"plate": "--plate", "undamped": "--undamped", "set": "--set", "xA": "--xA",
                    "yA": "--yA", "source": "--source", "source_set": "--source-set",
                    "start": "--start", "stop": "--stop", "dt": "--dt", "method": "--method",
                    "fmu_dir": "--fmu-dir"}
SSP_OPTIONS = {"variant": "--variant", "stop_ssp": "--stop-ssp", "dt_ssp": "--dt-ssp"}


def _refuse_options(args, options: dict[str, str], why: str) -> None:
    given = [flag for dest, flag in options.items() if getattr(args, dest) not in (None, False)]
    if given:
        raise UsageError(f"{', '.join(given)} {'does' if len(given) == 1 else 'do'} not apply {why}")


def cmd_run(args) -> int:
    if args.ssp:
        _refuse_options(args, SCENARIO_OPTIONS, "with --ssp (the package holds its own plate, "
                        "source and experiment; use --variant, --stop-ssp, --dt-ssp)")
        columns = _run_ssp(args)
    else:
        _refuse_options(args, SSP_OPTIONS, "without --ssp")
        columns = _run_scenario(args)
    from .report import key_figures

    plate_cols = _plate_columns(columns)
    if plate_cols is not None:
        _print_figures(key_figures(plate_cols))
    if args.out:
        print(f"wrote {_write_csv(Path(args.out), columns)}")
    if args.plot:
        for path in _plot_series(columns, Path(args.plot), args.title or _run_title(args)):
            print(f"wrote {path}")
    return 0


def _run_title(args) -> str:
    """What a run plot shows: the case and the amplitude (or the SSP and its variant)."""
    if args.ssp:
        return f"{Path(args.ssp).name}, variant {args.variant or 'SystemStructure.ssd'}"
    from .profiles import CASES, SOURCES

    kind = args.source or "heaviside"
    given = _assignments(args.source_set, "--source-set")
    if kind == "heaviside":   # case and amplitude always named, the source's defaults if not set
        d = SOURCES[kind].defaults()
        given = {"case": CASES[d["case"]], "amplitude": d["amplitude"], **given}
    units = {v.name: v.unit for v in SOURCES[kind].parameters}
    src = ", ".join(f"{k}={v}" + (f" {units[k]}" if units.get(k) not in (None, "", "1") else "")
                    for k, v in given.items())
    damping = "undamped" if args.undamped else "damped"
    sets = "".join(f", {s}" for s in args.set or ())
    return f"lab plate {args.plate or 'M0'} ({damping}{sets}); {kind} source ({src or 'defaults'})"


def _run_scenario(args) -> dict[str, np.ndarray]:
    from .simulate import simulate_exact, time_grid
    from .sweep import check_source, source_inputs, source_values

    from .params import check_point

    p = _params(args)
    xA, yA = check_point(0.0 if args.xA is None else args.xA, 0.0 if args.yA is None else args.yA)
    stop = 2.0 if args.stop is None else args.stop
    dt = 1e-3 if args.dt is None else args.dt
    method, start = args.method or "library", args.start or "auto"
    kind = args.source or "heaviside"
    # the source's own defaults (profiles.SOURCES) for whatever --source-set leaves out
    src = {"kind": kind, **_assignments(args.source_set, "--source-set")}
    check_source(src, "source")
    if not (dt > 0 and stop > 0 and math.isfinite(dt) and math.isfinite(stop)):
        raise UsageError(f"--stop {stop!r} and --dt {dt!r} must be finite and > 0")
    t = time_grid(stop, dt)
    # as in sweeps: the paper's step acts at t0, a track profile starts in equilibrium on itself
    on_inputs = start == "inputs" or (start == "auto" and src["kind"] != "heaviside")
    if method == "library":
        from .stepper import ExactStepper

        h, dh = source_inputs(src, p.as_dict(), t)
        state = ExactStepper(p).on_inputs(h[0]) if on_inputs else None
        res = simulate_exact(p, h, dh, dt, state=state, xA=xA, yA=yA)
        cols = {n: res.as_structured()[n] for n in res.as_structured().dtype.names}
        cols.update({f"h{j}": h[:, j - 1] for j in range(1, 5)})
        return cols
    from .cosim.master import run_plate_with_source
    from .outputs import OUTPUT_NAMES
    from .sweep import find_plate_fmu, find_source_fmu

    fmu_dir = Path(args.fmu_dir or DEFAULT_BUILD / "fmu")
    res = run_plate_with_source(find_source_fmu(fmu_dir, src["kind"]), find_plate_fmu(fmu_dir),
                                source_values(src, p.as_dict()),
                                {**p.as_dict(), "xA": xA, "yA": yA,
                                 "start_on_inputs": on_inputs},
                                stop_time=stop, step_size=dt,
                                outputs=[f"plate.{n}" for n in OUTPUT_NAMES]
                                + [f"source.h{j}" for j in range(1, 5)])
    return {"time": res["time"], **{n.partition(".")[2]: res[n] for n in res.dtype.names[1:]}}


def _run_ssp(args) -> dict[str, np.ndarray]:
    from .cosim.ssp import run_ssp

    path = Path(args.ssp)
    if not path.is_file():
        raise FileNotFoundError(f"SSP file {str(path)!r} not found")
    res = run_ssp(path, args.variant, stop_time=args.stop_ssp, step_size=args.dt_ssp)
    return {n: res[n] for n in res.dtype.names}


def _plate_columns(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray] | None:
    """The plate's output columns, with an SSP instance prefix ('plate.w') removed."""
    from .outputs import OUTPUT_NAMES

    if all(n in columns for n in OUTPUT_NAMES):
        return {n: columns[n] for n in OUTPUT_NAMES}
    prefixes = {c.rpartition(".")[0] for c in columns if "." in c}
    for pre in sorted(prefixes):
        if all(f"{pre}.{n}" in columns for n in ("w", "w1", "w2", "w3", "w4")):
            return {n: columns[f"{pre}.{n}"] for n in OUTPUT_NAMES if f"{pre}.{n}" in columns}
    return None


# --- sweep -----------------------------------------------------------------------------------------
def cmd_sweep(args) -> int:
    from .sweep import load_sweep, run_sweep, summary, write_table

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


# --- modes -----------------------------------------------------------------------------------------
def cmd_modes(args) -> int:
    from .model import PlateModel
    from .modes import modes

    p = _params(args)
    m = modes(p)
    print(m.table())
    print()
    print("mode shapes (q = w [m], phi_x [rad], phi_y [rad]; largest entry +1):")
    print(f"{'':>7}" + "".join(f"{f'mode {i + 1}':>11}" for i in range(3)))
    for d, name in enumerate(("w", "phi_x", "phi_y")):
        print(f"{name:>7}" + "".join(f"{m.shapes[d, i]:11.4f}" for i in range(3)))
    q0 = PlateModel(p).static_loads
    print()
    print("static loads Q0_j [N]: " + ", ".join(f"{q:.2f}" for q in q0))
    return 0


# --- plot -------------------------------------------------------------------------------------------
def cmd_plot(args) -> int:
    header, data = _read_csv(Path(args.file))
    out = Path(args.out) if args.out else Path(args.file).with_suffix(".png")
    if "status" in header:
        print(f"wrote {_plot_table(header, data, out, args.x, args.title)}")
        return 0
    if "time" not in header:
        raise ValueError(f"{args.file}: neither a time series (no 'time' column) nor a sweep "
                         f"table (no 'status' column)")
    try:
        columns = {h: np.array([float(r[i]) for r in data]) for i, h in enumerate(header)}
    except ValueError as e:
        raise ValueError(f"{args.file}: a time series needs numbers in every cell ({e})") from None
    for path in _plot_series(columns, out, args.title):
        print(f"wrote {path}")
    return 0


def _plot_series(columns: dict[str, np.ndarray], out: Path, title: str | None) -> list[Path]:
    """Paper figs. 3-6: w and w1..w4 [mm] with roll and pitch [mrad] beside them
    (report.plot_supports), and a second figure (<name>_loads.png) with the wheel loads [N]
    and the unloading dQ/Q0. Returns both files."""
    from .report import plot_panels, plot_supports

    cols = _plate_columns(columns)
    if cols is None or "time" not in columns:
        raise ValueError("no plate outputs (w, w1..w4) and time to plot")
    t = np.asarray(columns["time"], dtype=float)
    title = title or "vertical displacement of T and of the supports"
    path = plot_supports(t, {"": cols}, out, title)       # the title once, above both panels
    J = [j for j in range(1, 5) if f"Q{j}" in cols]
    panels = [[("wheel load [N]", [(f"Q{j}", cols[f"Q{j}"]) for j in J]
                + [("Q = 0 (lift-off)", np.zeros_like(t), "ref")])]]
    if all(f"unload{j}" in cols for j in J):
        panels.append([("unloading dQ/Q0 [-]", [(f"dQ{j}/Q0_{j}", cols[f"unload{j}"]) for j in J])])
    second = plot_panels(t, panels, path.with_name(path.stem + "_loads" + path.suffix), title)
    return [path, second]


def _plot_table(header: list[str], data: list[list[str]], out: Path, x: str | None,
                title: str | None) -> Path:
    """Key figures of a sweep table against one varied column (failed runs left out)."""
    from .report import KEY_FIGURES, KEY_UNITS
    from .report import header as with_unit      # `header` here is the table's header row

    rows = [dict(zip(header, r)) for r in data if dict(zip(header, r)).get("status") == "ok"]
    if not rows:
        raise ValueError("the table has no successful run to plot")

    def numeric(col: str) -> bool:
        try:
            [float(r[col]) for r in rows]
            return True
        except (ValueError, KeyError):
            return False

    if x is None:
        skip = {"run", "status", "error", *KEY_FIGURES}
        candidates = [c for c in header if c not in skip and numeric(c)
                      and len({r[c] for r in rows}) > 1]
        x = candidates[0] if candidates else "run"
    if x not in header:
        raise ValueError(f"--x {x!r}: no such column (columns: {', '.join(header)})")
    if not numeric(x):
        raise ValueError(f"--x {x!r}: the column is not numeric")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = np.array([float(r[x]) for r in rows])
    lift = np.array([r.get("liftoff") == "True" for r in rows])
    panels = [k for k in KEY_FIGURES if k != "liftoff" and k in header]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.0 * len(panels)), sharex=True)
    for ax, k in zip(np.atleast_1d(axes), panels):
        ys = np.array([float(r[k]) for r in rows])
        ax.plot(xs[~lift], ys[~lift], "o", ms=4, label="contact")
        if lift.any():
            ax.plot(xs[lift], ys[lift], "x", color="C3", ms=5, label="lift-off")
        ax.set_ylabel(with_unit(k, KEY_UNITS.get(k, "")), fontsize=8)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    from .params import PARAMETER_NAMES, parameter_meta

    np.atleast_1d(axes)[-1].set_xlabel(with_unit(x, parameter_meta(x)["unit"]) if x in PARAMETER_NAMES
                                       else x)
    fig.suptitle(title or f"key figures against {x}")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


# --- the parser ----------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog=PROG, description="3-DOF rigid plate on four spring-damper supports: build "
                 "the FMUs and SSPs, run a scenario, sweep many, show modes, plot results.")
    from . import __version__

    ap.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    b = sub.add_parser("build", help="build the FMUs (and the SSP packages)",
                       description="Build every fmu_src/plate3dof_*.py and the native (C) FMUs of "
                       "fmu_src/native into OUT/fmu and the SSP packages into OUT/ssp.")
    b.add_argument("--out", default=str(DEFAULT_BUILD), help="output folder (default build/)")
    b.add_argument("--fmu-src", help="folder of the FMU scripts (default: the project's fmu_src/)")
    b.add_argument("--native", default="all", choices=["all", "host", "none"],
                   help="native (C) FMUs for every platform (default), for this machine only, or none")
    b.add_argument("--no-ssp", action="store_true", help="build the FMUs only")
    b.set_defaults(func=cmd_build)

    r = sub.add_parser("run", help="run one scenario (or an .ssp), CSV out, optional plot",
                       description="Run one scenario with the library's exact stepper or through "
                       "the FMUs (plate + source) in co-simulation, or run an .ssp package. "
                       "Prints the key figures.")
    _plate_args(r)
    r.add_argument("--xA", type=float, help="x of the general point A from T [m] (default 0)")
    r.add_argument("--yA", type=float, help="y of the general point A from T [m] (default 0)")
    r.add_argument("--source", help="source kind (profiles.SOURCES): heaviside (the default; "
                   "case E0, 0.01 m unless set), obstacles, harmonic, iso8608, rail, csv")
    r.add_argument("--source-set", action="append", metavar="NAME=VALUE",
                   help="a source parameter, e.g. --source-set case=E3 (repeatable)")
    r.add_argument("--start", choices=("auto", "rest", "inputs"),
                   help="initial state: at rest on h = 0 (a step at t0 acts, as in the paper), or "
                   "at rest in equilibrium on h(t0); auto: rest for heaviside, inputs otherwise")
    r.add_argument("--stop", type=float, help="stop time [s] (default 2)")
    r.add_argument("--dt", type=float, help="communication step [s] (default 1e-3)")
    r.add_argument("--method", choices=("library", "fmu"),
                   help="library (default): exact stepper in-process; fmu: plate and source FMUs")
    r.add_argument("--fmu-dir", help="folder of the built FMUs (default build/fmu)")
    r.add_argument("--ssp", help="run this .ssp package instead (its own parameters and "
                   "experiment: the scenario options above are refused with it)")
    r.add_argument("--variant", help="SSP variant (an .ssd beside SystemStructure.ssd)")
    r.add_argument("--stop-ssp", type=float, dest="stop_ssp", help="override the SSP's stop time")
    r.add_argument("--dt-ssp", type=float, dest="dt_ssp", help="override the SSP's step size")
    r.add_argument("--out", help="write the time series to this CSV")
    r.add_argument("--plot", help="write paper-style figures (PNG) here: FILE.png (w, w1..w4, "
                   "roll, pitch) and FILE_loads.png (wheel loads, unloading); both are named")
    r.add_argument("--title", help="figure title")
    r.set_defaults(func=cmd_run)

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

    m = sub.add_parser("modes", help="natural frequencies, damping ratios, mode shapes",
                       description="Modal analysis of a parameter set: natural and damped "
                       "frequencies, damping ratios, kinetic-energy shares, mode shapes.")
    _plate_args(m)
    m.set_defaults(func=cmd_modes)

    p = sub.add_parser("plot", help="a results CSV to paper-style figures",
                       description="Plot a time series CSV (from `run`: w and w1..w4 against "
                       "time as in the paper's figs. 3-6, plus roll, pitch and wheel loads) or a "
                       "sweep table (key figures against a varied column).")
    p.add_argument("file", help="results CSV")
    p.add_argument("--out", help="figure path (default: the CSV's name with .png)")
    p.add_argument("--x", help="sweep table: the column on the x axis (default: the first varied one)")
    p.add_argument("--title", help="figure title")
    p.set_defaults(func=cmd_plot)
    from .ride_cli import add_parser as add_ride_parser
    add_ride_parser(sub, _plate_args)
    return ap


def _one_line(e: BaseException) -> str:
    from .params import ParameterError

    msg = str(e) if isinstance(e, (ParameterError, UsageError, FileNotFoundError, ValueError,
                                   RuntimeError)) and str(e) else f"{type(e).__name__}: {e}"
    return " ".join(msg.split())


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
    except UsageError as e:
        print(f"{where}: error: {_one_line(e)} (see {where} --help)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{where}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - the one clear line, no traceback
        print(f"{where}: error: {_one_line(e)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
