"""`plate3dof run`: one scenario (library or FMUs) or an .ssp package: key figures, CSV, plots."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .common import (DEFAULT_BUILD, UsageError, _assignments, _base_plate, _overrides, _params,
                     _plate_args, _plate_columns, _print_figures, _where, _write_csv)


# --- run --------------------------------------------------------------------------------------------
# options of a scenario run (not of --ssp) and of an SSP run (not of a scenario), by dest; the
# plate options (--plate, --wagon, --undamped, --set) apply to both: to an SSP's plate instance
SCENARIO_OPTIONS = {"xA": "--xA", "yA": "--yA", "source": "--source", "source_set": "--source-set",
                    "start": "--start", "stop": "--stop", "dt": "--dt", "method": "--method",
                    "fmu_dir": "--fmu-dir", "unilateral": "--unilateral"}
SSP_OPTIONS = {"variant": "--variant", "stop_ssp": "--stop-ssp", "dt_ssp": "--dt-ssp"}


def _refuse_options(args, options: dict[str, str], why: str) -> None:
    given = [flag for dest, flag in options.items() if getattr(args, dest) not in (None, False)]
    if given:
        raise UsageError(f"{', '.join(given)} {'does' if len(given) == 1 else 'do'} not apply {why}")


def cmd_run(args) -> int:
    from ..validity import warn, warnings_cell

    if args.ssp:
        _refuse_options(args, SCENARIO_OPTIONS, "with --ssp (the package holds its own source "
                        "and experiment; use --variant, --stop-ssp, --dt-ssp, and --plate, "
                        "--wagon, --set for its plate)")
        columns, flags = _run_ssp(args)
    else:
        _refuse_options(args, SSP_OPTIONS, "without --ssp")
        columns, flags = _run_scenario(args)
    from ..report import key_figures

    warn(flags, _where(args))
    plate_cols = _plate_columns(columns)
    if plate_cols is not None:
        figs, units = key_figures(plate_cols), None
        if "F1" in columns:   # --unilateral: what the contacts transmit, not the linear Q_j
            from ..unilateral import UNILATERAL_UNITS, unilateral_figures

            figs = {**{k: v for k, v in figs.items() if k not in LINEAR_FIGURES},
                    **unilateral_figures(columns)}
            units = UNILATERAL_UNITS
        _print_figures(figs, units)
    if args.out:
        print(f"wrote {_write_csv(Path(args.out), columns, warnings_cell(flags))}")
    if args.plot:
        from .plot import _plot_series

        for path in _plot_series(columns, Path(args.plot), args.title or _run_title(args)):
            print(f"wrote {path}")
    return 0


# key figures of the linear indicator Q_j that a unilateral run replaces by what its contacts
# transmit (unilateral.unilateral_figures)
LINEAR_FIGURES = ("min_Q", "max_Q", "max_unload", "liftoff")


def _run_title(args) -> str:
    """What a run plot shows: the case and the amplitude (or the SSP and its variant)."""
    if args.ssp:
        return f"{Path(args.ssp).name}, variant {args.variant or 'SystemStructure.ssd'}"
    from ..profiles import CASES, SOURCES

    kind = args.source or "heaviside"
    given = _assignments(args.source_set, "--source-set")
    if kind == "heaviside":   # case and amplitude always named, the source's defaults if not set
        d = SOURCES[kind].defaults()
        given = {"case": CASES[d["case"]], "amplitude": d["amplitude"], **given}
    if kind == "iso8608" and not args.wagon:
        from ..ride_cli import LAB_ROAD_CLASS

        given = {"road_class": LAB_ROAD_CLASS, **given}
    units = {v.name: v.unit for v in SOURCES[kind].parameters}
    src = ", ".join(f"{k}={v}" + (f" {units[k]}" if units.get(k) not in (None, "", "1") else "")
                    for k, v in given.items())
    damping = "undamped" if args.undamped else "damped"
    sets = "".join(f", {s}" for s in args.set or ())
    plate = "two-axle wagon" if args.wagon else f"lab plate {args.plate or 'M0'}"
    contacts = ", unilateral supports: lift-off modelled" if args.unilateral else ""
    return f"{plate} ({damping}{sets}{contacts}); {kind} source ({src or 'defaults'})"


def _run_scenario(args) -> tuple[dict[str, np.ndarray], list]:
    from ..simulate import simulate_exact, time_grid
    from ..sweep import check_source, source_profile, source_values
    from ..params import check_point
    from ..validity import (RUN_BASE_BYTES, RUN_BYTES_PER_POINT, check_memory, check_steps,
                            liftoff_flags, progress, run_flags, track_length_flags)

    p = _params(args)
    xA, yA = check_point(0.0 if args.xA is None else args.xA, 0.0 if args.yA is None else args.yA)
    stop = 2.0 if args.stop is None else args.stop
    dt = 1e-3 if args.dt is None else args.dt
    method, start = args.method or "library", args.start or "auto"
    kind = args.source or "heaviside"
    # the source's own defaults (profiles.SOURCES) for whatever --source-set leaves out
    src = {"kind": kind, **_assignments(args.source_set, "--source-set")}
    if kind == "iso8608" and not args.wagon:   # the lab plate's road, as on `ride`
        from ..ride_cli import LAB_ROAD_CLASS

        src = {"road_class": LAB_ROAD_CLASS, **src}
    check_source(src, "source")
    n = check_steps(stop, dt, stop_name="--stop", dt_name="--dt")
    check_memory(n + 1, RUN_BYTES_PER_POINT, stop=stop, dt=dt, stop_name="--stop", dt_name="--dt",
                 base=RUN_BASE_BYTES)
    t = time_grid(stop, dt)
    # as in sweeps: the paper's step acts at t0, a track profile starts in equilibrium on itself
    on_inputs = start == "inputs" or (start == "auto" and src["kind"] != "heaviside")
    profile = source_profile(src, p.as_dict())   # its parameters checked (docs/sources.md)
    h, dh = np.asarray(profile.h(t), dtype=float), np.asarray(profile.dh(t), dtype=float)
    flags = (run_flags(p, dt, stop, kind, h, on_inputs, unilateral=args.unilateral)
             + track_length_flags(profile, 0.0, stop))
    if method == "library":
        from ..stepper import ExactStepper

        state = ExactStepper(p).on_inputs(h[0]) if on_inputs else None
        bar = progress(len(t), desc="run")
        try:
            res = simulate_exact(p, h, dh, dt, state=state, xA=xA, yA=yA, progress=bar.update,
                                 unilateral=args.unilateral)
        finally:
            bar.close()
        for e in res.events:     # --unilateral: supports that lift off (docs/liftoff.md)
            print(f"event: {e}")
        # views of the result's arrays, in as_structured's order (time, the outputs, the
        # unilateral extras): no copy of the run's histories (validity.RUN_BYTES_PER_POINT)
        from ..outputs import OUTPUT_NAMES

        cols = {"time": res.t, **{n: res.y[:, i] for i, n in enumerate(OUTPUT_NAMES)},
                **res.extra, **{f"h{j}": h[:, j - 1] for j in range(1, 5)}}
        return cols, flags + liftoff_flags(cols, res.t, args.unilateral)
    from ..cosim.master import run_plate_with_source
    from ..outputs import OUTPUT_NAMES
    from ..sweep import find_plate_fmu, find_source_fmu

    fmu_dir = Path(args.fmu_dir or DEFAULT_BUILD / "fmu")
    res = run_plate_with_source(find_source_fmu(fmu_dir, src["kind"]), find_plate_fmu(fmu_dir),
                                source_values(src, p.as_dict()),
                                {**p.as_dict(), "xA": xA, "yA": yA,
                                 "start_on_inputs": on_inputs,
                                 **({"unilateral": True} if args.unilateral else {})},
                                stop_time=stop, step_size=dt,
                                outputs=[f"plate.{n}" for n in OUTPUT_NAMES]
                                + [f"plate.{n}{j}" for n in LIFT_OFF_OUTPUTS if args.unilateral
                                   for j in range(1, 5)]
                                + [f"source.h{j}" for j in range(1, 5)])
    cols = {"time": res["time"], **{n.partition(".")[2]: res[n] for n in res.dtype.names[1:]}}
    return cols, flags + liftoff_flags(cols, res["time"], args.unilateral)


# --unilateral through the FMUs: their lift-off outputs (docs/liftoff.md; the events are in the
# plate FMU's log, not printed here)
LIFT_OFF_OUTPUTS = ("contact", "F", "n_liftoff", "t_flight")


def _run_ssp(args) -> tuple[dict[str, np.ndarray], list]:
    """An SSP package: its variant (a parameter set by name), its experiment unless overridden,
    and for its plate instance the named plate (--plate, --wagon) and --set overrides. The plate
    the run will use is validated and flagged before the FMUs start; a contact that left the
    linear model during the run is flagged after it (validity.contact_flags)."""
    from ..cosim.ssp import SSPRunner, resolve
    from ..params import PARAMETER_NAMES, PlateParams
    from ..validity import RUN_BASE_BYTES, RUN_BYTES_PER_POINT, check_memory, check_steps, run_flags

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
                     dt_name="--dt-ssp", base=RUN_BASE_BYTES)
    if instance is not None:
        from ..variables import PLATE_VARIABLES

        # what the plate FMU will run with: its own defaults, the SSP's bindings, the overrides
        defaults = {v.name: v.start for v in PLATE_VARIABLES if v.name in PARAMETER_NAMES}
        bound = {k: v for k, v in r.components[instance][1].items() if k in PARAMETER_NAMES}
        p = PlateParams.from_dict({**defaults, **bound, **overrides})
        if stop is not None and dt is not None:
            flags = run_flags(p, dt, stop - r.start_time)
        if overrides:
            start_values = {instance: overrides}
    import warnings

    from ..validity import ValidityWarning

    with SSPRunner(path) as runner, warnings.catch_warnings():
        # the run's contact flags come back in runner.flags: printed as the other flags are
        warnings.simplefilter("ignore", ValidityWarning)
        res = runner.run(args.variant, stop_time=args.stop_ssp, step_size=args.dt_ssp,
                         start_values=start_values)
        flags = flags + runner.flags
    return {n: res[n] for n in res.dtype.names}, flags


def add_parser(sub) -> None:
    r = sub.add_parser("run", help="run one scenario (or an .ssp), CSV out, optional plot",
                       description="Run one scenario with the library's exact stepper or through "
                       "the FMUs (plate + source) in co-simulation, or run an .ssp package. "
                       "Prints the key figures.")
    _plate_args(r)
    r.add_argument("--xA", type=float, help="x of the general point A from T [m] (default 0)")
    r.add_argument("--yA", type=float, help="y of the general point A from T [m] (default 0)")
    r.add_argument("--source", help="source kind (profiles.SOURCES): heaviside (the default; "
                   "case E0, 0.005 m unless set), obstacles, harmonic, iso8608, rail, csv")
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
    r.add_argument("--unilateral", action="store_true", help="supports that lift off "
                   "(docs/liftoff.md): exact events, contact states and flight times in the CSV")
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
