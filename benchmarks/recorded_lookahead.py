"""What a generic Jacobi master records of the plate's support forces, and what a look-ahead of
the wheelsets would give (issue 27, item 2: the plate's Q_j as recorded; measured, not built).

The motion-coupled loop of benchmarks/closed_loop.py (numpy components stepped as their FMUs:
the plate with continuous_inputs "spread", two spring wheelsets holding the rails
quadratically, rail_input_rule.QuadraticRailWheelset), generic Jacobi order: every component
steps, every output is read, then the new inputs are set. The plate's S_j is read before its
new inputs h_j, dh_j arrive, so it uses the axle boxes' motion of the step before; the axle
boxes ring at 190 Hz on the 1e9 N/m contacts, so no extrapolation of h from the plate's own
past inputs helps. Columns, max |error| / peak over 1 s against the monolithic model at 0.01 ms
on the continuous rail:

- fresh:      S_j after the new inputs are set (what the project's master reads);
- stale:      S_j as a generic master records it today;
- ws_quad:    the spring wheelset's own S (its axle-box state at t_k+1, the plate's w extrapolated
              quadratically from its last two dw inputs): what the wheelset FMUs record now;
- look_ahead: the plate's S_j with h_j, dh_j predicted by the wheelsets one step ahead at the
              previous communication point (each wheelset steps a copy of itself over the next
              step on its extrapolated inputs: rails continuing their quadratic hold, w
              quadratically) and handed to the plate with the other inputs: a design for the
              plate's recorded forces (new outputs h_next, dh_next on the wheelsets, inputs on
              the plate used only for what is recorded before the new inputs are set).

    PYTHONPATH=src python benchmarks/recorded_lookahead.py     # recorded_lookahead_results.txt
"""
from __future__ import annotations

import copy
import sys

import numpy as np

import closed_loop as cl        # benchmarks/, beside this script
import rail_input_rule as rr
from plate3dof.model import PlateModel
from plate3dof.vehicles import wagon

STOP = rr.STOP
SIDES = (cl.FRONT, cl.REAR)


def extrapolated(ws: rr.QuadraticRailWheelset, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The plate's motion above the wheelset at the end of the step just taken, w and dw,
    extrapolated quadratically from the last two dw inputs."""
    a_w = (ws.dw_in - getattr(ws, "prev_dw", ws.dw_in)) / dt
    return ws.w_in + ws.dw_in * dt + 0.5 * a_w * dt * dt, ws.dw_in + a_w * dt


def look_ahead(ws: rr.QuadraticRailWheelset, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The axle boxes' h, dh one step after the wheelset's current time, from a copy stepped on
    the inputs it would get if every input continued its hold."""
    cp = copy.deepcopy(ws)
    a = ws.ddr
    cp.r = ws.r + ws.dr * dt + 0.5 * a * dt * dt   # the rails continue their quadratic hold
    cp.dr = ws.dr + a * dt
    cp.r_end = cp.r.copy()                         # no jump
    cp.w_in, cp.dw_in = extrapolated(ws, dt)
    cp.step(dt)
    return cp.h()


def look_ahead_from_start(ws: rr.QuadraticRailWheelset, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The axle boxes' h, dh at t0 + dt from the start inputs (held as set: rails quadratic)."""
    cp = copy.deepcopy(ws)
    cp.step(dt)
    return cp.h()


def run(mdl: PlateModel, track, dt: float) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    t = dt * np.arange(int(round(STOP / dt)) + 1)
    r, dr, acc = track.h(t), track.dh(t), rr.rail_acceleration(track, t)
    G = mdl.G
    loop = rr.quadratic_loop(mdl, "spread", r[0], dr[0])
    pl = loop.plate
    rec = {k: np.tile(pl.S(), (len(t), 1)) for k in ("fresh", "stale", "ws_quad", "look_ahead")}
    q = np.tile(pl.st.s[:3], (len(t), 1))
    ahead = None
    for k in range(len(t) - 1):
        for ws, sup in zip(loop.ws, SIDES):
            ws.ddr = acc[k][list(sup)]
        if ahead is None:   # at t0 the wheelsets look ahead from their start inputs (w: linear)
            ahead = (np.zeros(4), np.zeros(4))
            for ws, sup in zip(loop.ws, SIDES):
                ahead[0][list(sup)], ahead[1][list(sup)] = look_ahead_from_start(ws, dt)
        pl.step(dt)
        for ws in loop.ws:
            ws.step(dt)
        # what a generic master reads now, before any new input is set
        wj, dwj = G.T @ pl.st.s[:3], G.T @ pl.st.s[3:]
        rec["stale"][k + 1] = -pl.k * (wj - pl.h) - pl.b * (dwj - pl.dh)
        h_a, dh_a = ahead
        rec["look_ahead"][k + 1] = -pl.k * (wj - h_a) - pl.b * (dwj - dh_a)
        ahead = (np.zeros(4), np.zeros(4))
        for ws, sup in zip(loop.ws, SIDES):
            h, dh = ws.h()
            wp, dwp = extrapolated(ws, dt)
            rec["ws_quad"][k + 1][list(sup)] = -ws.k * (wp - h) - ws.b * (dwp - dh)
            ahead[0][list(sup)], ahead[1][list(sup)] = look_ahead(ws, dt)
        # then the new inputs
        w, dw = loop.plate_w()
        h4, dh4 = np.zeros(4), np.zeros(4)
        for ws, sup in zip(loop.ws, SIDES):
            h4[list(sup)], dh4[list(sup)] = ws.h()
            ws.prev_dw = ws.dw_in.copy()
            ws.w_in, ws.dw_in = w[list(sup)].copy(), dw[list(sup)].copy()
            ws.r, ws.dr = r[k + 1][list(sup)].copy(), dr[k + 1][list(sup)].copy()
        pl.h, pl.dh = h4, dh4
        rec["fresh"][k + 1] = pl.S()
        q[k + 1] = pl.st.s[:3]
    return t, q, rec


def main(argv: list[str]) -> int:
    mdl = PlateModel(wagon())
    print("motion-coupled loop, generic Jacobi, support forces as read, max |error| / peak over "
          "1 s against the monolithic model at 0.01 ms on the continuous rail")
    for name, track, t_ref, X_ref, S_ref in rr.loop_references(mdl):
        print(f"\n{name}\n  dt [ms]        w_j   " + "  ".join(f"{k:>10s}" for k in
                                                            ("fresh", "stale", "ws_quad", "look_ahead")))
        for dt in (2e-3, 1e-3, 5e-4):
            t, q, rec = run(mdl, track, dt)
            errs = [cl.errors(mdl, t, q, rec[k], t_ref, X_ref, S_ref) for k in rec]
            print(f"  {dt * 1e3:5.2f}   {errs[0][0]:8.2e}   " +
                  "  ".join(f"{e[1]:10.2e}" for e in errs))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
