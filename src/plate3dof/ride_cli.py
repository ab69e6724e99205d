"""`plate3dof ride`: the frequency-domain ride analysis on the command line (plate3dof.ride).

    plate3dof ride --plate M5 --track iso8608 --track-set road_class=C --speed 5:30:6
    plate3dof ride --wagon --track rail --track-set spectrum=FRA4 --kmh --speed 40:160:7 \
                   --plot ride.png --welch 1

Prints one row per speed and point A (RMS and weighted RMS at A, comfort label, the worst
wheel's expected largest dQ/Q0 over --duration and the probability that it exceeds --limit),
optionally writes it as CSV, and plots the output PSDs at one speed (spectral line; with
--welch SEED the Welch estimate of a time-domain run over it) and the comfort value against
speed. Registered by plate3dof.cli.ride through `add_parser`; its shared helpers come from
plate3dof.cli.common (never from plate3dof.cli, which imports the commands: no circle).
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Callable

import numpy as np

from .params import PlateParams
from .ride import (ROW_UNITS, UNLOAD, output_csd, ride_table, sample_track, source_values,
                   track_spectrum)


def add_parser(sub, plate_args: Callable[[argparse.ArgumentParser], None]) -> None:
    r = sub.add_parser("ride", help="ride comfort and wheel unloading from the track spectra",
                       description="Stationary random response in the frequency domain: RMS and "
                       "ISO 2631-1 / EN 12299 weighted accelerations at points A, comfort labels, "
                       "expected largest wheel unloading and the probability over a limit.")
    plate_args(r)   # --plate, --wagon, --undamped, --set
    r.add_argument("--track", choices=("iso8608", "rail"),
                   help="random track kind (profiles.SOURCES); default iso8608, rail for --wagon")
    r.add_argument("--track-set", action="append", metavar="NAME=VALUE",
                   help="a track parameter of that source, e.g. road_class=C, spectrum=FRA4 "
                   f"(the lab plate's road: class {LAB_ROAD_CLASS} unless set)")
    r.add_argument("--speed", action="append", metavar="V|A:B:N",
                   help="speed, or N speeds from A to B (repeatable; default 10 m/s or 80 km/h)")
    r.add_argument("--kmh", action="store_true", help="speeds in km/h (default m/s)")
    r.add_argument("--point", action="append", metavar="NAME=xA,yA",
                   help="point A, coordinates from the gravity centre T [m] (repeatable; "
                   "default: T, or for --wagon the floor above each axle and mid-car)")
    r.add_argument("--duration", type=float, default=60.0,
                   help="exposure for the expected maximum and the exceedance probability [s]")
    r.add_argument("--limit", type=float, default=0.6, help="dQ/Q0 limit (EN 14363 twist: 0.6)")
    r.add_argument("--csv", help="write the table here")
    r.add_argument("--plot", help="write the PSD and comfort-vs-speed figure (PNG) here")
    r.add_argument("--plot-speed", type=float, help="speed of the PSD panels (default: the first)")
    r.add_argument("--welch", type=int, metavar="SEED",
                   help="overlay the Welch estimate of a time-domain run on this seed's track")
    r.add_argument("--series", metavar="CSV", help="instead: weigh a time series of a results "
                   "CSV (a `plate3dof run --out` table or an FMU run with a time column)")
    r.add_argument("--column", default="ddwA", help="--series: the acceleration column")
    r.add_argument("--weighting", default="Wk",
                   help="--series: Wk, Wd, We, Wb (EN 12299) or Wb_ISO (ISO 2631-4)")
    r.add_argument("--skip", type=float, default=0.0, help="--series: seconds left out at the start")
    r.set_defaults(func=cmd_ride)


def _speeds(items: list[str] | None, kmh: bool, usage) -> np.ndarray:
    """The speeds [m/s]; each as typed checked by validity.check_speed, the message naming
    --speed and the value in the unit the user typed it in."""
    from .params import ParameterError
    from .validity import MAX_SPEED

    out: list[float] = []
    for item in items or (["80"] if kmh else ["10"]):
        parts = item.split(":")
        try:
            if len(parts) == 1:
                out.append(float(parts[0]))
            elif len(parts) == 3:
                if int(parts[2]) < 1:
                    raise ValueError
                out.extend(np.linspace(float(parts[0]), float(parts[1]), int(parts[2])).tolist())
            else:
                raise ValueError
        except ValueError:
            raise usage(f"--speed {item!r}: write V or A:B:N (N >= 1)") from None
    unit, scale = ("km/h", 3.6) if kmh else ("m/s", 1.0)
    for x in out:
        if not (math.isfinite(x) and x > 0):
            raise ParameterError("--speed", x, f"a speed > 0 [{unit}]: at standstill a track "
                                 f"does not excite the vehicle")
        if x > MAX_SPEED * scale:
            other = f"{MAX_SPEED * 3.6:.0f} km/h" if not kmh else f"{MAX_SPEED:g} m/s"
            raise ParameterError("--speed", x, f"a speed <= {MAX_SPEED * scale:.4g} {unit} "
                                 f"({other}: above the wheel-on-rail speed record, 574.8 km/h)")
    return np.array(out) / scale


def _points(items: list[str] | None, p: PlateParams, wagon: bool, usage) -> dict[str, tuple[float, float]]:
    if not items:
        if not wagon:
            return {"T": (0.0, 0.0)}
        # the floor on the car's centreline (Y = 0 from C) above each axle and mid-car
        return {"above axle 1": (p.lx1 - p.ex, -p.ey), "mid-car": (-p.ex, -p.ey),
                "above axle 2": (-p.lx2 - p.ex, -p.ey)}
    out = {}
    for item in items:
        name, sep, xy = item.partition("=")
        try:
            x, y = (float(c) for c in xy.split(","))
        except ValueError:
            raise usage(f"--point {item!r}: write NAME=xA,yA") from None
        if not sep or not name.strip() or not (math.isfinite(x) and math.isfinite(y)):
            raise usage(f"--point {item!r}: write NAME=xA,yA with finite coordinates")
        out[name.strip()] = (x, y)
    return out


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1e-3 and v != 0 else f"{v:.4g}"
    return str(v)


def print_table(rows: list[dict[str, object]]) -> None:
    """The ride table on the console (the flags go to stderr, one line each)."""
    keys = [k for k in rows[0] if k not in ("xA", "yA", "warnings")]
    head = [f"{k} [{ROW_UNITS[k]}]" if k in ROW_UNITS else k for k in keys]
    cells = [[_fmt(r[k]) for k in keys] for r in rows]
    width = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(head)]
    print("  ".join(h.rjust(w) for h, w in zip(head, width)))
    for c in cells:
        print("  ".join(x.rjust(w) for x, w in zip(c, width)))


def cmd_series(args) -> int:
    """Weighted RMS, VDV, crest factor and the comfort label of one column of a results CSV."""
    from . import comfort
    from .cli.common import UsageError, _read_csv

    header, data = _read_csv(Path(args.series))
    for col in ("time", args.column):
        if col not in header:
            raise UsageError(f"--series {args.series}: no column {col!r} (has {', '.join(header)})")
    t = np.array([float(r[header.index("time")]) for r in data])
    a = np.array([float(r[header.index(args.column)]) for r in data])
    dt = np.diff(t)
    if t.size < 2 or not np.allclose(dt, dt[0], rtol=1e-6):
        raise UsageError(f"--series {args.series}: needs equally spaced times")
    fs = 1.0 / float(dt[0])
    v = comfort.series_values(a, fs, args.weighting, skip=args.skip)
    w = comfort.weighting(args.weighting)
    print(f"{args.column} through {w.name} ({w.source}), fs = {fs:g} Hz, {v.duration:g} s")
    print(f"  weighted RMS a_w = {v.rms:.4g} {w.unit}")
    print(f"  VDV             = {v.vdv:.4g} {w.unit}*s^0.25")
    print(f"  crest factor    = {v.crest:.3g}")
    if w.name in ("Wk", "Wd"):
        print(f"  comfort (ISO 2631-1 C.2.3, this axis alone): {comfort.comfort_label(v.rms)}")
    if w.name == "Wb" and v.duration >= 2 * comfort.NMV_BLOCK:
        n = comfort.nmv_vertical_series(a, fs, skip=args.skip)
        print(f"  N_MV vertical term (EN 12299) = {n:.3g}: {comfort.nmv_label(n)}")
    return 0


def _option_value(name: str, value: float, rule: str, ok: bool) -> None:
    from .params import ParameterError

    if not ok:
        raise ParameterError(name, value, rule)


# The lab plate's default road: ISO 8608 class A (a very good road). Its 5.9 mm static spring
# deflection is a laboratory rig's, not a car's: on class C at 10 m/s the linear model's
# expected largest dQ/Q0 is 2.24 (the wheels would lift; flagged), on class B 1.12, on class A
# 0.56 (contact kept). The source's own default (profiles: class C) stays for other uses.
LAB_ROAD_CLASS = "A"


def cmd_ride(args) -> int:
    from .cli.common import UsageError, _assignments, _params, _where
    from .params import ParameterError
    if args.series:
        return cmd_series(args)
    p = _params(args)
    kind = args.track or ("rail" if args.wagon else "iso8608")
    values = _assignments(args.track_set, "--track-set")
    if kind == "iso8608" and not args.wagon:   # the lab plate's road unless one is named
        values = {"road_class": LAB_ROAD_CLASS, **values}
    speeds = _speeds(args.speed, args.kmh, UsageError)
    points = _points(args.point, p, args.wagon, UsageError)
    # the options by their own names (not the library's `level`, `duration`)
    _option_value("--limit", args.limit, "a finite dQ/Q0 limit > 0 (EN 14363 twist: 0.6)",
                  math.isfinite(args.limit) and args.limit > 0)
    _option_value("--duration", args.duration, "a finite exposure > 0 [s]",
                  math.isfinite(args.duration) and args.duration > 0)
    try:
        rows = ride_table(p, kind, speeds, points, values, duration=args.duration,
                          limit=args.limit)
    except ParameterError as e:
        if e.parameter == "v":   # the resolution needed at the speed the user set
            raise ParameterError("--speed", e.value * (3.6 if args.kmh else 1.0),
                                 e.rule) from None
        raise
    spec_name = track_spectrum(kind, source_values(kind, p, speeds[0], values)).name
    print(f"ride on {spec_name}, {len(speeds)} speed(s), limit dQ/Q0 = {args.limit}, "
          f"duration {args.duration:g} s (one-sided PSDs, Gaussian statistics)")
    print_table(rows)
    from .cli.common import _warn_rows

    _warn_rows([{**r, "run": f"{r['v_kmh']:g} km/h, {r['point']}"} for r in rows], _where(args))
    if args.csv:
        from .report import write_table

        print(f"table: {write_table(rows, Path(args.csv), units=ROW_UNITS)}")
    if args.plot:
        v_plot = speeds[0] if args.plot_speed is None else args.plot_speed / (3.6 if args.kmh else 1.0)
        path = plot_ride(p, kind, values, v_plot, points, rows, Path(args.plot), args.welch,
                         kmh=args.kmh)
        print(f"figure: {path}")
    return 0


def welch_run(p: PlateParams, kind: str, values, v: float, points, outputs, seed: int,
              duration: float = 300.0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Welch PSDs of a time-domain run (batch solver, one run per point A, the source of this
    seed; steps small enough for the band's highest frequency): f, name -> (n_points, n_f)."""
    from scipy.signal import welch

    from .batch import simulate_batch
    from .model import PlateModel
    from .profiles import SOURCES
    from .stepper import StepperState

    vals = source_values(kind, p, v, values)
    spec = track_spectrum(kind, vals)
    fs = max(100.0, 25 * v * spec.n_max)   # the linear input hold: ~1 % at the band top
    settle = int(10 * fs)
    h, dh = sample_track(SOURCES[kind].build({**vals, "seed": seed}), 0.0, 1 / fs,
                         settle + int(duration * fs))
    xy = np.array(list(points.values()))
    st = StepperState(PlateModel(p).equilibrium(h[0]), h[0])
    res = simulate_batch([p] * len(xy), h, dh, 1 / fs, state=st, xA=xy[:, 0], yA=xy[:, 1],
                         outputs=outputs, keep_states=False)
    nper = int(2 ** round(math.log2(fs * 8)))       # ~8 s segments
    out = {}
    for i, name in enumerate(outputs):
        f, P = welch(res.y[:, settle:, i], fs=fs, nperseg=nper, axis=-1)
        out[name] = P
    return f, out


def plot_ride(p: PlateParams, kind: str, values, v: float, points, rows, path: Path,
              welch_seed: int | None = None, kmh: bool = False) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = track_spectrum(kind, source_values(kind, p, v, values))
    worst = int(rows[0]["worst_wheel"])
    names = ("ddwA", f"unload{worst}")
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), layout="constrained")
    welch = welch_run(p, kind, values, v, points, names, welch_seed) if welch_seed is not None else None
    for ax, name in zip(axes[:2], names):
        for i, (pt, (xA, yA)) in enumerate(points.items()):
            if name != "ddwA" and i > 0:
                break
            f, S = output_csd(p, spec, v, (name,), xA=xA, yA=yA)
            label = f"{pt} (spectral)" if name == "ddwA" else "spectral"
            line, = ax.loglog(f, S[:, 0, 0].real, lw=1.6, label=label)
            if welch is not None:
                fw, P = welch[0], welch[1][name][i]
                # from two Welch bins inside the band: the window leaks the band edge
                keep = (fw >= f[0] + 2 * fw[1]) & (fw <= f[-1] - 2 * fw[1])
                ax.loglog(fw[keep], P[keep], ".", ms=3, color=line.get_color(), alpha=0.6,
                          label=f"Welch, seed {welch_seed}")
        unit = "(m/s2)^2/Hz" if name == "ddwA" else "1/Hz"
        ax.set(xlabel="f [Hz]", ylabel=f"PSD of {name} [{unit}]",
               title=f"{name} at {v * (3.6 if kmh else 1):.4g} {'km/h' if kmh else 'm/s'}")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    key = "N_MV_z" if kind == "rail" else "a_v"
    for pt in points:
        rr = [r for r in rows if r["point"] == pt]
        x = [r["v_kmh"] if kmh else r["v_kmh"] / 3.6 for r in rr]
        axes[2].plot(x, [r[key] for r in rr], "o-", label=pt)
    axes[2].set(xlabel=f"speed [{'km/h' if kmh else 'm/s'}]",
                ylabel="N_MV vertical term (EN 12299)" if kind == "rail" else "a_v [m/s2] (ISO 2631-1)",
                title="comfort against speed")
    axes[2].grid(alpha=0.3)
    axes[2].legend(fontsize=8)
    fig.suptitle(f"{spec.name}: one-sided PSDs and comfort")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["add_parser", "cmd_ride", "plot_ride", "print_table", "welch_run", "UNLOAD"]
