"""The wheelset FMU's reference run (wheelset_ref.csv) by a method that shares nothing with the
C code: the closed form of the spec's equations (issue 18) step by step.

With the contact points at +-e0 the spec's two equations separate into two damped oscillators
(the wheel-rail stiffness couples z and theta by 1 * (-e0) + 1 * e0 = 0):

    m_ws z''  + 2 b_c z'  + 2 k_c z  = k_c (r_L + r_R) + b_c (dr_L + dr_R) - dQ_L - dQ_R
    J_ws th'' + 2 b_c e0^2 th' + 2 k_c e0^2 th
              = e0 k_c (r_R - r_L) + e0 b_c (dr_R - dr_L) + y_L dQ_L - y_R dQ_R

(dQ = Q - Q0). Over a step the right-hand side is a + b tau (r held as r_k + dr_k tau, Q held),
whose response is the particular solution (a - c b / k) / k + (b / k) tau plus the damped
cosine and sine of the homogeneous one. A rail height that differs from where the last step's
hold ended, J = r_k - r_end, gives each wheel the damper impulse b_c J (the damper-jump rule).

    python fmu_src/native/wheelset/reference.py     # rewrites wheelset_ref.csv beside it

tests/test_native_wheelset.py checks this closed form against solve_ivp on the spec's per-wheel
force equations, and every host's run of the FMU against the CSV.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CSV = HERE / "wheelset_ref.csv"
INPUTS = ("Q_L", "Q_R", "r_L", "r_R", "dr_L", "dr_R")
OUTPUTS = ("z", "theta", "dz", "dtheta", "ddz", "ddtheta", "h_L", "h_R", "dh_L", "dh_R",
           "N_L", "N_R", "unload_L", "unload_R", "contact_lost")
DT, STEPS = 1e-3, 200


def default_parameters() -> dict[str, float]:
    """The FMU's defaults (the wagon's front wheelset), from the one variable table."""
    from plate3dof.wheelset_variables import wagon_front_wheelset

    return wagon_front_wheelset()


def scenario(p: dict[str, float], dt: float = DT, steps: int = STEPS) -> dict[str, np.ndarray]:
    """Inputs at t_k = k dt, k = 0..steps: a 2 mm ramp of the left rail (kinks, no jumps) and a
    0.5 mm rail step at 50 ms (a jump), a sampled 30 Hz sine on the right rail (its samples
    miss the hold's extrapolation: a small jump every step), a 5 kN step of the left spring
    force at 20 ms and a 5 Hz swing of the right one."""
    t = np.arange(steps + 1) * dt
    ramp = np.clip((t - 0.005) / 0.010, 0.0, 1.0)
    r_L = 2e-3 * ramp + np.where(t >= 0.050 - 1e-12, 5e-4, 0.0)
    dr_L = np.where((t >= 0.005 - 1e-12) & (t < 0.015 - 1e-12), 2e-3 / 0.010, 0.0)
    w = 2 * math.pi * 30.0
    r_R = 1e-3 * np.sin(w * t)
    dr_R = 1e-3 * w * np.cos(w * t)
    Q_L = p["Q0_L"] + np.where(t >= 0.020 - 1e-12, 5e3, 0.0)
    Q_R = p["Q0_R"] - 2e4 * np.sin(2 * math.pi * 5.0 * t)
    return dict(Q_L=Q_L, Q_R=Q_R, r_L=r_L, r_R=r_R, dr_L=dr_L, dr_R=dr_R)


def _oscillator(m: float, c: float, k: float, x0: float, v0: float, a: float, b: float,
                tau: float) -> tuple[float, float]:
    """m x'' + c x' + k x = a + b t from (x0, v0): (x, x') at t = tau (underdamped)."""
    sigma, w0sq = c / (2 * m), k / m
    wd = math.sqrt(w0sq - sigma * sigma)
    xp0, vp = (a - c * b / k) / k, b / k
    y0, yd0 = x0 - xp0, v0 - vp
    e, cs, sn = math.exp(-sigma * tau), math.cos(wd * tau), math.sin(wd * tau)
    y = e * (y0 * cs + (yd0 + sigma * y0) / wd * sn)
    yd = e * (yd0 * cs - (sigma * yd0 + w0sq * y0) / wd * sn)
    return xp0 + vp * tau + y, vp + yd


def static_wheel_loads(p: dict[str, float]) -> tuple[float, float]:
    """N0_L, N0_R from the spec's two equations of statics."""
    total = p["Q0_L"] + p["Q0_R"] + p["m_ws"] * p["g"]
    diff = (p["y_L"] * p["Q0_L"] - p["y_R"] * p["Q0_R"]) / p["e0"]
    return (total + diff) / 2, (total - diff) / 2


def closed_form(p: dict[str, float], u: dict[str, np.ndarray], dt: float) -> dict[str, np.ndarray]:
    """Outputs at each t_k just after the inputs of t_k acted (start at rest in the static
    equilibrium, r_end = 0: start_on_inputs false)."""
    m, J, e0, k, b = p["m_ws"], p["J_ws"], p["e0"], p["k_c"], p["b_c"]
    yL, yR = p["y_L"], p["y_R"]
    N0 = static_wheel_loads(p)
    z = th = dz = dth = 0.0
    r_end = [0.0, 0.0]
    n = len(u["r_L"])
    out = {name: np.empty(n) for name in OUTPUTS}
    for i in range(n):
        r = (u["r_L"][i], u["r_R"][i])
        dr = (u["dr_L"][i], u["dr_R"][i])
        dQ = (u["Q_L"][i] - p["Q0_L"], u["Q_R"][i] - p["Q0_R"])
        JL, JR = r[0] - r_end[0], r[1] - r_end[1]
        dz += b * (JL + JR) / m                   # impulses b J up at +e0 and -e0
        dth += (-e0 * b * JL + e0 * b * JR) / J
        fz = k * (r[0] + r[1]) + b * (dr[0] + dr[1]) - dQ[0] - dQ[1]
        fth = e0 * k * (r[1] - r[0]) + e0 * b * (dr[1] - dr[0]) + yL * dQ[0] - yR * dQ[1]
        ddz = (fz - 2 * b * dz - 2 * k * z) / m
        ddth = (fth - 2 * b * e0 ** 2 * dth - 2 * k * e0 ** 2 * th) / J
        uL, uR, duL, duR = z - e0 * th, z + e0 * th, dz - e0 * dth, dz + e0 * dth
        NL = N0[0] + k * (r[0] - uL) + b * (dr[0] - duL)
        NR = N0[1] + k * (r[1] - uR) + b * (dr[1] - duR)
        row = dict(z=z, theta=th, dz=dz, dtheta=dth, ddz=ddz, ddtheta=ddth,
                   h_L=z - yL * th, h_R=z + yR * th, dh_L=dz - yL * dth, dh_R=dz + yR * dth,
                   N_L=NL, N_R=NR, unload_L=(N0[0] - NL) / N0[0], unload_R=(N0[1] - NR) / N0[1],
                   contact_lost=float(NL < 0 or NR < 0))
        for name, value in row.items():
            out[name][i] = value
        z, dz = _oscillator(m, 2 * b, 2 * k, z, dz, fz, k * (dr[0] + dr[1]), dt)
        th, dth = _oscillator(J, 2 * b * e0 ** 2, 2 * k * e0 ** 2, th, dth, fth,
                              e0 * k * (dr[1] - dr[0]), dt)
        r_end = [r[0] + dr[0] * dt, r[1] + dr[1] * dt]
    return out


def reference_text(p: dict[str, float] | None = None) -> str:
    """The CSV: time, the inputs, the outputs (repr of every double: exact round trip)."""
    p = default_parameters() if p is None else p
    u = scenario(p)
    y = closed_form(p, u, DT)
    t = np.arange(STEPS + 1) * DT
    lines = [",".join(("time", *INPUTS, *OUTPUTS))]
    for i in range(STEPS + 1):
        lines.append(",".join(repr(float(v)) for v in
                              (t[i], *(u[n][i] for n in INPUTS), *(y[n][i] for n in OUTPUTS))))
    return "\n".join(lines) + "\n"


def read_reference(path: Path = CSV) -> tuple[list[str], np.ndarray]:
    lines = Path(path).read_text().splitlines()
    return lines[0].split(","), np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])


if __name__ == "__main__":
    CSV.write_text(reference_text())
    print(f"wrote {CSV}")
