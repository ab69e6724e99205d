"""Lift-off in the pythonfmu plate (Plate3dofPlate.fmu, parameter unilateral, issue 19): its
do_step is the library's unilateral stepper, so a run through the FMI calls must give
simulate_exact(unilateral=True)'s outputs (to rounding: the outputs are evaluated row by row
there, in one batch in the library) and its events; an FMU state taken while a support flies
carries the contact set. The independent check of the physics is tests/test_liftoff.py
(solve_ivp with event functions)."""
from __future__ import annotations

import re

import numpy as np
import pytest

from fmu_support import Slave
from plate3dof import lab_plate, simulate_exact
from plate3dof.fmu_build.build import build_fmu
from plate3dof.outputs import OUTPUT_NAMES, peak_relative_errors
from plate3dof.paths import fmu_src
from support.cache import cached_build

EXTRA = tuple(f"{n}{j}" for n in ("F", "n_liftoff", "t_flight") for j in range(1, 5))
EVENT = re.compile(r"contact event at t = (\S+) s: support (\d) (closes|opens)")


@pytest.fixture(scope="module")
def plate(tmp_path_factory) -> str:
    out = tmp_path_factory.mktemp("pyfmu")
    d = cached_build("pythonfmu-plate", lambda d: build_fmu(fmu_src() / "plate3dof_plate.py", d),
                     fallback=out)
    return str(d / "Plate3dofPlate.fmu")


def drop(dt: float):
    n = int(round(0.3 / dt))
    h = np.zeros((n + 1, 4))
    h[int(round(0.1 / dt)):, 0] = -0.010
    return lab_plate("M3"), h, np.zeros_like(h)


def run(s: Slave, h, dh, dt, k0=0, k1=None):
    k1 = len(h) if k1 is None else k1
    vr = [s.vars[n].valueReference for n in (*OUTPUT_NAMES, *EXTRA)]
    cvr = [s.vars[f"contact{j}"].valueReference for j in range(1, 5)]
    y = []
    for k in range(k0, k1):
        s.set_inputs(h[k], dh[k])
        y.append([*s.fmu.getReal(vr), *map(float, s.fmu.getBoolean(cvr))])
        if k < len(h) - 1:
            s.step(dt)
    return np.array(y)


def events(s: Slave):
    out = []
    for _, _, _, m in s.log.messages:
        g = EVENT.search(m)
        if g:
            out.append((float(g.group(1)), int(g.group(2)) - 1, g.group(3) == "closes"))
    return out


def test_pythonfmu_plate_unilateral_is_the_library(plate):
    dt = 1e-3
    p, h, dh = drop(dt)
    s = Slave(plate)
    s.init({**p.as_dict(), "unilateral": True})
    y = run(s, h, dh, dt)
    r = simulate_exact(p, h, dh, dt, unilateral=True)
    n = len(OUTPUT_NAMES)
    assert max(peak_relative_errors(y[:, :n], r.y, 0.5).values()) <= 1e-13
    for i, name in enumerate(EXTRA):
        ref = r[name]
        assert np.max(np.abs(y[:, n + i] - ref)) <= 1e-13 * max(1.0, np.abs(ref).max()), name
    for j in range(4):
        assert np.array_equal(y[:, n + len(EXTRA) + j], r[f"contact{j + 1}"])
    ev = events(s)
    assert [e[1:] for e in ev] == [(e.element, e.closing) for e in r.events]
    assert max(abs(a[0] - b.t) for a, b in zip(ev, r.events)) <= 1e-15
    assert r["n_liftoff1"][-1] == 1 and y[-1, n + EXTRA.index("n_liftoff1")] == 1


def test_pythonfmu_plate_state_carries_the_contact_set(plate):
    dt = 1e-3
    p, h, dh = drop(dt)
    s = Slave(plate)
    s.init({**p.as_dict(), "unilateral": True})
    run(s, h, dh, dt, 0, 104)       # support 1 flies since 0.1 s
    state = s.fmu.getFMUState()
    t = s.t
    y1 = run(s, h, dh, dt, 104, 200)
    assert y1[0, -4] == 0 and y1[-1, -4] == 1
    s.fmu.setFMUState(state)
    s.t = t
    assert np.array_equal(run(s, h, dh, dt, 104, 200), y1)


def test_pythonfmu_plate_linear_default_reports_contact(plate):
    """unilateral = false: the linear model (Q_1 < 0 over the drop), contacts closed, F = Q."""
    dt = 1e-3
    p, h, dh = drop(dt)
    s = Slave(plate)
    s.init(p.as_dict())
    y = run(s, h, dh, dt)
    ref = simulate_exact(p, h, dh, dt)
    n = len(OUTPUT_NAMES)
    assert max(peak_relative_errors(y[:, :n], ref.y, 0.5).values()) <= 1e-13
    i = {name: n + k for k, name in enumerate(EXTRA)}
    assert ref["Q1"].min() < 0 and np.all(y[:, -4:] == 1) and not events(s)
    for j in range(1, 5):
        assert np.array_equal(y[:, i[f"F{j}"]], y[:, OUTPUT_NAMES.index(f"Q{j}")])
        assert np.all(y[:, i[f"n_liftoff{j}"]] == 0) and np.all(y[:, i[f"t_flight{j}"]] == 0)
