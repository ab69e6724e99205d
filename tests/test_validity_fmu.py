"""The FMUs flag what they can know of plate3dof.validity (issue 20) as fmi2Warning-category
log messages, and go on stepping: a static wheel load Q0_j <= 0 (at initialization, from the
parameters) and a step coarser than a tenth of the highest natural period (at the first step of
each step size). The pythonfmu plate calls the library's checks; the native plate does the same
two in C. The expected numbers are the library's statics and modes(), not the FMUs'."""
from __future__ import annotations

import numpy as np
import pytest

from fmu_support import Slave
from plate3dof import PlateModel, lab_plate, modes

WARNING = 1
PLATES = ["Plate3dofPlate", "Plate3dofNative2"]


def warnings_logged(s: Slave) -> list[tuple[str, str]]:
    return [(cat, msg) for _, status, cat, msg in s.log.messages if status == WARNING]


@pytest.mark.parametrize("plate", PLATES)
def test_a_hanging_plate_is_flagged_at_initialization(fmu_dir, plate):
    p = lab_plate("M0").replace(ex=0.9)
    q0 = PlateModel(p).static_loads                      # 356.1, -118.7, -118.7, 356.1 N
    s = Slave(str(fmu_dir / f"{plate}.fmu"))
    s.init(p.as_dict())
    logged = warnings_logged(s)
    assert logged and all(cat == "logStatusWarning" for cat, _ in logged)
    text = " ".join(msg for _, msg in logged)
    assert "static_load" in text and "Q0_2" in text and "Q0_3" in text and "Q0_1" not in text
    assert f"{q0[1]:.4g}" in text
    s.step(1e-3)                                         # flagged, not refused
    assert np.isfinite(s.y()).all()


@pytest.mark.parametrize("plate", PLATES)
def test_a_coarse_step_is_flagged_once(fmu_dir, plate):
    f3 = float(np.max(modes(lab_plate("M0")).natural_hz))   # 11.41 Hz: period 0.0876 s
    s = Slave(str(fmu_dir / f"{plate}.fmu"))
    s.init()
    s.step(1e-3)
    assert warnings_logged(s) == []                      # 1 ms: 88 points a period
    for _ in range(3):
        s.step(0.05)                                     # 1.75 points a period
    logged = [msg for _, msg in warnings_logged(s)]
    assert len(logged) == 1 and "coarse_sampling" in logged[0], logged
    assert f"{f3:.4g} Hz" in logged[0] and f"{0.1 / f3:.3g} s" in logged[0]
