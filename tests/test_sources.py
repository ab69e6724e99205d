"""The source FMUs as FMUs: modelDescription from the one table, the timing convention driven
through fmpy's FMU2Slave directly (not through plate3dof's master), fixed parameters, errors,
FMU state, and fmpy.simulate_fmu as a second master."""
import math

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from plate3dof.cosim.status import FMULog
from plate3dof.profiles import SOURCES, TIMING

SPEC_PARAMS = {   # a non-default parameter set per source
    "heaviside": {"case": 4, "amplitude": 0.03, "t_step": 0.35},
    "obstacles": {"v": 3.0, "obstacles": "bump(x=1.0, height=0.02, length=0.5); step(x=1.6, height=-0.01, side=right)"},
    "harmonic": {"v": 8.0, "wavelength_left": 1.3, "phase_right": 0.7},
    "iso8608": {"v": 15.0, "road_class": "B", "seed": 4, "n_harmonics": 500},
    "rail": {"v": 25.0, "spectrum": "FRA6", "seed": 9, "n_harmonics": 700},
    "csv": {"v": 6.0, "s0": 12.0},
}


class Source:
    """One source instance driven through fmpy.fmi2.FMU2Slave."""

    def __init__(self, path: str, name: str = "src"):
        self.md = read_model_description(path)
        self.dir = extract(path)
        self.log = FMULog()
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.log.callbacks(), loggingOn=True)
        self.v = {v.name: v for v in self.md.modelVariables}
        self.out = [self.v[n].valueReference for n in (*(f"h{j}" for j in range(1, 5)),
                                                      *(f"dh{j}" for j in range(1, 5)),
                                                      *(f"ddh{j}" for j in range(1, 5)))]

    def set(self, values: dict) -> None:
        for name, value in values.items():
            v = self.v[name]
            getattr(self.fmu, f"set{v.type}")([v.valueReference], [value])

    def y(self) -> np.ndarray:
        return np.array(self.fmu.getReal(self.out))

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.mark.parametrize("name", list(SOURCES))
def test_model_description_is_the_table(fmu_dir, name):
    spec = SOURCES[name]
    path = str(fmu_dir / f"{spec.model_name}.fmu")
    assert validate_fmu(path) == []
    md = read_model_description(path)
    assert TIMING in md.description
    got = [(v.name, v.causality, v.type, v.unit if v.type == "Real" else None) for v in md.modelVariables]
    want = [(v.name, v.causality, v.type, v.unit if v.type == "Real" else None) for v in spec.variables]
    assert got == want
    assert [u.variable.name for u in md.outputs] == [f"{s}{j}" for s in ("h", "dh", "ddh")
                                                     for j in range(1, 5)]


@pytest.mark.parametrize("name", list(SOURCES))
def test_timing_convention(fmu_dir, name):
    """After initialization: the values at t0 (here t0 = 0.3); after doStep(t, dt): at t + dt."""
    spec = SOURCES[name]
    params = SPEC_PARAMS[name]
    lib = spec.build(params)
    src = Source(str(fmu_dir / f"{spec.model_name}.fmu"))
    try:
        t0 = 0.3
        src.fmu.setupExperiment(startTime=t0)
        src.set(params)
        src.fmu.enterInitializationMode()
        src.fmu.exitInitializationMode()
        expect = lambda t: np.concatenate([lib.h(t), lib.dh(t), lib.ddh(t)])
        # a random track's FMU steps its phasors (random_track.PhasorStepper), exact to ~1e-16
        # where the library's direct sum rounds each argument: 1e-12 of the peak (the native
        # sources' bound); a step late or early would be off by the whole change of a step
        grid = np.linspace(t0, t0 + 0.3, 31)
        peak = np.abs(np.hstack([lib.h(grid), lib.dh(grid), lib.ddh(grid)])).max(axis=0)
        atol = 1e-12 * peak if name in ("iso8608", "rail") else 1e-15
        assert np.allclose(src.y(), expect(t0), rtol=0, atol=atol)
        t = t0
        for dt in (0.05, 0.01, 0.04, 0.2):   # a variable step size is allowed
            src.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
            t += dt
            assert np.allclose(src.y(), expect(t), rtol=0, atol=atol), (name, t)
        assert not src.log.problems()
    finally:
        src.close()


def test_fixed_parameters_and_errors(fmu_dir):
    src = Source(str(fmu_dir / "SourceISO8608.fmu"))
    try:
        src.fmu.setupExperiment(startTime=0.0)
        src.set({"road_class": "Q"})
        src.fmu.enterInitializationMode()
        src.fmu.exitInitializationMode()
        assert all(math.isnan(x) for x in src.y())
        assert any("road_class" in p for p in src.log.problems())
        with pytest.raises(fmpy.fmi1.FMICallException):   # Discard
            src.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
        assert "refused (fmi2Discard)" in src.log.problems()[-1]
        src.log.clear()
        src.set({"seed": 3})                              # fixed: not after initialization
        assert "fixed" in src.log.problems()[-1]
    finally:
        src.close()


def test_fmu_state_restores_time(fmu_dir):
    src = Source(str(fmu_dir / "SourceHarmonic.fmu"))
    try:
        src.fmu.setupExperiment(startTime=0.0)
        src.fmu.enterInitializationMode()
        src.fmu.exitInitializationMode()
        src.fmu.doStep(0.0, 0.1)
        state = src.fmu.getFMUstate()
        y1 = src.y()
        src.fmu.doStep(0.1, 0.1)
        src.fmu.setFMUstate(state)
        assert np.array_equal(src.y(), y1)
        src.fmu.doStep(0.1, 0.1)
        lib = SOURCES["harmonic"].build()
        assert np.allclose(src.y(), np.concatenate([lib.h(0.2), lib.dh(0.2), lib.ddh(0.2)]),
                           rtol=0, atol=1e-15)
        src.fmu.freeFMUstate(state)
    finally:
        src.close()


def test_fmpy_simulate_fmu_as_second_master(fmu_dir):
    """fmpy's own master records the outputs after each step at t + dt: the library's values."""
    params = SPEC_PARAMS["obstacles"]
    res = fmpy.simulate_fmu(str(fmu_dir / "SourceObstacles.fmu"), stop_time=1.0, output_interval=0.01,
                            start_values=params)
    lib = SOURCES["obstacles"].build(params)
    h = lib.h(res["time"])
    assert np.allclose(np.column_stack([res[f"h{j}"] for j in range(1, 5)]), h, rtol=0, atol=1e-15)
    assert np.abs(h).max() > 0.01
