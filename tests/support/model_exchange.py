"""A model-exchange FMU (fmpy's FMU2Model or FMU3Model) integrated by solve_ivp with its event
indicators as event functions: the independent ME driver of the lift-off tests.

    integrate_with_events(f, version, nx, nz, segments, grid, record)

The FMU must be just past exitInitializationMode (event mode). Each segment (t_start, t_end,
set_inputs) is integrated with DOP853 at rtol 1e-12; at t_start > 0 set_inputs() runs in event
mode (a time event). At each indicator zero the state is nudged just past it (a solver stops at
the zero, where the indicator's sign has not changed yet), then event mode and the event
iteration (newDiscreteStates / updateDiscreteStates until done), then continuous-time mode.
record(k, x) is called for every grid point k with the FMU set to (grid[k], x)."""
from __future__ import annotations

import ctypes
from typing import Callable, Sequence

import numpy as np
from scipy.integrate import solve_ivp

Segment = tuple[float, float, Callable[[], None] | None]


def integrate_with_events(f, version: int, nx: int, nz: int, segments: Sequence[Segment],
                          grid: np.ndarray, record: Callable[[int, np.ndarray], None]) -> None:
    def update() -> None:
        while (f.newDiscreteStates() if version == 2 else f.updateDiscreteStates())[0]:
            pass

    update()
    f.enterContinuousTimeMode()
    get_dx = f.getDerivatives if version == 2 else f.getContinuousStateDerivatives
    x, dx, z = np.zeros(nx), np.zeros(nx), np.zeros(nz)
    x_ptr = x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    dx_ptr, z_ptr = dx.ctypes.data_as(type(x_ptr)), z.ctypes.data_as(type(x_ptr))
    f.getContinuousStates(x_ptr, nx)

    def put(t: float, y: np.ndarray) -> None:
        f.setTime(t)
        x[:] = y
        f.setContinuousStates(x_ptr, nx)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        put(t, y)
        get_dx(dx_ptr, nx)
        return dx.copy()

    def indicators(t: float, y: np.ndarray) -> np.ndarray:
        put(t, y)
        f.getEventIndicators(z_ptr, nz)
        return z.copy()

    events = [lambda t, y, j=j: indicators(t, y)[j] for j in range(nz)]
    for e in events:
        e.terminal = True
    t, y = 0.0, x.copy()
    for t_seg, t_end, set_inputs in segments:
        if t_seg > 0 and set_inputs is not None:   # a time event: the new inputs in event mode
            put(t_seg, y)
            f.enterEventMode()
            set_inputs()
            update()
            f.enterContinuousTimeMode()
        while t < t_end:
            z0 = indicators(t, y)
            sol = solve_ivp(rhs, (t, t_end), y, method="DOP853", rtol=1e-12, atol=1e-15,
                            dense_output=True, events=events)
            t_stop = sol.t[-1]
            last = sol.status == 0 and t_stop == grid[-1]   # else t_stop belongs to what follows
            mask = (grid >= t) & ((grid <= t_stop) if last else (grid < t_stop))
            for k in np.flatnonzero(mask):
                xk = sol.sol(grid[k])
                put(grid[k], xk)
                record(k, xk)
            t, y = t_stop, sol.y[:, -1]
            if sol.status == 1:   # an indicator's zero: stand just past it
                j = next(j for j in range(nz) if len(sol.t_events[j]))
                nudge = 1e-13
                while np.sign(indicators(t, y)[j]) == np.sign(z0[j]):
                    y = solve_ivp(rhs, (t, t + nudge), y, method="DOP853", rtol=1e-12,
                                  atol=1e-15).y[:, -1]
                    t += nudge
                    nudge *= 2
                put(t, y)
                f.enterEventMode()
                update()
                f.enterContinuousTimeMode()
