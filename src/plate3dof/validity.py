"""Where the model's results can be trusted: one place for the rules every entry point applies.

Two classes of rule (docs/cli.md "Results you can trust"):

- **refused**: an input whose only outcome is nonsense or a crash raises ParameterError naming
  what the user set (the option or key, its value and the rule): a step larger than the run, a
  run that is not a whole number of steps, a run whose output would not fit in memory, a speed
  faster than any wheeled vehicle (every track source too), a track height above a kerb's
  (MAX_TRACK_HEIGHT: a value or a table in mm; the sources' constructors), a damping so light that the ride spectrum cannot resolve
  its resonance at the speed given.
- **flagged**: a run that computes, but whose numbers the model cannot vouch for, gets a Flag:
  one line on the console (`warn`), the `warnings` column of every result table
  (`warnings_cell`) and, in the FMUs, an fmi2Warning-category log message. The flags:
  outputs sampled coarser than SAMPLES_PER_PERIOD points a period of the highest natural
  frequency (peaks missed); a static wheel load Q0_j <= 0 (the gravity centre outside the
  supports: the plate hangs on a spring; refused for unilateral contact); an excitation
  amplitude larger than the largest static spring deflection max_j Q0_j / k_j (it can unload
  a support completely: the linear model's dQ/Q0 passes 1); a run shorter than one period of the lowest natural frequency (no full
  oscillation: peaks and settling not reached); a track band that ends below the highest mode
  at that speed (the RMS misses the resonance); a measured track table that ends before the
  run's drive (`track_length`: held flat past its end); an expected largest unloading dQ/Q0 above 1 in
  the ride analysis (the wheel lifts, the linear model does not); and, read off a co-simulation's
  recorded outputs (`contact_flags`: SSP runs) or a library run's (`liftoff_flags`: Result,
  the CLI, sweeps, the paper tables), a linear contact that pulled (`contact_tension`:
  contact_lost or liftoff true, a wheel load N or Q_j < 0) or a unilateral one that opened
  (`liftoff`).

No FMI import here: the FMU shells call these functions.
"""
from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence, TextIO

import numpy as np

from .params import ParameterError, PlateParams, natural_frequencies

SAMPLES_PER_PERIOD = 10      # output points a period of the highest natural frequency, at least
MAX_SPEED = 170.0            # m/s (612 km/h): above the wheel-on-rail record, 574.8 km/h (2007)
STEP_TOLERANCE = 1e-9        # relative: (stop - start) / dt this close to a whole number is one
PROGRESS_POINTS = 200_000    # a run of more communication points shows a progress bar (~2 s)
# what `plate3dof run` holds at its peak (measured with ru_maxrss: docs/benchmarks.md "Memory
# of plate3dof run"; 100 to 130 MB and 680 to 810 B a point for a linear run): RUN_BASE_BYTES for the
# interpreter with numpy, scipy and the CLI, and RUN_BYTES_PER_POINT a communication point (h,
# dh, the states, the outputs and the output map's temporaries; a unilateral run's contact
# columns; the CSV is written in chunks from views of these arrays), both rounded up
RUN_BASE_BYTES = 150e6
RUN_BYTES_PER_POINT = 900


@dataclass(frozen=True)
class Flag:
    """A result the model cannot vouch for: a short code (the kind of flag) and what happened,
    with what to change."""

    code: str
    message: str

    def __str__(self) -> str:
        return f"{self.code}: {self.message}"


class ValidityWarning(UserWarning):
    """The warnings-module category of a Flag (for library users who filter warnings)."""


# --- refused ------------------------------------------------------------------------------------
def _positive(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(name, value, "must be a real number")
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(name, value, f"{name} is finite and > 0")
    return float(value)


def check_steps(stop: float, dt: float, start: float = 0.0, *, stop_name: str = "stop",
                dt_name: str = "dt") -> int:
    """The number of steps of a run from `start` to `stop` at the communication step `dt`, or
    ParameterError naming the one value at fault (by the names the user knows them by): each
    finite and > 0, dt <= stop - start (at least one step), and stop - start a whole number of
    steps (else the run would end short of stop, or past it)."""
    span = _positive(stop_name, stop) - float(start)
    step = _positive(dt_name, dt)
    if span <= 0:
        raise ParameterError(stop_name, stop, f"{stop_name} > the start time {float(start)!r}")
    if step > span:
        raise ParameterError(dt_name, dt, f"{dt_name} <= {stop_name} = {float(stop)!r} (a step "
                             f"larger than the run leaves one output point, at the start)")
    ratio = span / step
    n = int(round(ratio))
    if abs(ratio - n) > STEP_TOLERANCE * max(1.0, ratio):
        lo = n if n * step < span else n - 1
        raise ParameterError(dt_name, dt, f"{stop_name} = {float(stop)!r} is a whole number of "
                             f"steps {dt_name} (here {ratio:.6g}: the run would end at "
                             f"{float(start) + lo * step:.6g} s, not at {stop_name}); use "
                             f"{dt_name} = {span / max(n, 1):.6g} or {stop_name} = "
                             f"{float(start) + lo * step:.6g}")
    return n


def memory_limit() -> float:
    """Bytes one run may hold: half of this machine's physical memory (a fixed share, so that a
    refusal does not depend on what else runs), 4 GiB where that cannot be read."""
    try:
        return 0.5 * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 4.0 * 2 ** 30


def _size(n_bytes: float) -> str:
    for unit, scale in (("TiB", 2 ** 40), ("GiB", 2 ** 30), ("MiB", 2 ** 20)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes / 2 ** 10:.3g} KiB"


def memory_estimate(n_points: int, bytes_per_point: float, base: float = 0.0) -> float:
    """Bytes a run of n_points communication points takes at its peak: base + n bpp."""
    return float(base) + float(n_points) * float(bytes_per_point)


def check_memory(n_points: int, bytes_per_point: float, *, stop: float, dt: float,
                 stop_name: str = "stop", dt_name: str = "dt", limit: float | None = None,
                 base: float = 0.0) -> None:
    """Refuse, before anything is allocated, a run whose histories would not fit: say how much
    it needs (memory_estimate: base, what the process holds anyway, plus bytes_per_point a
    point), how much it may have and the largest stop at this dt (or the smallest dt)."""
    limit = memory_limit() if limit is None else float(limit)
    need = memory_estimate(n_points, bytes_per_point, base)
    if need <= limit:
        return
    max_points = max(int((limit - float(base)) // bytes_per_point) - 1, 1)
    raise ParameterError(stop_name, stop, f"the output of {n_points:,} points ({stop_name} / "
                         f"{dt_name} at {dt_name} = {float(dt)!r}) would take {_size(need)}, more "
                         f"than the {_size(limit)} a run may use (half the physical memory); "
                         f"use {stop_name} <= {max_points * float(dt):.6g} at this {dt_name}, or "
                         f"{dt_name} >= {float(stop) / max_points:.3g}")


# the rule texts of the plausibility refusals, {name} and {here} filled in: the native sources
# print the same (fmu_build.native_sources writes them into source_tables.h as C formats)
SPEED_RULE = ("{name} <= " f"{MAX_SPEED:g} m/s ({MAX_SPEED * 3.6:.0f} km/h, above the "
              "wheel-on-rail speed record): here {here} km/h")


def speed_rule(name: str, value: float) -> str:
    """The rule text of a speed above MAX_SPEED: SPEED_RULE, the speed in km/h to 4 digits."""
    return SPEED_RULE.format(name=name, here=f"{float(value) * 3.6:.4g}")


def check_speed(v: float, name: str = "v") -> float:
    """A vehicle speed [m/s]: finite, > 0 and at most MAX_SPEED (faster than any wheeled
    vehicle has run: the track spectra were measured for road and rail traffic)."""
    value = _positive(name, v)
    if value > MAX_SPEED:
        raise ParameterError(name, v, speed_rule(name, value))
    return value


# a track height (step, bump, waviness, a table's heights) beyond this is not a road or a rail
# the model describes (a kerb is 0.10 to 0.15 m): most likely a table or value written in mm
MAX_TRACK_HEIGHT = 0.2   # m


HEIGHT_RULE = ("|{name}| <= " f"{MAX_TRACK_HEIGHT:g} m (track heights are in metres and a kerb "
               "is 0.15 m: a larger value is most likely in mm)")


def height_rule(name: str) -> str:
    """The rule text of a track height above MAX_TRACK_HEIGHT: HEIGHT_RULE for `name`."""
    return HEIGHT_RULE.format(name=name)


def check_track_height(name: str, value: float) -> float:
    """A track height [m] `name` = value with |value| <= MAX_TRACK_HEIGHT, else ParameterError."""
    if abs(float(value)) > MAX_TRACK_HEIGHT:
        raise ParameterError(name, value, height_rule(name))
    return float(value)


def track_length_flags(profile, t_start: float, t_stop: float) -> list[Flag]:
    """A measured track (a table) shorter than the distance the run drives: past the table's
    end the track is held flat at its end value (dh = 0) and nothing excites the plate there.
    The run computes (flagged, not refused: a run-out on a flat track may be wanted); the flag
    says when the supports leave the table. A support that starts before the table (the rear
    ones with the vehicle's centre at its start) is not flagged: the run starts on h(t0)."""
    table = getattr(profile, "table", None)
    veh = getattr(profile, "vehicle", None)
    if table is None or veh is None or not float(veh.v) > 0:
        return []
    end = float(table[-1, 0])
    s_stop = veh.positions(np.array(float(t_stop)))
    if not float(s_stop.max()) > end:
        return []
    leave = (end - veh.positions(np.array(0.0))) / float(veh.v)   # each support's time at the end
    first = max(float(leave.min()), float(t_start))
    return [Flag("track_length", TRACK_LENGTH_MESSAGE.format(
        end=f"{end:g}", reach=f"{float(s_stop.max()):.4g}", stop=f"{float(t_stop):g}",
        v=f"{float(veh.v):g}", first=f"{first:.4g}"))]


# the flag's text, the numbers filled in (end, stop, v as :g, reach, first as :.4g): the native
# csv source logs the same (sources.c source_track_flag, its format from source_tables.h)
TRACK_LENGTH_MESSAGE = ("the track table ends at {end} m, the run drives to {reach} m (stop = "
                        "{stop} s at v = {v} m/s): from t = {first} s on, supports past the end "
                        "see a flat track (held at the end value, no excitation); give a longer "
                        "table, a shorter run or a smaller s0")


# --- flagged --------------------------------------------------------------------------------------
def sampling_flags(p: PlateParams, dt: float) -> list[Flag]:
    """Outputs sampled coarser than SAMPLES_PER_PERIOD points a period of the highest natural
    frequency miss the peaks (the stepper is exact at its points, but sees only those)."""
    f3 = float(natural_frequencies(p)[-1])
    period = 1.0 / f3
    if dt * SAMPLES_PER_PERIOD <= period * (1 + 1e-12):
        return []
    return [Flag("coarse_sampling", f"outputs every {float(dt):g} s, {period / dt:.3g} points a "
                 f"period of the highest natural frequency {f3:.4g} Hz (period {period:.4g} s): "
                 f"peaks are missed; a step dt <= {period / SAMPLES_PER_PERIOD:.3g} s resolves "
                 f"them")]


def short_run_flags(p: PlateParams, duration: float) -> list[Flag]:
    """A run shorter than one period of the lowest natural frequency never completes an
    oscillation: its peaks are not yet reached."""
    f1 = float(natural_frequencies(p)[0])
    if duration * f1 >= 1.0 - 1e-12:
        return []
    return [Flag("short_run", f"the run lasts {float(duration):g} s, less than one period "
                 f"({1 / f1:.4g} s) of the lowest natural frequency {f1:.4g} Hz: the peaks are "
                 f"not reached; run at least {1 / f1:.3g} s")]


def static_loads(p: PlateParams) -> np.ndarray:
    """Q0_j of the plate at rest (PlateModel's, imported late: model imports nothing from here)."""
    from .model import PlateModel

    return PlateModel(p).static_loads


def static_load_flags(p: PlateParams, unilateral: bool = False) -> list[Flag]:
    """Q0_j <= 0: the gravity centre is outside the supports (or g = 0) and support j pulls the
    plate down. A bilateral (linear) spring can; a unilateral contact cannot: refused then."""
    q0 = static_loads(p)
    bad = [j + 1 for j in range(4) if not q0[j] > 0]
    if not bad:
        return []
    loads = ", ".join(f"Q0_{j} = {q0[j - 1]:.4g} N" for j in bad)
    rule = (f"every static wheel load Q0_j > 0 (here {loads}): the gravity centre (ex = "
            f"{p.ex:g} m, ey = {p.ey:g} m) lies outside the supports and the plate hangs on "
            f"support {bad[0]}")
    if unilateral:
        raise ParameterError("ex, ey", (p.ex, p.ey), rule + "; a unilateral contact cannot pull")
    return [Flag("static_load", f"{loads} <= 0: the gravity centre (ex = {p.ex:g} m, ey = "
                 f"{p.ey:g} m) lies outside the supports, the plate would tip over at rest and "
                 f"hangs on support {bad[0]}'s spring; dQ/Q0 is measured against that load")]


def static_deflection(p: PlateParams) -> tuple[float, int]:
    """The largest static spring deflection max_j Q0_j / k_j [m] (of the supports with k_j > 0)
    and its support j: no input smaller than it can stretch every spring past its unloaded
    length; a larger one can unload a support completely."""
    q0 = static_loads(p)
    k = np.asarray(p.k, dtype=float)
    d = np.where(k > 0, q0 / np.where(k > 0, k, 1.0), -np.inf)
    j = int(np.argmax(d))
    return float(d[j]), j + 1


def amplitude_flags(p: PlateParams, amplitude: float, what: str = "amplitude") -> list[Flag]:
    """An excitation larger than the largest static spring deflection max_j Q0_j / k_j can
    unload a support completely: the linear model's dQ/Q0 passes 1 (a real wheel lifts; the
    model keeps pulling)."""
    d, j = static_deflection(p)
    if not (d > 0) or not abs(amplitude) > d:
        return []
    return [Flag("amplitude", f"the excitation {what} = {float(amplitude):g} m exceeds the "
                 f"largest static spring deflection max Q0_j/k_j = {d * 1e3:.3g} mm (support "
                 f"{j}) {abs(amplitude) / d:.3g} times: it can unload a support completely, "
                 f"the linear model's dQ/Q0 passes 1 (a wheel lifts; the model does not); "
                 f"amplitudes are in metres")]


# kinds whose height changes are the excitation itself (a step, a bump, a sine); for random and
# measured tracks the long waves are followed quasi-statically and `ride` judges the spectrum
DETERMINISTIC_SOURCES = ("heaviside", "obstacles", "harmonic")


def source_amplitude(kind: str, h: np.ndarray, start_on_inputs: bool) -> float | None:
    """The largest change of any support height over the run from where the plate started (h at
    t0 when it starts on its inputs, else 0), for the deterministic kinds; None for the others."""
    if kind not in DETERMINISTIC_SOURCES:
        return None
    h = np.asarray(h, dtype=float)
    ref = h[0] if start_on_inputs else np.zeros(h.shape[-1])
    return float(np.max(np.abs(h - ref))) if h.size else 0.0


def run_flags(p: PlateParams, dt: float, duration: float, kind: str | None = None,
              h: np.ndarray | None = None, start_on_inputs: bool = False,
              unilateral: bool = False) -> list[Flag]:
    """Every flag of one time-domain run known before it runs (the plate p, step dt, length
    `duration`, the source kind and its sampled heights h (N, 4)); what the run did is judged
    after it by `liftoff_flags`. A unilateral run has no amplitude flag: the contacts it
    models are what an amplitude that unloads a support brings (its lift-off is reported by
    `liftoff_flags`)."""
    flags = static_load_flags(p) + sampling_flags(p, dt) + short_run_flags(p, duration)
    if kind is not None and h is not None and not unilateral:
        a = source_amplitude(kind, h, start_on_inputs)
        if a is not None:
            flags += amplitude_flags(p, a, f"amplitude ({kind}, largest change of h_j)")
    return flags


def band_flags(p: PlateParams, n_max: float, v: float, zeta_top: float | None = None) -> list[Flag]:
    """At speed v the track band [n_min, n_max] is met up to v n_max [Hz]. Below the highest
    natural frequency's resonance (f3 and two half-power half-widths above it, f3 (1 + 2
    zeta3)) the RMS misses it: say how far n_max must reach."""
    from .modes import modes

    m = modes(p)
    i = int(np.argmax(m.natural_hz))
    f3 = float(m.natural_hz[i])
    zeta = float(m.damping_ratio[i]) if zeta_top is None else zeta_top
    need = f3 * (1 + 2 * max(zeta, 0.0))
    if v * n_max >= need:
        return []
    return [Flag("track_band", f"at {v:g} m/s ({v * 3.6:.4g} km/h) the track band ends at "
                 f"{v * n_max:.3g} Hz (n_max = {n_max:g} cycles/m), below the highest mode's "
                 f"resonance {f3:.4g} Hz (+ 2 zeta: {need:.3g} Hz): the RMS misses it; extend "
                 f"the band to n_max >= {need / v:.3g} cycles/m (--track-set n_max=...)")]


def unload_flags(expected_max_unload: float, limit_name: str = "expected_max_unload") -> list[Flag]:
    """The ride analysis' expected largest dQ/Q0 above 1: the wheel lifts, the linear model
    (always in contact, Gaussian) does not."""
    if not expected_max_unload > 1.0:
        return []
    return [Flag("amplitude", f"{limit_name} = {expected_max_unload:.3g} > 1: the track drives "
                 f"the linear model's dQ/Q0 past 1 (the wheel lifts off; the model does not)")]


# --- contacts, read off a co-simulation's recorded outputs (SSP runs) --------------------------------
# the FMUs' contact outputs (variables.py, wheelset_variables.py): true while a linear contact pulls
# (the plate's liftoff: some Q_j < 0; a wheelset's contact_lost: N_L or N_R < 0), the wheel loads
# themselves (a wheelset's N_L, N_R; the plate's Q1..Q4), and what a unilateral contact adds
# (false while open; counts and flight times > 0)
TENSION_OUTPUTS = ("contact_lost", "liftoff")
LOAD_OUTPUTS = ("N_L", "N_R", "Q1", "Q2", "Q3", "Q4")
OPEN_OUTPUTS = ("contact_L", "contact_R", "contact1", "contact2", "contact3", "contact4")
FLIGHT_PREFIXES = ("n_liftoff", "t_flight")


def contact_outputs(outputs: Iterable[str]) -> list[str]:
    """Of one component's output names, those `contact_flags` reads."""
    return [n for n in outputs if n in TENSION_OUTPUTS or n in LOAD_OUTPUTS or n in OPEN_OUTPUTS
            or n.startswith(FLIGHT_PREFIXES)]


def _earliest(time: np.ndarray, found: list[tuple[str, np.ndarray]]) -> tuple[str, float, float] | None:
    """Of (output, where it is bad) pairs, the one bad first: (output, first time, the recorded
    time it is bad: samples times the step); None when none is ever bad."""
    dt = float(time[1] - time[0]) if len(time) > 1 else 0.0
    hits = [(float(time[int(np.argmax(bad))]), i) for i, (_, bad) in enumerate(found) if bad.any()]
    if not hits:
        return None
    t0, i = min(hits)
    return found[i][0], t0, float(np.count_nonzero(found[i][1])) * dt


def contact_flags(columns: Mapping[str, np.ndarray], time: np.ndarray,
                  unilateral: Mapping[str, bool] | None = None) -> list[Flag]:
    """One flag per component whose recorded contact outputs (`columns`: 'instance.variable',
    the names of `contact_outputs`) left the linear model: a linear (two-sided) contact that
    pulled at some sample, contact_tension (contact_lost or liftoff true, or a wheel load N < 0:
    outside the model, a real wheel would lift); a unilateral one (`unilateral[instance]` true)
    that opened, liftoff (contact_* false, or a lift-off count or flight time > 0: modelled,
    but the run is no longer the linear one). Each names the output and its first time."""
    unilateral = unilateral or {}
    time = np.asarray(time, dtype=float)
    by_inst: dict[str, dict[str, np.ndarray]] = {}
    for col, x in columns.items():
        inst, _, var = col.rpartition(".")
        by_inst.setdefault(inst, {})[var] = np.asarray(x, dtype=float)
    flags = []
    for inst, cols in by_inst.items():
        where = f"{inst}." if inst else ""
        if unilateral.get(inst, False):
            hit = _earliest(time, [(v, x == 0) for v, x in cols.items() if v in OPEN_OUTPUTS]
                            + [(v, x > 0) for v, x in cols.items() if v.startswith(FLIGHT_PREFIXES)])
            if hit:
                flights = [float(x[-1]) for v, x in cols.items() if v.startswith("t_flight")]
                flight = (f"{sum(flights) * 1e3:.4g} ms off in all" if flights else
                          f"open in {hit[2] * 1e3:.4g} ms of the recorded samples")
                flags.append(Flag("liftoff", f"{where}{hit[0]} at t = {hit[1]:.6g} s: a unilateral "
                                  f"contact lifted off ({flight}); the flight is modelled, the "
                                  "run is not the linear model's (loads while lifted are 0)"))
            continue
        hit = _earliest(time, [(v, x != 0) for v, x in cols.items() if v in TENSION_OUTPUTS]
                        + [(v, x < 0) for v, x in cols.items() if v in LOAD_OUTPUTS])
        if hit:
            least = "".join(f", min {v} = {cols[v].min():.4g} N" for v in LOAD_OUTPUTS
                            if v in cols and cols[v].min() < 0)
            flags.append(Flag("contact_tension", f"{where}{hit[0]} at t = {hit[1]:.6g} s (for "
                              f"{hit[2] * 1e3:.4g} ms of the recorded samples{least}): a linear "
                              "two-sided contact pulled (a load below 0): outside the model, a "
                              "real wheel or support lifts off; use the unilateral contacts "
                              "(unilateral = true) or a gentler excitation"))
    return flags


# --- lift-off, read off a finished run's wheel loads (library, CLI, sweeps) ----------------------
def column_names(columns) -> set[str]:
    """The column names of a Result (its outputs and extras), a structured array or a mapping
    (by duck typing: results imports this module, so no import back)."""
    extra = getattr(columns, "extra", None)
    if extra is not None and hasattr(columns, "y"):
        from .outputs import OUTPUT_NAMES

        return {*OUTPUT_NAMES, *extra}
    names = getattr(getattr(columns, "dtype", None), "names", None)
    return set(names) if names else set(columns)


def liftoff_flags(columns: Mapping[str, np.ndarray], time: np.ndarray,
                  unilateral: bool = False) -> list[Flag]:
    """The contact flags of one plate run of the library (a Result, or columns by output name:
    Q1..Q4, and for a unilateral run contact1..4, n_liftoff1..4, t_flight1..4): the same rule
    and code as an SSP run's (`contact_flags`). Linear: some Q_j < 0 is contact_tension (the
    support would have to pull: outside the model), naming the support, the first time and the
    least Q; unilateral: a support that opened is liftoff (modelled)."""
    have = column_names(columns)
    names = [n for n in (*OPEN_OUTPUTS, *(f"{s}{j}" for s in FLIGHT_PREFIXES for j in range(1, 5)))
             if n in have] if unilateral else []
    names += [n for n in LOAD_OUTPUTS if n in have]
    return contact_flags({n: columns[n] for n in names}, time, {"": unilateral})


# --- reporting -------------------------------------------------------------------------------------
def warnings_cell(flags: Iterable[Flag]) -> str:
    """The `warnings` column of a result table: the flags joined by ' | ', '' when none."""
    return " | ".join(str(f) for f in flags)


def warn(flags: Sequence[Flag], where: str = "plate3dof", stream: TextIO | None = None) -> None:
    """One line a flag on stderr: 'WHERE: warning: CODE: MESSAGE'."""
    out = sys.stderr if stream is None else stream
    for f in flags:
        print(f"{where}: warning: {' '.join(str(f).split())}", file=out)


def progress(total: int, enabled: bool | None = None, desc: str = "run"):
    """A tqdm bar for runs of more than PROGRESS_POINTS points (None: decide by size), else a
    do-nothing stand-in with the same update/close."""
    if enabled is None:
        enabled = total > PROGRESS_POINTS
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", unit_scale=True)


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass
