"""Many scenarios at once: the exact discretisation of docs/model.md, vectorised over scenarios.

R parameter sets x inputs on one time grid: the augmented matrix exponentials of all R models in
one stacked `expm` call, the forcing of every step precomputed with einsum, and one batched
matrix-vector product per communication step. It computes exactly what `ExactStepper` and
`simulate_exact` compute (damper-jump rule, right-continuous outputs), only R runs at a time.

`key_figures` applies `report.key_figures` (the per-run figures a sweep reports, defined once)
to a whole stack of runs at once.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import numpy as np

from .excitation import Excitation
from .linear_system import augmented_exponential
from .model import PlateModel
from .outputs import OUTPUT_INDEX, OUTPUT_NAMES, OutputMap
from .params import PlateParams
from .report import KEY_FIGURES
from .report import key_figures as report_key_figures
from .simulate import Result
from .stepper import StepperState


FIGURE_NAMES: tuple[str, ...] = KEY_FIGURES


def key_figures(y: np.ndarray) -> dict[str, np.ndarray]:
    """`report.key_figures` for a stack of runs: output histories y (..., N, n_outputs) in
    OUTPUT_NAMES order, time on the second-to-last axis. Returns name -> array of shape (...)."""
    y = np.asarray(y, dtype=float)
    if y.shape[-1] != len(OUTPUT_NAMES) or y.ndim < 2:
        raise ValueError(f"key_figures needs outputs (..., N, {len(OUTPUT_NAMES)}), got {y.shape}")
    figs = report_key_figures({n: y[..., i] for i, n in enumerate(OUTPUT_NAMES)})
    return {k: np.asarray(v) for k, v in figs.items()}


def _T(a: np.ndarray) -> np.ndarray:
    """Stacked transpose (R, i, j) -> (R, j, i): row vectors times it are the stacked products."""
    return np.ascontiguousarray(np.swapaxes(a, -1, -2))


def _models(params: Sequence[PlateParams | PlateModel]) -> list[PlateModel]:
    return [p if isinstance(p, PlateModel) else PlateModel(p) for p in params]


class BatchModel:
    """The matrices of R parameter sets stacked on a leading axis."""

    def __init__(self, params: Sequence[PlateParams | PlateModel], xA=0.0, yA=0.0):
        self.models = _models(params)
        R = self.n = len(self.models)
        if R == 0:
            raise ValueError("the batch needs at least one parameter set")
        xA = np.broadcast_to(np.asarray(xA, dtype=float), (R,))
        yA = np.broadcast_to(np.asarray(yA, dtype=float), (R,))
        self.A = np.stack([m.A for m in self.models])                       # (R, 6, 6)
        self.Minv = np.stack([m.Minv for m in self.models])                 # (R, 3, 3)
        self.Gk = np.stack([m.G * m.p.k for m in self.models])              # (R, 3, 4)
        self.Gb = np.stack([m.G * m.p.b for m in self.models])
        self.BrT = _T(np.stack([m.Br for m in self.models]))                # (R, 4, 6)
        cache: dict[tuple, tuple] = {}     # equal parameter sets and points share one map
        for m, a, b in zip(self.models, xA, yA):
            key = (m.p, float(a), float(b))
            if key not in cache:
                cache[key] = OutputMap(m, key[1], key[2]).matrices
        maps = [cache[(m.p, float(a), float(b))] for m, a, b in zip(self.models, xA, yA)]
        self.C, self.Dh, self.Dr, self.y0 = (np.stack([mm[i] for mm in maps]) for i in range(4))
        self._W = _T(np.concatenate([self.C, self.Dh, self.Dr], axis=-1))  # (R, 14, n_outputs)
        self._disc: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def discretisation(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Phi (R,6,6), Gamma0, Gamma1 (R,6,3) of the step dt: the augmented exponential of
        `stepper.Discretisation`, for all R models in one stacked expm call."""
        d = self._disc.get(dt)
        if d is None:
            # one exponential per distinct parameter set (the paper matrix has 12 in 72 runs,
            # a Monte Carlo one in all): PlateParams is frozen, so equal values hash equal
            first: dict[PlateParams, int] = {}      # parameter set -> its first run
            for i, m in enumerate(self.models):
                first.setdefault(m.p, i)
            rows = list(first.values())
            slot = {r: k for k, r in enumerate(rows)}
            which = [slot[first[m.p]] for m in self.models]
            Phi, G0, G1 = augmented_exponential(self.A[rows], self.Minv[rows], dt)
            d = self._disc[dt] = (Phi[which], G0[which], G1[which])
        return d

    def outputs(self, s: np.ndarray, h: np.ndarray, dh: np.ndarray,
                rows: Sequence[int] | None = None) -> np.ndarray:
        """y = C s + Dh h + Dr dh + y0 for s (R, N, 6), h, dh (R, N, 4) -> (R, N, n_outputs);
        rows: only these outputs (indices into OUTPUT_NAMES), in that order."""
        W, y0 = (self._W, self.y0) if rows is None else (self._W[:, :, rows], self.y0[:, rows])
        y = np.concatenate([s, h, dh], axis=-1) @ W    # one stacked product, not three
        y += y0[:, None, :]
        return y


@dataclass
class BatchResult:
    """Histories of R runs on one time grid: s, y at the communication points, right-continuous
    (just after the inputs at t_k acted), as `simulate_exact` records them. `names` are the
    outputs kept (columns of y; all of OUTPUT_NAMES unless the caller named fewer); s is None
    when the states were not asked for."""

    t: np.ndarray   # (N,)
    s: np.ndarray | None   # (R, N, 6)
    h: np.ndarray   # (R, N, 4)
    dh: np.ndarray  # (R, N, 4)
    y: np.ndarray   # (R, N, len(names))
    names: tuple[str, ...] = OUTPUT_NAMES

    def __len__(self) -> int:
        return self.y.shape[0]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.y[..., _column(self.names, name)]

    def run(self, i: int) -> Result:
        """Run i as a `simulate.Result` (needs the states and all outputs)."""
        if self.s is None or self.names != OUTPUT_NAMES:
            raise ValueError("run(i) needs the states and all outputs: solve with "
                             "keep_states=True and outputs=None")
        return Result(self.t, self.s[i], self.h[i], self.dh[i], self.y[i])

    def figures(self) -> dict[str, np.ndarray]:
        if self.names != OUTPUT_NAMES:
            raise ValueError("figures() needs all outputs: solve with outputs=None")
        return key_figures(self.y)


def _column(names: Sequence[str], name: str) -> int:
    try:
        return list(names).index(name)
    except ValueError:
        raise KeyError(f"output {name!r} was not kept (kept: {', '.join(names)})") from None


def _output_rows(outputs: Sequence[str] | None) -> tuple[tuple[str, ...], list[int]]:
    if outputs is None:
        return OUTPUT_NAMES, list(range(len(OUTPUT_NAMES)))
    names = tuple(outputs)
    bad = [n for n in names if n not in OUTPUT_INDEX]
    if bad or not names:
        raise ValueError(f"outputs {list(names)!r}: name at least one of OUTPUT_NAMES "
                         f"(unknown: {', '.join(bad) or 'none given'})")
    return names, [OUTPUT_INDEX[n] for n in names]


@dataclass
class BatchStats:
    """Running statistics of R runs, accumulated step by step over the points from `skip` on
    (the histories are never stored): per run and named output (R, len(names))."""

    names: tuple[str, ...]
    count: int              # points accumulated per run
    mean: np.ndarray        # time mean
    mean_square: np.ndarray
    min: np.ndarray
    max: np.ndarray
    state_end: np.ndarray   # (R, 6) post-jump state at the last point (to continue a run)

    @property
    def rms(self) -> np.ndarray:
        """Root mean square about zero."""
        return np.sqrt(self.mean_square)

    @property
    def std(self) -> np.ndarray:
        """Standard deviation about the time mean (RMS of the fluctuation, e.g. of Q about Q0)."""
        return np.sqrt(np.maximum(self.mean_square - self.mean ** 2, 0.0))

    def __getitem__(self, name: str) -> dict[str, np.ndarray]:
        i = _column(self.names, name)
        return {"mean": self.mean[:, i], "rms": self.rms[:, i], "std": self.std[:, i],
                "min": self.min[:, i], "max": self.max[:, i]}


def _inputs(h: np.ndarray, dh: np.ndarray, R: int) -> tuple[np.ndarray, np.ndarray]:
    h = np.asarray(h, dtype=float)
    dh = np.asarray(dh, dtype=float)
    if h.ndim == 2:
        h = np.broadcast_to(h, (R,) + h.shape)
    if dh.ndim == 2:
        dh = np.broadcast_to(dh, (R,) + dh.shape)
    if h.shape != dh.shape or h.ndim != 3 or h.shape[0] != R or h.shape[2] != 4:
        raise ValueError(f"inputs h, dh must be (N, 4) or ({R}, N, 4) each, "
                         f"got {h.shape} and {dh.shape}")
    if h.shape[1] < 1:
        raise ValueError("inputs need at least one communication point")
    return h, dh


def _initial(state, R: int) -> tuple[np.ndarray, np.ndarray]:
    if state is None:
        return np.zeros((R, 6)), np.zeros((R, 4))
    if isinstance(state, StepperState):
        state = [state] * R
    if len(state) != R:
        raise ValueError(f"need one initial state per run ({R}), got {len(state)}")
    return (np.array([st.s for st in state], dtype=float),
            np.array([st.h_end for st in state], dtype=float))


def _check_dt(dt: float) -> float:
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"step size dt = {dt!r} must be finite and > 0")
    return float(dt)


Blocks = Callable[[int, int], tuple[np.ndarray, np.ndarray]]


def _march(bm: BatchModel, blocks: Blocks, N: int, dt: float, s: np.ndarray, h_end: np.ndarray,
           block: int) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """The exact steps of docs/model.md over N points, block by block: yields (first index, post-jump
    states (R, n, 6), h, dh (R, n, 4)) of each block. blocks(a, b) gives the inputs of points
    a..b-1. Post-jump states p_k (what is recorded): p_0 = s_0 + Br J_0 and
    p_k = Phi p_(k-1) + u_(k-1) + Br J_k, with J_k the jump of h at t_k (h_k minus the value the
    previous step ended with), u = Gamma0 F0 + Gamma1 F1 the forced response of a step,
    F0 = G (k h + b dh), F1 = G k dh."""
    Phi, Gamma0, Gamma1 = bm.discretisation(dt)
    PhiT = _T(Phi)
    U0, U1 = _T(Gamma0 @ bm.Gk), _T(Gamma0 @ bm.Gb + Gamma1 @ bm.Gk)   # small matrices first
    carry = s                      # what p_0 adds to Br J_0
    for a in range(0, N, block):
        b = min(N, a + block)
        h, dh = blocks(a, b)
        J = np.array(h, dtype=float, copy=True)
        J[:, 0] -= h_end
        J[:, 1:] -= h[:, :-1] + dh[:, :-1] * dt
        drive = J @ bm.BrT                                   # (R, n, 6): the qd jumps
        drive[:, 1:] += h[:, :-1] @ U0 + dh[:, :-1] @ U1
        drive[:, 0] += carry
        drive_t = np.ascontiguousarray(np.swapaxes(drive, 0, 1))[:, :, None, :]   # time-major
        for k in range(1, b - a):   # each step reads and writes contiguous (R, 6) blocks
            drive_t[k] += drive_t[k - 1] @ PhiT
        states = np.ascontiguousarray(np.swapaxes(drive_t[:, :, 0], 0, 1))
        yield a, states, h, dh
        # what the next block's first point starts from: the free and forced step from here
        last, h_last, dh_last = states[:, -1], h[:, -1], dh[:, -1]
        carry = (last[:, None] @ PhiT)[:, 0] + (h_last[:, None] @ U0)[:, 0] + (dh_last[:, None] @ U1)[:, 0]
        h_end = h_last + dh_last * dt


def simulate_batch(params: Sequence[PlateParams | PlateModel] | BatchModel, h: np.ndarray,
                   dh: np.ndarray, dt: float, t0: float = 0.0,
                   state: StepperState | Sequence[StepperState] | None = None,
                   xA=0.0, yA=0.0, outputs: Sequence[str] | None = None,
                   keep_states: bool = True) -> BatchResult:
    """R runs of `simulate_exact` at once. h, dh: inputs at the communication points t0 + k dt,
    (N, 4) shared by all runs or (R, N, 4) one per run. state: initial stepper state(s); default
    at rest in the h = 0 equilibrium. xA, yA: general point A, scalar or one per run.
    outputs: the output names to keep (default all, in OUTPUT_NAMES order); keep_states=False
    drops the state histories once the outputs are formed."""
    bm = params if isinstance(params, BatchModel) else BatchModel(params, xA, yA)
    dt = _check_dt(dt)
    names, rows = _output_rows(outputs)
    R = bm.n
    h, dh = _inputs(h, dh, R)
    N = h.shape[1]
    s, h_end0 = _initial(state, R)
    ((_, states, _, _),) = _march(bm, lambda a, b: (h[:, a:b], dh[:, a:b]), N, dt, s, h_end0, N)
    t = t0 + dt * np.arange(N)
    y = bm.outputs(states, h, dh, rows)
    return BatchResult(t, states if keep_states else None, np.asarray(h), np.asarray(dh), y, names)


def simulate_batch_stats(params: Sequence[PlateParams | PlateModel] | BatchModel,
                         inputs: tuple[np.ndarray, np.ndarray] | Blocks, n_points: int, dt: float,
                         outputs: Sequence[str], skip: int = 0,
                         state: StepperState | Sequence[StepperState] | None = None,
                         xA=0.0, yA=0.0, block: int = 256) -> BatchStats:
    """R runs as `simulate_batch`, keeping only running statistics (mean, mean square, min, max)
    of the named outputs over the points skip..n_points-1, so that thousands of long runs fit in
    memory: the work arrays hold one block of points. inputs: (h, dh) arrays as for
    `simulate_batch`, or a function blocks(a, b) -> (h, dh) each (R, b - a, 4) giving the
    inputs of points a..b-1 on demand (a random road evaluated block by block)."""
    bm = params if isinstance(params, BatchModel) else BatchModel(params, xA, yA)
    dt = _check_dt(dt)
    names, rows = _output_rows(outputs)
    R = bm.n
    if not (isinstance(n_points, (int, np.integer)) and n_points >= 1):
        raise ValueError(f"n_points = {n_points!r} must be an integer >= 1")
    if not (isinstance(skip, (int, np.integer)) and 0 <= skip < n_points):
        raise ValueError(f"skip = {skip!r} must be an integer in 0..n_points-1 = {n_points - 1}")
    if not (isinstance(block, (int, np.integer)) and block >= 2):
        raise ValueError(f"block = {block!r} must be an integer >= 2")
    if callable(inputs):
        def blocks(a, b):
            return _inputs(*inputs(a, b), R)
    else:
        h_all, dh_all = _inputs(*inputs, R)
        if h_all.shape[1] != n_points:
            raise ValueError(f"inputs have {h_all.shape[1]} points, n_points = {n_points}")

        def blocks(a, b):
            return h_all[:, a:b], dh_all[:, a:b]
    s, h_end0 = _initial(state, R)
    n_out = len(rows)
    total, total_sq = np.zeros((R, n_out)), np.zeros((R, n_out))
    lo, hi = np.full((R, n_out), np.inf), np.full((R, n_out), -np.inf)
    last = s
    for a, states, h, dh in _march(bm, blocks, n_points, dt, s, h_end0, block):
        last = states[:, -1]
        if a + states.shape[1] <= skip:
            continue
        c = max(0, skip - a)
        y = bm.outputs(states[:, c:], h[:, c:], dh[:, c:], rows)
        total += y.sum(axis=1)
        total_sq += np.einsum("rnj,rnj->rj", y, y)
        np.minimum(lo, y.min(axis=1), out=lo)
        np.maximum(hi, y.max(axis=1), out=hi)
    count = n_points - skip
    return BatchStats(names, count, total / count, total_sq / count, lo, hi, last)


def sample_excitations(excitations: Sequence[Excitation], t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """h, dh (R, N, 4) of piecewise-linear excitations at the communication points t."""
    t = np.asarray(t, dtype=float)
    return (np.stack([e.h(t) for e in excitations]), np.stack([e.dh(t) for e in excitations]))


def batch_figures(params: Sequence[PlateParams | PlateModel], h: np.ndarray, dh: np.ndarray,
                  dt: float, chunk: int = 128, **kwargs) -> dict[str, np.ndarray]:
    """Key figures only, in chunks of runs, so that thousands of long runs fit in memory."""
    R = len(params)
    h = np.asarray(h, dtype=float)
    dh = np.asarray(dh, dtype=float)
    parts = []
    for a in range(0, R, chunk):
        sl = slice(a, min(a + chunk, R))
        hh = h if h.ndim == 2 else h[sl]
        dd = dh if dh.ndim == 2 else dh[sl]
        kw = {k: (v[sl] if np.ndim(v) == 1 and k in ("xA", "yA") else v) for k, v in kwargs.items()}
        if isinstance(kw.get("state"), (list, tuple)):
            kw["state"] = kw["state"][sl]
        parts.append(simulate_batch(params[sl], hh, dd, dt, **kw).figures())
    return {k: np.concatenate([p[k] for p in parts]) for k in FIGURE_NAMES}
