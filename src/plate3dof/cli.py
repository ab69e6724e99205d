"""The `plate3dof` command line: build, run, sweep, modes, plot.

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
    from .params import PARAMETER_NAMES, ParameterError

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
    from .scenarios import MASS_CASES, lab_plate

    if getattr(args, "wagon", False):
        if args.plate:
            raise UsageError(f"--plate {args.plate} and --wagon: give one of them")
        from .vehicles import wagon

        return wagon(damped=not args.undamped).as_dict()
    if args.plate is None and not args.undamped:
        return None
    plate = args.plate or "M0"
    if plate not in MASS_CASES:
        raise UsageError(f"--plate {plate!r}: use one of {', '.join(MASS_CASES)}")
    return lab_plate(plate, not args.undamped).as_dict()


def _params(args):
    from .params import PlateParams
    from .scenarios import lab_plate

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
    from .report import TABLE_UNITS

    for k, v in figs.items():
        unit, scale = TABLE_UNITS.get(k, ("", 1.0))
        print(f"{k:>12} = {v}" if isinstance(v, bool)
              else f"{k:>12} = {v * scale:.6g}" + (f" {unit}" if unit not in ("", "1") else ""))


def _where(args) -> str:
    return f"{PROG} {getattr(args, 'command', '') or ''}".strip()


# --- build ----------------------------------------------------------------------------------------
def cmd_build(args) -> int:
    from .cosim.build import build_all

    out = Path(args.out)
    fmus = build_all(out / "fmu", Path(args.fmu_src) if args.fmu_src else None,
                     native=_native_platforms(args.native))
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


def _native_platforms(text: str) -> str | list[str] | None:
    """--native all | host | none | a comma-separated platform list (as build_native takes)."""
    from .cosim.native import TARGETS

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


# --- run --------------------------------------------------------------------------------------------
# options of a scenario run (not of --ssp) and of an SSP run (not of a scenario), by dest; the
# plate options (--plate, --wagon, --undamped, --set) apply to both: to an SSP's plate instance
SCENARIO_OPTIONS = {"xA": "--xA", "yA": "--yA", "source": "--source", "source_set": "--source-set",
                    "start": "--start", "stop": "--stop", "dt": "--dt", "method": "--method",
                    "fmu_dir": "--fmu-dir"}
SSP_OPTIONS = {"variant": "--variant", "stop_ssp": "--stop-ssp", "dt_ssp": "--dt-ssp"}


def _refuse_options(args, options: dict[str, str], why: str) -> None:
    given = [flag for dest, flag in options.items() if getattr(args, dest) not in (None, False)]
    if given:
        raise UsageError(f"{', '.join(given)} {'does' if len(given) == 1 else 'do'} not apply {why}")


def cmd_run(args) -> int:
    from .validity import warn, warnings_cell

    if args.ssp:
        _refuse_options(args, SCENARIO_OPTIONS, "with --ssp (the package holds its own source "
                        "and experiment; use --variant, --stop-ssp, --dt-ssp, and --plate, "
                        "--wagon, --set for its plate)")
        columns, flags = _run_ssp(args)
    else:
        _refuse_options(args, SSP_OPTIONS, "without --ssp")
        columns, flags = _run_scenario(args)
    from .report import key_figures

    warn(flags, _where(args))
    plate_cols = _plate_columns(columns)
    if plate_cols is not None:
        _print_figures(key_figures(plate_cols))
    if args.out:
        print(f"wrote {_write_csv(Path(args.out), columns, warnings_cell(flags))}")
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
    plate = "two-axle wagon" if args.wagon else f"lab plate {args.plate or 'M0'}"
    return f"{plate} ({damping}{sets}); {kind} source ({src or 'defaults'})"


def _run_scenario(args) -> tuple[dict[str, np.ndarray], list]:
    from .simulate import simulate_exact, time_grid
    from .sweep import check_source, source_inputs, source_values
    from .params import check_point
    from .validity import (RUN_BYTES_PER_POINT, check_memory, check_steps, progress, run_flags)

    p = _params(args)
    xA, yA = check_point(0.0 if args.xA is None else args.xA, 0.0 if args.yA is None else args.yA)
    stop = 2.0 if args.stop is None else args.stop
    dt = 1e-3 if args.dt is None else args.dt
    method, start = args.method or "library", args.start or "auto"
    kind = args.source or "heaviside"
    # the source's own defaults (profiles.SOURCES) for whatever --source-set leaves out
    src = {"kind": kind, **_assignments(args.source_set, "--source-set")}
    check_source(src, "source")
    n = check_steps(stop, dt, stop_name="--stop", dt_name="--dt")
    check_memory(n + 1, RUN_BYTES_PER_POINT, stop=stop, dt=dt, stop_name="--stop", dt_name="--dt")
    t = time_grid(stop, dt)
    # as in sweeps: the paper's step acts at t0, a track profile starts in equilibrium on itself
    on_inputs = start == "inputs" or (start == "auto" and src["kind"] != "heaviside")
    h, dh = source_inputs(src, p.as_dict(), t)
    flags = run_flags(p, dt, stop, kind, h, on_inputs)
    if method == "library":
        from .stepper import ExactStepper

        state = ExactStepper(p).on_inputs(h[0]) if on_inputs else None
        bar = progress(len(t), desc="run")
        try:
            res = simulate_exact(p, h, dh, dt, state=state, xA=xA, yA=yA, progress=bar.update)
        finally:
            bar.close()
        cols = {n: res.as_structured()[n] for n in res.as_structured().dtype.names}
        cols.update({f"h{j}": h[:, j - 1] for j in range(1, 5)})
        return cols, flags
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
    return ({"time": res["time"], **{n.partition(".")[2]: res[n] for n in res.dtype.names[1:]}},
            flags)


def _run_ssp(args) -> tuple[dict[str, np.ndarray], list]:
    """An SSP package: its variant (a parameter set by name), its experiment unless overridden,
    and for its plate instance the named plate (--plate, --wagon) and --set overrides. The plate
    the run will use is validated and flagged before the FMUs start."""
    from .cosim.ssp import resolve, run_ssp
    from .params import PARAMETER_NAMES, PlateParams
    from .validity import RUN_BYTES_PER_POINT, check_memory, check_steps, run_flags

    path = Path(args.ssp)
    if not path.is_file():
        raise FileNotFoundError(f"SSP file {str(path)!r} not found")
    r = resolve(path, args.variant)
    plate = _base_plate(args) or {}
    overrides = {**plate, **_overrides(args)}
    flags = []
    start_values = None
    instance = next((n for n in r.components if set(PARAMETER_NAMES) <= set(r.components[n][1])),
                    "plate" if "plate" in r.components else None)
    if overrides and instance is None:
        raise UsageError(f"--plate, --wagon, --set: {path.name} has no plate instance to set")
    stop = args.stop_ssp if args.stop_ssp is not None else r.stop_time
    dt = args.dt_ssp if args.dt_ssp is not None else r.step_size
    if stop is not None and dt is not None:
        n = check_steps(stop, dt, r.start_time, stop_name="--stop-ssp", dt_name="--dt-ssp")
        check_memory(n + 1, RUN_BYTES_PER_POINT, stop=stop, dt=dt, stop_name="--stop-ssp",
                     dt_name="--dt-ssp")
    if instance is not None:
        from .variables import PLATE_VARIABLES

        # what the plate FMU will run with: its own defaults, the SSP's bindings, the overrides
        defaults = {v.name: v.start for v in PLATE_VARIABLES if v.name in PARAMETER_NAMES}
        bound = {k: v for k, v in r.components[instance][1].items() if k in PARAMETER_NAMES}
        p = PlateParams.from_dict({**defaults, **bound, **overrides})
        if stop is not None and dt is not None:
            flags = run_flags(p, dt, stop - r.start_time)
        if overrides:
            start_values = {instance: overrides}
    res = run_ssp(path, args.variant, stop_time=args.stop_ssp, step_size=args.dt_ssp,
                  start_values=start_values)
    return {n: res[n] for n in res.dtype.names}, flags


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
    from .validity import static_load_flags, warn

    warn(static_load_flags(p), _where(args))
    return 0


# --- plot -------------------------------------------------------------------------------------------
def cmd_plot(args) -> int:
    header, data = _read_csv(Path(args.file))
    out = Path(args.out) if args.out else Path(args.file).with_suffix(".png")
    if "time" not in header:   # a table of runs: a sweep, the paper matrix, a ride table
        print(f"wrote {_plot_table(header, data, out, args.x, args.title, args.file)}")
        return 0
    try:
        columns = {h: np.array([float(r[i]) for r in data]) for i, h in enumerate(header)
                   if h != "warnings"}
    except ValueError as e:
        raise UsageError(f"{args.file}: a time series needs numbers in every cell ({e})") from None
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
    title = title or "vertical displacement of the gravity centre T and of the supports"
    path = plot_supports(t, {"": cols}, out, title)       # the title once, above both panels
    J = [j for j in range(1, 5) if f"Q{j}" in cols]
    panels = [[("wheel load [N]", [(f"Q{j}", cols[f"Q{j}"]) for j in J]
                + [("Q = 0 (lift-off)", np.zeros_like(t), "ref")])]]
    if all(f"unload{j}" in cols for j in J):
        panels.append([("unloading dQ/Q0 [-]", [(f"dQ{j}/Q0_{j}", cols[f"unload{j}"]) for j in J])])
    second = plot_panels(t, panels, path.with_name(path.stem + "_loads" + path.suffix), title)
    return [path, second]


# columns of a results table that are results (plotted on y), by name without the unit
RESULT_COLUMNS = ("peak_w", "peak_phi_x", "peak_phi_y", "min_Q", "max_Q", "max_unload",
                  "rms_ddw", "rms_ddwA", "a_w_Wk", "a_w_Wb", "a_v", "N_MV_z", "rms_unload",
                  "expected_max_unload", "P_unload_gt_limit", "P_in_duration", "utilisation",
                  "peak_unload1", "peak_unload2", "peak_unload3", "peak_unload4")
NOT_INPUTS = {"run", "status", "error", "warnings", "liftoff", "max_rel_dev", "worst_wheel",
              "comfort", "passes", "description", "source"}


def _plot_table(header: list[str], data: list[list[str]], out: Path, x: str | None,
                title: str | None, file: str | Path = "table") -> Path:
    """Results of a table of runs (a sweep table, the paper matrix's results.csv, a ride or
    wagon table) against one varied column, one panel a result column, in the table's own
    units. Runs that differ in another varied column are separate series (each its colour,
    marker and legend entry); failed runs are left out; lift-off and flagged runs are marked.
    A table without a numeric varied column puts its runs side by side, labelled."""
    from .report import TABLE_UNITS
    from .report import header as with_unit      # `header` here is the table's header row

    name = {h: h.split(" [")[0] for h in header}
    rows = [dict(zip(header, r)) for r in data]
    if "status" in header:
        rows = [r for r in rows if r.get("status") == "ok"]
    if not rows:
        raise UsageError(f"{file}: the table has no successful run to plot")

    def numeric(col: str) -> bool:
        try:
            [float(r[col]) for r in rows]
            return True
        except (ValueError, KeyError, TypeError):
            return False

    ys = [h for h in header if name[h] in RESULT_COLUMNS and numeric(h)]
    if not ys:
        raise UsageError(f"{file}: neither a time series (no 'time' column) nor a table of runs "
                         f"(no result column such as peak_w or a_w_Wk)")
    varying = [h for h in header if h not in ys and name[h] not in NOT_INPUTS
               and len({r[h] for r in rows}) > 1]
    if x is not None:
        match = [h for h in header if x in (h, name[h])]
        if not match:
            raise UsageError(f"--x {x!r}: no such column (columns: {', '.join(header)})")
        x = match[0]
        if not numeric(x):
            raise UsageError(f"--x {x!r}: the column is not numeric")
    else:
        x = next((h for h in varying if numeric(h)), None)
    label_of = "run" if "run" in header else None
    groups: dict[tuple, list[dict]] = {}
    others = [h for h in varying if h != x] if x is not None else []
    for r in rows:
        groups.setdefault(tuple(r[h] for h in others), []).append(r)
    # the legend names a series by its first varied columns (the sweep's own, in its order)
    shown = others[:2]

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(ys)
    width = 7.5 if x is not None else max(7.5, 0.16 * len(rows) + 2)
    fig, axes = plt.subplots(n, 1, figsize=(width, 1.9 * n + 1.0), sharex=True, squeeze=False,
                             layout="constrained")
    axes = axes[:, 0]
    markers = "osD^v<>Pp*hX"
    position = {id(r): i for i, r in enumerate(rows)}
    for ax, col in zip(axes, ys):
        unit, scale = TABLE_UNITS.get(col, ("", 1.0)) if col == name[col] else ("", 1.0)
        for g, (key, rr) in enumerate(groups.items()):
            xs = (np.array([float(r[x]) for r in rr]) if x is not None
                  else np.array([position[id(r)] for r in rr], dtype=float))
            vals = np.array([float(r[col]) for r in rr]) * scale
            order = np.argsort(xs, kind="stable")
            label = (", ".join(f"{h}={r0}" for h, r0 in zip(others, key) if h in shown)
                     or "runs")
            ax.plot(xs[order], vals[order], marker=markers[g % len(markers)], ms=4,
                    ls="-" if x is not None and len(rr) > 1 else "none", lw=0.9,
                    color=f"C{g % 10}", label=label)
            lift = np.array([r.get("liftoff") == "True" for r in rr])
            flagged = np.array([bool(r.get("warnings")) for r in rr])
            if lift.any():
                ax.plot(xs[lift], vals[lift], "x", color="k", ms=7, mew=1.2,
                        label="lift-off (some Q < 0)" if g == 0 or "lift-off (some Q < 0)"
                        not in ax.get_legend_handles_labels()[1] else None)
            if flagged.any():
                ax.plot(xs[flagged], vals[flagged], "s", mfc="none", color="k", ms=9,
                        label="flagged (see the warnings column)"
                        if "flagged (see the warnings column)"
                        not in ax.get_legend_handles_labels()[1] else None)
        ax.set_ylabel(with_unit(col, unit) if unit else col, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                   title=", ".join(shown) if len(groups) > 1 else None, title_fontsize=7)
    from .params import PARAMETER_NAMES, parameter_meta

    if x is not None:
        axes[-1].set_xlabel(with_unit(x, parameter_meta(x)["unit"]) if x in PARAMETER_NAMES
                            else x)
    else:
        labels = [str(r[label_of]) if label_of else str(i) for i, r in enumerate(rows)]
        axes[-1].set_xticks(range(len(rows)), labels, rotation=90, fontsize=6)
    fig.suptitle(title or (f"results against {x}" if x is not None else "results of each run"))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


# --- the parser ----------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog=PROG, description="3-DOF rigid plate on four spring-damper supports: build "
                 "the FMUs and SSPs, run a scenario, sweep many, show modes, plot results.")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    b = sub.add_parser("build", help="build the FMUs (and the SSP packages)",
                       description="Build every fmu_src/plate3dof_*.py and the native (C) FMUs of "
                       "fmu_src/native into OUT/fmu and the SSP packages into OUT/ssp.")
    b.add_argument("--out", default=str(DEFAULT_BUILD), help="output folder (default build/)")
    b.add_argument("--fmu-src", help="folder of the FMU scripts (default: the project's fmu_src/)")
    b.add_argument("--native", default="all", metavar="all|host|none|PLATFORM,...",
                   help="native (C) FMUs for every platform (default), for this machine only, "
                   "none, or a comma-separated list (x86_64-linux, aarch64-linux, "
                   "x86_64-windows, x86_64-darwin, aarch64-darwin)")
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
    r.add_argument("--ssp", help="run this .ssp package instead (its own source and "
                   "experiment: the scenario options above are refused with it; --plate, "
                   "--wagon, --undamped and --set set its plate instance)")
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


def _refused(e: BaseException) -> bool:
    """Whether an error refuses what the user gave (exit 2): bad usage, a value breaking a
    rule (ParameterError, a sweep file's SweepError), a file that is not there. Anything else
    is a run that failed (exit 1)."""
    from .params import ParameterError
    from .sweep import SweepError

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


if __name__ == "__main__":
    sys.exit(main())
