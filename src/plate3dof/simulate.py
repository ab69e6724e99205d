"""Run one scenario by each of the three solution methods of docs/model.md, with a common result.

- `simulate_exact`: the exact stepper at the communication points of a uniform grid;
- `simulate_closed_form`: paper eq. 11 (modal closed form) at the same points;
- `simulate_ivp`: scipy solve_ivp at tight tolerances, a third, independent opinion.
All start at rest in the h = 0 equilibrium unless s0 is given.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from .closed_form import ClosedForm
from .excitation import Excitation
from .model import PlateModel
from .outputs import OutputMap
from .params import ParameterError, PlateParams
from .results import Result  # noqa: F401  (its home before results.py: simulate.Result)
from .stepper import ExactStepper, StepperState
from .validity import check_steps

Inputs = Callable[[np.ndarray], np.ndarray]
PROGRESS_EVERY = 10_000   # points between two progress callbacks of simulate_exact


def _model(params: PlateParams | PlateModel) -> PlateModel:
    return params if isinstance(params, PlateModel) else PlateModel(params)


def time_grid(stop: float, dt: float, start: float = 0.0) -> np.ndarray:
    """Communication points start + k dt (computed by multiplication: no drift), ending at stop.
    The CLI's rule (validity.check_steps): stop and dt finite and > 0, at least one step, and
    stop - start a whole number of steps within rounding; else ParameterError (a ValueError)
    naming the argument, its value and the rule, with the nearest dt or stop that fits."""
    _finite("start", start)
    n = check_steps(stop, dt, start)
    return start + dt * np.arange(n + 1)


def _finite(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(name, value, "must be a real number")
    if not math.isfinite(value):
        raise ParameterError(name, value, f"{name} must be finite")
    return float(value)


def check_inputs(h, dh, dt: float, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """simulate_exact's arguments as the CLI would have them: dt finite and > 0, t0 finite, h
    and dh (N, 4) of the same N >= 1 (a row per communication point, a column per support),
    every entry finite. ParameterError naming the argument, its value (or shape) and the rule."""
    if not (isinstance(dt, (int, float, np.integer, np.floating)) and not isinstance(dt, bool)
            and math.isfinite(dt) and dt > 0):
        raise ParameterError("dt", dt, "dt is finite and > 0 (the communication step)")
    _finite("t0", t0)
    out = []
    for name, a in (("h", h), ("dh", dh)):
        try:
            a = np.asarray(a, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(name, type(a).__name__, f"{name} is an (N, 4) array of numbers") from None
        if a.ndim != 2 or a.shape[1] != 4 or a.shape[0] < 1:
            raise ParameterError(name, a.shape, f"{name} has shape (N, 4): a row per communication "
                                 f"point, a column per support 1..4")
        bad = ~np.isfinite(a)
        if bad.any():
            k, j = divmod(int(np.argmax(bad)), 4)
            raise ParameterError(f"{name}[{k}, {j}]", float(a[k, j]), f"{name} must be finite "
                                 f"(row {k}: t = {float(t0) + k * float(dt):.6g} s, support {j + 1})")
        out.append(a)
    if out[1].shape != out[0].shape:
        raise ParameterError("dh", out[1].shape, f"dh has the shape of h, {out[0].shape}")
    return out[0], out[1]


def _result(mdl: PlateModel, t, s, h, dh, xA: float, yA: float) -> Result:
    return Result(t, s, h, dh, OutputMap(mdl, xA, yA)(s, h, dh))


def simulate_exact(params: PlateParams | PlateModel, h: np.ndarray, dh: np.ndarray, dt: float,
                   t0: float = 0.0, state: StepperState | None = None, xA: float = 0.0,
                   yA: float = 0.0, jump_rule: bool = True,
                   progress: Callable[[int], object] | None = None, unilateral: bool = False,
                   zeno_tol: float = 1e-9, max_events: int = 1000) -> Result:
    """Exact stepper over inputs sampled at the communication points t0 + k dt (rows of h, dh).
    progress(n): called with the number of points done since the last call (a tqdm bar's
    update), every PROGRESS_EVERY points and at the end (unilateral runs: at the end).
    unilateral=True: supports that lift off (plate3dof.unilateral, docs/liftoff.md), with
    exact events inside the steps; the result then also has contact1..4, F1..4, n_liftoff1..4,
    t_flight1..4 and its events. Default: the linear model."""
    h, dh = check_inputs(h, dh, dt, t0)
    mdl = _model(params)
    if unilateral:
        if not jump_rule:
            raise ParameterError("jump_rule", jump_rule, "unilateral runs need the damper-jump rule")
        from .unilateral import simulate_unilateral
        res = simulate_unilateral(mdl, h, dh, dt, t0, state, xA, yA, zeno_tol, max_events)
        if progress is not None:
            progress(len(h))
        return res
    st = ExactStepper(mdl, state)
    n = len(h)
    s = np.empty((n, 6))
    for k in range(n):
        s[k] = st.post_jump(h[k]) if jump_rule else st.s
        if k < n - 1:
            st.step(h[k], dh[k], dt, jump_rule=jump_rule)
        if progress is not None and (k + 1) % PROGRESS_EVERY == 0:
            progress(PROGRESS_EVERY)
    if progress is not None and n % PROGRESS_EVERY:
        progress(n % PROGRESS_EVERY)
    t = t0 + dt * np.arange(n)
    return _result(mdl, t, s, h, dh, xA, yA)


def simulate_closed_form(params: PlateParams | PlateModel, excitation: Excitation, t: np.ndarray,
                         s0: np.ndarray | None = None, xA: float = 0.0, yA: float = 0.0) -> Result:
    mdl = _model(params)
    t = np.asarray(t, dtype=float)
    s = ClosedForm(mdl).states(excitation, t, s0)
    return _result(mdl, t, s, excitation.h(t), excitation.dh(t), xA, yA)


def simulate_ivp(params: PlateParams | PlateModel, excitation: Excitation | tuple[Inputs, Inputs],
                 t: np.ndarray, s0: np.ndarray | None = None, rtol: float = 1e-12,
                 atol: float = 1e-14, xA: float = 0.0, yA: float = 0.0) -> Result:
    """solve_ivp (DOP853) between the excitation's break points; a Heaviside a at t_i sets
    qd += M^-1 G diag(b) a there (the impulse through the dampers), q stays.
    `excitation` may also be a pair of smooth functions (h(t), dh(t)) returning (..., 4)."""
    mdl = _model(params)
    t = np.asarray(t, dtype=float)
    if isinstance(excitation, Excitation):
        hf, dhf, breaks, steps = excitation.h, excitation.dh, excitation.times, excitation.steps
    else:
        (hf, dhf), breaks, steps = excitation, [], ()
    A, Bh, Br = mdl.A, mdl.Bh, mdl.Br

    def rhs(tt, s):
        return A @ s + Bh @ hf(tt) + Br @ dhf(tt)

    def jump(s, at):
        for t_step, amp in steps:
            if t_step == at:
                s = s + Br @ np.asarray(amp)
        return s

    s = np.zeros(6) if s0 is None else np.array(s0, dtype=float)
    edges = sorted({t[0], t[-1], *[b for b in breaks if t[0] <= b <= t[-1]]})
    out = np.empty((len(t), 6))
    for a, b in zip(edges[:-1], edges[1:]):
        s = jump(s, a)
        sel = (t >= a) & (t < b)
        sol = solve_ivp(rhs, (a, b), s, method="DOP853", rtol=rtol, atol=atol,
                        t_eval=np.append(t[sel], b))
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{a}, {b}]: {sol.message}")
        out[sel] = sol.y[:, :-1].T
        s = sol.y[:, -1]
    out[t == edges[-1]] = jump(s, edges[-1])
    return _result(mdl, t, out, hf(t), dhf(t), xA, yA)
