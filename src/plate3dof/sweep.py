"""Scenario sweeps on Dask: a sweep file (TOML or JSON) -> one table of key figures per run.

A sweep varies plate parameters, the excitation source and its seed over a grid (full factorial)
or by random sampling, around a base scenario. It runs on Dask (dask.distributed): a LocalCluster
of worker processes on this machine by default, or any running scheduler by address. Runs are
sent in chunks; each chunk is solved either

- `method = "batch"`: by the batch solver (`plate3dof.batch`), the runs of a chunk together (in
  groups whose histories fit BATCH_MEMORY), or
- `method = "fmu"`: through the FMUs in co-simulation (the run's source FMU driving the plate
  FMU, on plate3dof.cosim.master). Each worker process instantiates its FMUs once and reuses
  them with fmi2Reset for every run it gets, as fmpy's parameter-variation example does.

A run that fails (an invalid parameter set, an FMU refusing a step, ...) becomes a row with
status "failed", its parameters and its error; the other runs complete. The table is written as
CSV, and as Parquet when pyarrow is installed.

Sweep file (TOML; JSON with the same structure also works):

    method = "batch"              # batch | fmu
    stop_time = 1.0               # s
    step_size = 1e-3              # s, communication step
    sampling = "grid"             # grid | random
    samples = 100                 # random only: number of runs
    seed = 0                      # random only: seed of the sampler

    [base]                        # the scenario every run starts from
    plate = "M0"                  # lab plate mass case M0..M5 of docs/model.md
    damped = true
    params = { k1 = 25000.0 }     # any plate parameter overridden
    start_on_inputs = true        # start at rest in equilibrium on h(t0) (default for track
                                  # profiles) or on h = 0 (default for heaviside: the step acts)
    source = { kind = "iso8608", road_class = "C", v = 15.0 }   # a profiles.SOURCES kind and
                                  # its parameters; lx1..ly4 default to the plate's
    [vary]                        # grid: lists (or {linspace|geomspace = [a, b, n]});
    k1 = [1e4, 2e4, 4e4]          # random: {uniform|loguniform|normal = [a, b]},
    plate = ["M0", "M5"]          #   {integers = [lo, hi]} (hi inclusive) or a list to choose from
    "source.v" = [10.0, 20.0]
    "source.seed" = [0, 1, 2]

With method = "fmu" each run co-simulates the source FMU of its kind with the plate FMU, on
plate3dof.cosim.master; the batch method evaluates the same profile in the library.
"""
from __future__ import annotations

import csv
import itertools
import json
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from .batch import FIGURE_NAMES, batch_figures, simulate_batch
from .params import PARAMETER_NAMES, ParameterError, PlateParams, check_point
from .report import key_figures
from .scenarios import MASS_CASES, lab_plate
from .simulate import time_grid
from .stepper import ExactStepper


class SweepError(ValueError):
    """A sweep description breaks a rule: the message names the key and the rule."""


METHODS = ("batch", "fmu")
SAMPLINGS = ("grid", "random")
TOP_KEYS = {"name", "method", "stop_time", "step_size", "sampling", "samples", "seed", "base",
            "vary", "description"}
BASE_KEYS = {"plate", "damped", "params", "source", "xA", "yA", "start_on_inputs"}
GRID_SPACES = ("linspace", "geomspace")
DISTRIBUTIONS = ("uniform", "loguniform", "normal", "integers", "choice")
STATUS_OK, STATUS_FAILED = "ok", "failed"
DEFAULT_SOURCE = {"kind": "heaviside", "case": "E0", "amplitude": 0.01}


# --- sources: the track profiles of plate3dof.profiles ------------------------------------------------
def _sources() -> dict:
    from .profiles import SOURCES

    return SOURCES


GEOMETRY = tuple(f"{stem}{j}" for stem in ("lx", "ly") for j in range(1, 5))


def check_source(src: Any, where: str) -> None:
    """A source is {kind = <a name of profiles.SOURCES>, <its parameters>...}."""
    sources = _sources()
    if not isinstance(src, dict) or "kind" not in src:
        raise SweepError(f"{where}: a source is a table with a 'kind' "
                         f"(one of {', '.join(sources)}), got {src!r}")
    kind = src["kind"]
    if kind not in sources:
        raise SweepError(f"{where}.kind = {kind!r} unknown: use one of {', '.join(sources)}")
    allowed = {v.name for v in sources[kind].parameters}
    extra = sorted(set(src) - allowed - {"kind"})
    if extra:
        raise SweepError(f"{where}.{extra[0]}: not a parameter of the {kind!r} source "
                         f"(its parameters: {', '.join(sorted(allowed))})")


def source_values(src: dict, plate_values: dict[str, float]) -> dict[str, Any]:
    """The source's parameter values for one run: the support geometry (lx1..lx4, ly1..ly4) is
    the plate's unless the source sets it, then the run's own values. The Heaviside case may be
    given by name (E0..E5) as well as by index."""
    spec = _sources()[src["kind"]]
    names = {v.name for v in spec.parameters}
    vals: dict[str, Any] = {n: float(plate_values[n]) for n in GEOMETRY if n in names and n in plate_values}
    vals.update({k: _native(v) for k, v in src.items() if k != "kind"})
    if src["kind"] == "heaviside" and isinstance(vals.get("case"), str):
        from .profiles import CASES

        if vals["case"] not in CASES:
            raise ParameterError("case", vals["case"], f"one of {', '.join(CASES)} or an index 0..5")
        vals["case"] = CASES.index(vals["case"])
    return vals


def source_profile(src: dict, plate_values: dict[str, float]):
    """The run's source as a library profile (profiles.SOURCES), its parameters checked."""
    return _sources()[src["kind"]].build(source_values(src, plate_values))


def source_inputs(src: dict, plate_values: dict[str, float], t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """h, dh (N, 4) of the run's source at the communication points t (the library profile)."""
    profile = source_profile(src, plate_values)
    return np.asarray(profile.h(t), dtype=float), np.asarray(profile.dh(t), dtype=float)


# --- the sweep description ----------------------------------------------------------------------
@dataclass(frozen=True)
class Sweep:
    method: str = "batch"
    stop_time: float = 1.0
    step_size: float = 1e-3
    sampling: str = "grid"
    samples: int = 0
    seed: int = 0
    base: dict = field(default_factory=dict)
    vary: dict = field(default_factory=dict)
    name: str = "sweep"

    @property
    def n_steps(self) -> int:
        return int(round(self.stop_time / self.step_size))

    def runs(self) -> list[dict]:
        """Every run as its varied values: {key: value}, in a fixed order."""
        keys = list(self.vary)
        if self.sampling == "grid":
            axes = [_grid_axis(self.vary[k]) for k in keys]
            return [dict(zip(keys, combo)) for combo in itertools.product(*axes)] if keys else [{}]
        rng = np.random.default_rng(self.seed)
        columns = {k: _draw(self.vary[k], rng, self.samples) for k in keys}
        return [{k: columns[k][i] for k in keys} for i in range(self.samples)]

    def scenario(self, varied: dict) -> dict:
        """The full scenario of one run: base with the varied values applied."""
        sc = {"plate": self.base.get("plate", "M0"), "damped": self.base.get("damped", True),
              "params": dict(self.base.get("params", {})), "xA": self.base.get("xA", 0.0),
              "yA": self.base.get("yA", 0.0),
              "source": dict(self.base.get("source", DEFAULT_SOURCE)),
              "start_on_inputs": self.base.get("start_on_inputs")}
        if "source" in varied:
            sc["source"] = dict(varied["source"])
        for k, v in varied.items():
            if k == "source":
                continue
            if k.startswith("source."):
                sc["source"][k[len("source."):]] = v
            elif k.startswith("params."):
                sc["params"][k[len("params."):]] = v
            elif k in PARAMETER_NAMES:
                sc["params"][k] = v
            else:
                sc[k] = v
        if sc["start_on_inputs"] is None:   # the paper's step acts at t0; a road starts on itself
            sc["start_on_inputs"] = sc["source"].get("kind") != "heaviside"
        return sc


def _native(v: Any) -> Any:
    """numpy scalars to Python ones (for tables, JSON and the FMI calls)."""
    return v.item() if isinstance(v, np.generic) else v


def _grid_axis(spec: Any) -> list:
    if isinstance(spec, list):
        return [_native(v) for v in spec]
    (kind, args), = spec.items()
    a, b, n = args
    return [float(v) for v in (np.linspace if kind == "linspace" else np.geomspace)(a, b, int(n))]


def _draw(spec: Any, rng: np.random.Generator, n: int) -> list:
    if isinstance(spec, list):
        return [spec[i] for i in rng.integers(0, len(spec), n)]
    (kind, args), = spec.items()
    if kind == "choice":
        return [args[i] for i in rng.integers(0, len(args), n)]
    a, b = args
    if kind == "uniform":
        vals = rng.uniform(a, b, n)
    elif kind == "loguniform":
        vals = np.exp(rng.uniform(math.log(a), math.log(b), n))
    elif kind == "normal":
        vals = rng.normal(a, b, n)
    else:  # integers, hi inclusive
        return [int(v) for v in rng.integers(int(a), int(b) + 1, n)]
    return [float(v) for v in vals]


def _check_vary_value(key: str, spec: Any, sampling: str) -> None:
    where = f"vary.{key}"
    if isinstance(spec, list):
        if not spec:
            raise SweepError(f"{where}: the list of values is empty")
        bad = [v for v in spec if v not in MASS_CASES] if key == "plate" else []
        if bad:
            raise SweepError(f"{where}: {bad[0]!r} is not a lab plate mass case (use "
                             f"{', '.join(MASS_CASES)})")
        if key == "source":
            for i, s in enumerate(spec):
                check_source(s, f"{where}[{i}]")
        return
    if not (isinstance(spec, dict) and len(spec) == 1):
        raise SweepError(f"{where}: needs a list of values or one of "
                         f"{{{'|'.join(GRID_SPACES if sampling == 'grid' else DISTRIBUTIONS)} = [...]}}, "
                         f"got {spec!r}")
    (kind, args), = spec.items()
    allowed = GRID_SPACES if sampling == "grid" else DISTRIBUTIONS
    if kind not in allowed:
        raise SweepError(f"{where}: {kind!r} is not allowed with sampling = {sampling!r} "
                         f"(use one of {', '.join(allowed)})")
    if kind == "choice":
        if not (isinstance(args, list) and args):
            raise SweepError(f"{where}.choice: needs a non-empty list")
        return
    n_args = 3 if kind in GRID_SPACES else 2
    if not (isinstance(args, list) and len(args) == n_args
            and all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args)):
        raise SweepError(f"{where}.{kind}: needs a list of {n_args} numbers, got {args!r}")
    if kind in GRID_SPACES and int(args[2]) < 1:
        raise SweepError(f"{where}.{kind}: the number of points must be >= 1, got {args[2]!r}")
    if kind in ("loguniform", "geomspace") and min(args[:2]) <= 0:
        raise SweepError(f"{where}.{kind}: bounds must be > 0, got {args[:2]!r}")
    if kind in ("uniform", "loguniform", "integers") and args[1] < args[0]:
        raise SweepError(f"{where}.{kind}: needs low <= high, got {args!r}")


def _vary_key_ok(key: str) -> bool:
    if key in PARAMETER_NAMES or key in BASE_KEYS - {"params"}:
        return True
    if key.startswith("params."):
        return key[len("params."):] in PARAMETER_NAMES
    return key.startswith("source.") and len(key) > len("source.")


def sweep_from_dict(d: dict, origin: str = "sweep") -> Sweep:
    """Validate a sweep description (the parsed file) and build the Sweep."""
    def fail(msg: str):
        raise SweepError(f"{origin}: {msg}")

    if not isinstance(d, dict):
        fail(f"a sweep description is a table of keys, got {type(d).__name__}")
    if not d:
        fail("the sweep description is empty: it needs at least a [base] or a [vary] table")
    unknown = sorted(set(d) - TOP_KEYS)
    if unknown:
        fail(f"unknown key {unknown[0]!r} (known: {', '.join(sorted(TOP_KEYS))})")
    method = d.get("method", "batch")
    if method not in METHODS:
        fail(f"method = {method!r}: use one of {', '.join(METHODS)}")
    sampling = d.get("sampling", "grid")
    if sampling not in SAMPLINGS:
        fail(f"sampling = {sampling!r}: use one of {', '.join(SAMPLINGS)}")
    nums = {}
    for key, default in (("stop_time", 1.0), ("step_size", 1e-3)):
        v = d.get(key, default)
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            fail(f"{key} = {v!r} breaks the rule: a finite number > 0")
        nums[key] = float(v)
    if nums["step_size"] > nums["stop_time"]:
        fail(f"step_size = {nums['step_size']!r} breaks the rule: step_size <= stop_time "
             f"({nums['stop_time']!r})")
    samples, seed = d.get("samples", 0), d.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        fail(f"seed = {seed!r} breaks the rule: an integer")
    if sampling == "random" and not (isinstance(samples, int) and not isinstance(samples, bool)
                                     and samples > 0):
        fail(f"samples = {samples!r} breaks the rule: sampling = 'random' needs an integer samples > 0")
    base = d.get("base", {})
    if not isinstance(base, dict):
        fail(f"base must be a table, got {base!r}")
    extra = sorted(set(base) - BASE_KEYS)
    if extra:
        fail(f"base.{extra[0]}: unknown key (known: {', '.join(sorted(BASE_KEYS))})")
    if "plate" in base and base["plate"] not in MASS_CASES:
        fail(f"base.plate = {base['plate']!r}: use one of {', '.join(MASS_CASES)}")
    if "damped" in base and not isinstance(base["damped"], bool):
        fail(f"base.damped = {base['damped']!r}: use true or false")
    if not isinstance(base.get("params", {}), dict):
        fail(f"base.params must be a table of plate parameters, got {base['params']!r}")
    bad = sorted(set(base.get("params", {})) - set(PARAMETER_NAMES))
    if bad:
        fail(f"base.params.{bad[0]}: not a plate parameter (known: {', '.join(PARAMETER_NAMES)})")
    if "source" in base:
        try:
            check_source(base["source"], "base.source")
        except SweepError as e:
            fail(str(e))
    vary = d.get("vary", {})
    if not isinstance(vary, dict):
        fail(f"vary must be a table, got {vary!r}")
    for key, spec in vary.items():
        if not _vary_key_ok(key):
            fail(f"vary.{key}: not something a sweep can vary (a plate parameter "
                 f"{', '.join(PARAMETER_NAMES[:3])}, ..., or plate, damped, xA, yA, source, "
                 f"source.<key>)")
        try:
            _check_vary_value(key, spec, sampling)
        except SweepError as e:
            fail(str(e))
    sw = Sweep(method=method, sampling=sampling, samples=int(samples) if sampling == "random" else 0,
               seed=seed, base=base, vary=vary, name=str(d.get("name", Path(origin).stem)),
               **nums)
    if abs(sw.n_steps * sw.step_size - sw.stop_time) > 1e-9 * sw.stop_time:
        fail(f"stop_time = {sw.stop_time!r} breaks the rule: a whole number of steps of "
             f"step_size = {sw.step_size!r}")
    from .validity import check_memory

    try:   # one run's histories must fit, whatever the chunking (a batch solve holds one)
        check_memory(sw.n_steps + 1, SWEEP_BYTES_PER_POINT, stop=sw.stop_time, dt=sw.step_size,
                     stop_name="stop_time", dt_name="step_size")
    except ParameterError as e:
        fail(str(e))
    # every run's source must be complete: catches e.g. a misspelt key under vary."source.x"
    for varied in sw.runs()[:1]:
        try:
            check_source(sw.scenario(varied)["source"], "source")
        except SweepError as e:
            fail(str(e))
    return sw


def load_sweep(path: str | os.PathLike) -> Sweep:
    """Read a sweep file: .toml (tomllib) or .json."""
    path = Path(path)
    if not path.is_file():
        raise SweepError(f"sweep file {str(path)!r} not found")
    text = path.read_bytes()
    try:
        if path.suffix.lower() == ".json":
            d = json.loads(text)
        else:
            d = tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as e:
        raise SweepError(f"{path}: not valid {'JSON' if path.suffix.lower() == '.json' else 'TOML'}: "
                         f"{e}") from None
    return sweep_from_dict(d, str(path))


# --- one run: scenario -> parameters, inputs; result -> table row ---------------------------------
def _raw_plate_values(sc: dict) -> dict[str, float]:
    """The run's plate parameter values as given, not validated (the FMU method hands them to
    the FMU as they are, so the FMU's own validation speaks)."""
    plate, damped = sc["plate"], sc["damped"]
    if plate not in MASS_CASES:
        raise ParameterError("plate", plate, f"a lab plate mass case ({', '.join(MASS_CASES)})")
    if not isinstance(damped, bool):
        raise ParameterError("damped", damped, "true or false")
    vals = {**lab_plate(plate, damped).as_dict(), **sc["params"]}
    bad = sorted(set(vals) - set(PARAMETER_NAMES))
    if bad:
        raise ParameterError(bad[0], vals[bad[0]], "is not a plate parameter")
    return vals


def plate_params(sc: dict) -> PlateParams:
    """The run's plate (raises ParameterError naming the parameter and the rule)."""
    return PlateParams.from_dict(_raw_plate_values(sc))


def _row_start(index: int, sc: dict, varied: dict) -> dict:
    row: dict[str, Any] = {"run": index, "status": STATUS_OK, "error": ""}
    for k, v in varied.items():   # the varied columns first, in the sweep's order
        if k != "source":
            row[k[len("params."):] if k.startswith("params.") else k] = _native(v)
    row["plate"], row["damped"] = sc["plate"], sc["damped"]
    row["source"] = json.dumps(sc["source"], sort_keys=True, default=_native)
    row["xA"], row["yA"] = sc["xA"], sc["yA"]
    row["start_on_inputs"] = sc["start_on_inputs"]
    try:
        values = {**lab_plate(sc["plate"], bool(sc["damped"])).as_dict(), **sc["params"]}
    except (ValueError, KeyError):
        values = dict(sc["params"])
    row.update({n: _native(values.get(n, math.nan)) for n in PARAMETER_NAMES})
    row.update({n: None for n in FIGURE_NAMES})   # filled in when the run succeeds
    row["warnings"] = ""                          # the run's flags (plate3dof.validity)
    return row


def _flag(row: dict, sweep: "Sweep", p: PlateParams, sc: dict, h: np.ndarray | None) -> None:
    """The run's validity flags into its row (the table shows them, not only the console)."""
    from .validity import run_flags, track_length_flags, warnings_cell

    flags = run_flags(p, sweep.step_size, sweep.stop_time, sc["source"].get("kind"), h,
                      bool(sc["start_on_inputs"]))
    if sc["source"].get("kind") == "csv":   # a table shorter than the drive
        flags += track_length_flags(source_profile(sc["source"], p.as_dict()), 0.0, sweep.stop_time)
    row["warnings"] = warnings_cell(flags)


def _flag_result(row: dict, columns, t: np.ndarray) -> None:
    """What the run did into its row's warnings (validity.liftoff_flags: a linear wheel load
    below 0 is contact_tension, the support, first time and least Q named)."""
    from .validity import liftoff_flags, warnings_cell

    row["warnings"] = " | ".join(filter(None, (row["warnings"],
                                               warnings_cell(liftoff_flags(columns, t)))))


LOAD_NAMES = ("Q1", "Q2", "Q3", "Q4")


def _flag_lifting(sweep: "Sweep", good: list, inputs: list) -> None:
    """The batch's runs whose key figures say some Q_j < 0, solved again keeping only Q1..Q4
    (the figures keep no histories) to say which support pulled first, when, and how far."""
    lifting = [i for i, g in enumerate(good) if g[0].get("liftoff")]
    for part in _chunks(lifting, runs_per_solve(len(inputs[0][0]))):
        r = simulate_batch([good[i][1] for i in part], np.stack([inputs[i][0] for i in part]),
                           np.stack([inputs[i][1] for i in part]), sweep.step_size,
                           xA=np.array([good[i][2] for i in part]),
                           yA=np.array([good[i][3] for i in part]),
                           state=[good[i][4] for i in part], outputs=LOAD_NAMES, keep_states=False)
        for k, i in enumerate(part):
            _flag_result(good[i][0], {n: r[n][k] for n in LOAD_NAMES}, r.t)


def _fail(row: dict, err: BaseException | str) -> dict:
    row["status"] = STATUS_FAILED
    row["error"] = err if isinstance(err, str) else (f"{type(err).__name__}: {err}"
                                                     if not isinstance(err, ParameterError) else str(err))
    return row


def _put_figures(row: dict, figs: dict) -> dict:
    for k in FIGURE_NAMES:
        v = figs[k]
        row[k] = bool(v) if k == "liftoff" else float(v)
    return row


def _start_on_inputs(sc: dict) -> bool:
    v = sc["start_on_inputs"]
    if not isinstance(v, bool):
        raise ParameterError("start_on_inputs", v, "true or false")
    return v


BATCH_MEMORY = 64e6   # bytes of output histories one batch solve may hold
SWEEP_BYTES_PER_POINT = 70 * 8 + 8 * 8   # a run's histories (runs_per_solve's) and its h, dh


def runs_per_solve(n_points: int) -> int:
    """Runs per batch solve so that its histories (~70 floats a point: outputs, states, inputs,
    temporaries) stay within BATCH_MEMORY."""
    return max(1, int(BATCH_MEMORY // (70 * 8 * n_points)))


# --- the batch method ------------------------------------------------------------------------------
def run_batch_chunk(sweep: Sweep, items: Sequence[tuple[int, dict]]) -> list[dict]:
    """Solve a chunk of runs with the batch solver: the valid ones in one call."""
    t = time_grid(sweep.stop_time, sweep.step_size)
    rows, good, inputs = [], [], []
    for index, varied in items:
        sc = sweep.scenario(varied)
        row = _row_start(index, sc, varied)
        rows.append(row)
        try:
            p = plate_params(sc)
            xA, yA = check_point(sc["xA"], sc["yA"])
            check_source(sc["source"], "source")
            h, dh = source_inputs(sc["source"], p.as_dict(), t)
            on = _start_on_inputs(sc)
            state = ExactStepper(p).on_inputs(h[0]) if on else ExactStepper.at_rest()
            _flag(row, sweep, p, sc, h)
        except Exception as e:  # noqa: BLE001 - any failure belongs to this run only
            _fail(row, e)
            continue
        good.append((row, p, xA, yA, state))
        inputs.append((h, dh))
    if good:
        try:
            figs = batch_figures([g[1] for g in good], np.stack([i[0] for i in inputs]),
                                 np.stack([i[1] for i in inputs]), sweep.step_size,
                                 chunk=runs_per_solve(len(t)),
                                 xA=np.array([g[2] for g in good]), yA=np.array([g[3] for g in good]),
                                 state=[g[4] for g in good])
            for i, g in enumerate(good):
                _put_figures(g[0], {k: figs[k][i] for k in FIGURE_NAMES})
            _flag_lifting(sweep, good, inputs)
        except Exception:  # noqa: BLE001 - isolate the culprit: run each on its own
            for g, (h, dh) in zip(good, inputs):
                try:
                    r = simulate_batch([g[1]], h, dh, sweep.step_size, xA=g[2], yA=g[3],
                                       state=[g[4]])
                    _put_figures(g[0], {k: v[0] for k, v in r.figures().items()})
                    _flag_result(g[0], {n: r[n][0] for n in LOAD_NAMES}, r.t)
                except Exception as e:  # noqa: BLE001
                    _fail(g[0], e)
    return rows


# --- the FMU method: co-simulation, each worker reuses its instances with reset ----------------------
_SIMS: dict[tuple[str, str], list] = {}   # per worker process: (plate, source) -> [Cosimulation, runs]


def worker_cosimulation(plate_fmu: str, source_fmu: str):
    """This process's co-simulation of a source FMU driving the plate FMU (cosim.master), built
    on first use and then reused: the master resets its instances before every further run."""
    from .cosim.master import Cosimulation, plate_connections

    key = (plate_fmu, source_fmu)
    entry = _SIMS.get(key)
    if entry is None:
        sim = Cosimulation({"source": (source_fmu, {}), "plate": (plate_fmu, {})}, plate_connections())
        entry = _SIMS[key] = [sim, 0]
    entry[1] += 1
    return entry[0]


def _drop_cosimulation(plate_fmu: str, source_fmu: str) -> None:
    """After a fatal FMU error: build afresh next time. The old instances are not freed, since
    unloading a pythonfmu binary under a live interpreter is not safe."""
    _SIMS.pop((plate_fmu, source_fmu), None)


def _fmu_models(fmu_dir: str | os.PathLike) -> list[tuple[Path, Any]]:
    from fmpy import read_model_description

    out = []
    for p in sorted(Path(fmu_dir).glob("*.fmu")):
        try:
            out.append((p, read_model_description(str(p))))
        except Exception:  # noqa: BLE001 - not a readable FMU: not one of ours
            continue
    return out


PLATE_MODELS = {"native": "Plate3dofNative2", "pythonfmu": "Plate3dofPlate"}


def find_plate_fmu(fmu_dir: str | os.PathLike, prefer: str = "native") -> Path:
    """The plate FMU in a folder, with the whole plate table among its variables: the native
    FMI 2.0 plate (`prefer="native"`, the fast one) or the pythonfmu plate (`"pythonfmu"`),
    the other one if the preferred one is not there."""
    from .variables import PLATE_VARIABLES

    if prefer not in PLATE_MODELS:
        raise ValueError(f"prefer = {prefer!r}: use one of {', '.join(PLATE_MODELS)}")
    names = {v.name for v in PLATE_VARIABLES}
    found = {md.modelName: p for p, md in _fmu_models(fmu_dir)
             if names <= {v.name for v in md.modelVariables}}
    for model in sorted(PLATE_MODELS.values(), key=lambda m: m != PLATE_MODELS[prefer]):
        if model in found:
            return found[model]
    raise FileNotFoundError(f"no plate FMU ({' or '.join(f'{m}.fmu' for m in PLATE_MODELS.values())}) "
                            f"in {fmu_dir}; build it with `plate3dof build`")


def find_source_fmu(fmu_dir: str | os.PathLike, kind: str) -> Path:
    """The source FMU of a profile kind: model name profiles.SOURCES[kind].model_name."""
    model = _sources()[kind].model_name
    for p, md in _fmu_models(fmu_dir):
        if md.modelName == model:
            return p
    raise FileNotFoundError(f"no source FMU {model} (kind {kind!r}) in {fmu_dir}; build it with "
                            f"`plate3dof build`")


def fmu_paths(sweep: "Sweep", fmu_dir: str | os.PathLike) -> dict[str, str]:
    """{"plate": path, <kind>: path, ...}: the FMUs the sweep's runs need."""
    fmus = {"plate": str(find_plate_fmu(fmu_dir).resolve())}
    for varied in sweep.runs():
        kind = sweep.scenario(varied)["source"].get("kind")
        if kind in _sources() and kind not in fmus:
            fmus[kind] = str(find_source_fmu(fmu_dir, kind).resolve())
    return fmus


def run_fmu_chunk(sweep: Sweep, items: Sequence[tuple[int, dict]], fmus: dict[str, str]) -> list[dict]:
    """Run a chunk through the FMUs, one run after the other on this worker's co-simulation of
    the run's source FMU and the plate FMU. Parameters go to the FMUs as given: an invalid set
    is refused by the FMU itself, and the row carries the FMU's own message."""
    from .cosim.master import CosimError
    from .outputs import OUTPUT_NAMES

    outputs = [f"plate.{n}" for n in OUTPUT_NAMES]
    rows = []
    for index, varied in items:
        sc = sweep.scenario(varied)
        row = _row_start(index, sc, varied)
        rows.append(row)
        src = sc["source"]
        try:
            values = _raw_plate_values(sc)
            check_source(src, "source")
            xA, yA = check_point(sc["xA"], sc["yA"])
            start = {"plate": {**values, "xA": xA, "yA": yA,
                               "start_on_inputs": _start_on_inputs(sc)},
                     "source": source_values(src, values)}
        except Exception as e:  # noqa: BLE001
            _fail(row, e)
            continue
        try:   # flags where the library can judge the set; else the FMU's own refusal speaks
            from .validity import DETERMINISTIC_SOURCES

            p = plate_params(sc)
            h = (source_inputs(src, values, time_grid(sweep.stop_time, sweep.step_size))[0]
                 if src["kind"] in DETERMINISTIC_SOURCES else None)
            _flag(row, sweep, p, sc, h)
        except Exception:  # noqa: BLE001
            pass
        pair = (fmus["plate"], fmus[src["kind"]])
        try:
            sim = worker_cosimulation(*pair)
            res = sim.run(sweep.stop_time, sweep.step_size, start_values=start, outputs=outputs)
            cols = {n: res[f"plate.{n}"] for n in OUTPUT_NAMES}
            _put_figures(row, key_figures(cols))
            _flag_result(row, cols, res["time"])
        except CosimError as e:   # an FMU refused: the row says why; reset serves the next run
            _fail(row, str(e))
            if any(i.fatal for i in sim.instances.values()):
                _drop_cosimulation(*pair)
        except Exception as e:  # noqa: BLE001
            _fail(row, e)
            _drop_cosimulation(*pair)
    return rows


# --- running a sweep on Dask ---------------------------------------------------------------------------
def _chunks(items: list, size: int) -> list[list]:
    return [items[i:i + size] for i in range(0, len(items), size)]


def local_cluster(n_workers: int | None = None):
    """A LocalCluster of worker processes on this machine, one thread each (the work is
    numpy- or FMU-bound: processes, not threads, give the parallelism)."""
    from dask.distributed import LocalCluster

    # dashboard on a free port: dashboard_address=None does not disable it (dask/distributed
    # issue 8136), and a second cluster would warn that port 8787 is taken
    return LocalCluster(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1,
                        processes=True, dashboard_address=":0")


def run_sweep(sweep: Sweep, *, client=None, scheduler: str | None = None, n_workers: int | None = None,
              chunk_size: int | None = None, fmu_dir: str | os.PathLike | None = None,
              progress: bool = True) -> list[dict]:
    """Run all runs of the sweep on Dask and return the table rows in run order.

    client: an existing dask.distributed Client; else `scheduler` (an address) to connect to;
    else a LocalCluster of `n_workers` processes, started and closed here. fmu_dir: the folder of
    the built FMUs (method "fmu"). chunk_size: runs per task (default: about 4 tasks a worker)."""
    from dask.distributed import Client, as_completed

    if chunk_size is not None and not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise SweepError(f"chunk_size = {chunk_size!r} breaks the rule: at least 1 run a task")
    items = list(enumerate(sweep.runs()))
    fmus = None
    if sweep.method == "fmu":
        if fmu_dir is None:
            raise SweepError("method = 'fmu' needs the folder of the built FMUs (fmu_dir / --fmu-dir)")
        fmus = fmu_paths(sweep, fmu_dir)
    own_cluster = own_client = None
    try:
        if client is None:
            if scheduler is None:
                own_cluster = local_cluster(n_workers)
                client = own_client = Client(own_cluster)
            else:
                client = own_client = Client(scheduler)
        workers = max(1, len(client.scheduler_info().get("workers", {})) or (n_workers or 1))
        size = chunk_size or max(1, min(256 if sweep.method == "batch" else 32,
                                        math.ceil(len(items) / (4 * workers))))
        chunks = _chunks(items, size)
        if sweep.method == "batch":
            futures = [client.submit(run_batch_chunk, sweep, c, pure=False) for c in chunks]
        else:
            futures = [client.submit(run_fmu_chunk, sweep, c, fmus, pure=False) for c in chunks]
        index_of = {f.key: i for i, f in enumerate(futures)}
        rows: list[dict] = []
        bar = _progress(len(items), progress, sweep.name)
        try:
            for fut in as_completed(futures):
                chunk = chunks[index_of[fut.key]]
                try:
                    rows.extend(fut.result())
                except Exception as e:  # noqa: BLE001 - a lost task loses only its own runs
                    for index, varied in chunk:
                        rows.append(_fail(_row_start(index, sweep.scenario(varied), varied),
                                          f"task failed: {type(e).__name__}: {e}"))
                bar.update(len(chunk))
        finally:
            bar.close()
        return sorted(rows, key=lambda r: r["run"])
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool, name: str):
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="run")


def run_local(sweep: Sweep, fmu_dir: str | os.PathLike | None = None) -> list[dict]:
    """All runs one by one in this process, without Dask (the reference a sweep must match)."""
    items = list(enumerate(sweep.runs()))
    if sweep.method == "batch":
        return [r for item in items for r in run_batch_chunk(sweep, [item])]
    if fmu_dir is None:
        raise SweepError("method = 'fmu' needs the folder of the built FMUs (fmu_dir / --fmu-dir)")
    fmus = fmu_paths(sweep, fmu_dir)
    return [r for item in items for r in run_fmu_chunk(sweep, [item], fmus)]


# --- the table ------------------------------------------------------------------------------------------
def columns(rows: Sequence[dict]) -> list[str]:
    keys: dict[str, None] = {}
    for r in rows:
        keys.update(dict.fromkeys(r))
    return list(keys)


def _table_rows(rows: Sequence[dict]) -> list[dict]:
    """The rows as the table shows them: key figures under headers with their units, in the
    units of every other table and plot (report.TABLE_UNITS: peak_w [mm], angles [mrad])."""
    from .report import TABLE_UNITS, header

    out = []
    for r in rows:
        t = {}
        for k, v in r.items():
            if k in TABLE_UNITS:
                unit, scale = TABLE_UNITS[k]
                k = header(k, unit)
                if isinstance(v, float) and scale != 1.0:
                    v = v * scale
            t[k] = v
        out.append(t)
    return out


def write_table(rows: Sequence[dict], path: str | os.PathLike) -> list[Path]:
    """Write the rows as CSV at `path` (.csv added if missing), and a .parquet twin when pyarrow
    is installed; the key figures under headers with units (peak_w [mm], ...: TABLE_UNITS),
    which read_table turns back into the rows' SI names and values. Returns the files written."""
    path = Path(path)
    if path.suffix.lower() != ".csv":
        path = path.with_suffix(".csv")
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = _table_rows(rows)
    cols = columns(rows)
    with path.open("w", newline="") as f:
        wr = csv.DictWriter(f, cols, restval="")
        wr.writeheader()
        for r in rows:
            wr.writerow({k: _csv_value(r.get(k, "")) for k in cols})
    written = [path]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    data = {}
    for k in cols:
        vals = [r.get(k) for r in rows]
        try:
            data[k] = pa.array(vals)
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError):  # mixed kinds: as text
            data[k] = pa.array([None if v is None else str(v) for v in vals])
    table = pa.table(data)
    pq.write_table(table, path.with_suffix(".parquet"))
    written.append(path.with_suffix(".parquet"))
    return written


def _csv_value(v: Any) -> Any:
    return repr(v) if isinstance(v, float) and math.isfinite(v) else v


def read_table(path: str | os.PathLike) -> list[dict]:
    """Read a table written by write_table (CSV): numbers as float, true/false as bool, the key
    figures back under their names in SI units (peak_w [mm] -> peak_w [m])."""
    from .report import TABLE_UNITS, header

    back = {header(k, u): (k, scale) for k, (u, scale) in TABLE_UNITS.items()}
    out = []
    with Path(path).open(newline="") as f:
        for r in csv.DictReader(f):
            row = {}
            for k, v in r.items():
                name, scale = back.get(k, (k, 1.0))
                val = _parse(v)
                row[name] = val / scale if isinstance(val, float) and scale != 1.0 else val
            out.append(row)
    return out


def _parse(v: str) -> Any:
    if v in ("True", "False"):
        return v == "True"
    try:
        return int(v)
    except ValueError:
        pass
    try:
        return float(v)
    except ValueError:
        return v


def summary(rows: Iterable[dict]) -> str:
    rows = list(rows)
    failed = [r for r in rows if r["status"] == STATUS_FAILED]
    return f"{len(rows)} runs, {len(rows) - len(failed)} ok, {len(failed)} failed"
