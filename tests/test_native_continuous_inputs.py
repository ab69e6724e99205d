"""The native plate's `continuous_inputs` (issue 18: the plate in a closed loop, read by a generic
master) against independent values:
- the library's plate3dof.motion_coupling.step_spread on ExactStepper (numpy's matrix exponential;
  its own test holds it to solve_ivp) and OutputMap for the outputs of the state with no jump;
- the FMU's own outputs: the motions read right after doStep do not move when new inputs are set
  (the property a generic master needs), while with the default they do (the jump rule);
- central finite differences of the FMU's outputs for its co-simulation directional derivatives.
The default (false) is the exact damper-jump rule, held bit for bit by the existing exact tests.
"""
from __future__ import annotations


import numpy as np
import pytest

from plate3dof.model import PlateModel
from plate3dof.motion_coupling import step_spread
from plate3dof.outputs import OUTPUT_NAMES, OutputMap
from plate3dof.scenarios import lab_plate
from plate3dof.stepper import ExactStepper
from plate3dof.variables import INPUT_NAMES
from support.fmu_instance import FMUInstance

P5 = lab_plate("M5")   # mass asymmetry, damped
XA, YA = 0.12, -0.07
DT = 1e-3
N = 200
# the body's motion: states only (no spring or damper force, no acceleration)
MOTIONS = ("w", "phi_x", "phi_y", "dw", "dphi_x", "dphi_y", "w1", "w2", "w3", "w4",
           "dw1", "dw2", "dw3", "dw4", "wA", "dwA")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[int, str]:
    from plate3dof.fmu_build.native import build_native

    built = build_native(tmp_path_factory.mktemp("plate_ci"), model="plate", platforms="host")
    return {2: str(built["Plate3dofNative2"]), 3: str(built["Plate3dofNative3"])}


class Plate(FMUInstance):
    def __init__(self, path: str, version: int):
        super().__init__(path, version, instance_name="plate")

    def init(self, h0, continuous: bool, ramp: bool = False, dh0=(0.0,) * 4) -> None:
        self.enter_initialization({**P5.as_dict(), "xA": XA, "yA": YA}, start_on_inputs=True,
                                  continuous_inputs=continuous, start_on_ramp=ramp)
        self.set(INPUT_NAMES, [*h0, *dh0])
        self.fmu.exitInitializationMode()

    def step(self) -> None:
        self.fmu.doStep(self.t, DT)
        self.t += DT


def samples() -> tuple[np.ndarray, np.ndarray]:
    """Another component's smooth motion as a master samples it: h and its exact rate at t_k (the
    hold h + dh dt misses the next sample by O(dt^2): every step has a mismatch), four phases."""
    t = np.arange(N) * DT
    om = 2 * np.pi * np.array([3.1, 7.3, 23.0, 41.0])
    ph = np.array([0.3, 1.1, 2.0, 2.9])
    a = np.array([4e-3, 2e-3, 1e-3, 5e-4])
    h = a * np.sin(om * t[:, None] + ph)
    dh = a * om * np.cos(om * t[:, None] + ph)
    return h, dh


@pytest.mark.parametrize("version", [2, 3])
def test_cs_is_the_librarys_spread_step_within_1e_12(fmus, version):
    """200 steps of sampled inputs: every output at every communication point within 1e-12 of
    its peak of the library's step_spread on ExactStepper, outputs those of the state before
    any jump (OutputMap with the current h, dh)."""
    h, dh = samples()
    model = PlateModel(P5)
    C, Dh, Dr, y0 = OutputMap(model, XA, YA).matrices
    st = ExactStepper(model)
    st.set_state(st.on_inputs(h[0]))
    fmu = Plate(fmus[version], version)
    fmu.init(h[0], continuous=True)
    got, ref = np.empty((N, len(OUTPUT_NAMES))), np.empty((N, len(OUTPUT_NAMES)))
    for k in range(N):
        fmu.set(INPUT_NAMES, [*h[k], *dh[k]])
        got[k] = fmu.get(OUTPUT_NAMES)
        ref[k] = C @ st.s + Dh @ h[k] + Dr @ dh[k] + y0
        if k < N - 1:
            fmu.step()
            step_spread(st, h[k], dh[k], DT)
    peak = np.abs(ref).max(axis=0)
    peak[peak == 0] = 1.0
    assert np.all(np.abs(got - ref) <= 1e-12 * peak), np.abs(got - ref).max(axis=0) / peak
    assert np.abs(ref[:, OUTPUT_NAMES.index("dw1")]).max() > 1e-3   # it moved


@pytest.mark.parametrize("version", [2, 3])
def test_motions_read_after_dostep_do_not_move_when_inputs_are_set(fmus, version):
    """What a generic master (read every output after doStep, then set every input) needs: with
    continuous_inputs the plate's motions at t_k+1 are the same before and after the new h, dh
    are set; with the default the damper-jump rule moves the rates (a mismatch J jumps dw by
    M^-1 G b J), and the displacements stay."""
    h, dh = samples()
    moved = {}
    for continuous in (True, False):
        fmu = Plate(fmus[version], version)
        fmu.init(h[0], continuous)
        gap = np.zeros(len(MOTIONS))
        peak = np.zeros(len(MOTIONS))
        for k in range(1, 60):
            fmu.set(INPUT_NAMES, [*h[k - 1], *dh[k - 1]])
            fmu.step()
            before = fmu.get(MOTIONS)
            fmu.set(INPUT_NAMES, [*h[k], *dh[k]])
            after = fmu.get(MOTIONS)
            gap = np.maximum(gap, np.abs(after - before))
            peak = np.maximum(peak, np.abs(after))
        moved[continuous] = gap / peak
    assert np.all(moved[True] == 0.0), dict(zip(MOTIONS, moved[True]))
    rates = [i for i, n in enumerate(MOTIONS) if n.startswith("d")]
    assert moved[False][rates].max() > 1e-3
    assert np.all(moved[False][[i for i in range(len(MOTIONS)) if i not in rates]] == 0.0)


def derivative_pairs(fmu: Plate, u: np.ndarray):
    """For each input at the input vector u: (central difference of every output, the FMU's
    fmi2GetDirectionalDerivative), after checking that they agree within 1e-6 of the largest."""
    out = [fmu.vr[n] for n in OUTPUT_NAMES]
    for i, name in enumerate(INPUT_NAMES):
        eps = 1e-6 if i < 4 else 1e-4
        ys = []
        for sign in (1, -1):
            v = u.copy()
            v[i] += sign * eps
            fmu.set(INPUT_NAMES, v)
            ys.append(fmu.get(OUTPUT_NAMES))
        fd = (ys[0] - ys[1]) / (2 * eps)
        fmu.set(INPUT_NAMES, u)
        dd = np.array(fmu.fmu.getDirectionalDerivative(out, [fmu.vr[name]], [1.0]))
        assert np.abs(dd - fd).max() <= 1e-6 * np.abs(fd).max(), name
        yield fd, dd


@pytest.mark.parametrize("continuous", [True, False])
def test_cs_directional_derivatives_are_finite_differences(fmus, continuous):
    """At a communication point after a few steps: d y / d h_j and d y / d dh_j from
    fmi2GetDirectionalDerivative against central differences of the outputs (the jump rule's
    C Br + Dh by default, Dh with continuous inputs: the motions then depend on no input)."""
    h, dh = samples()
    fmu = Plate(fmus[2], 2)
    fmu.init(h[0], continuous)
    for k in range(5):
        fmu.set(INPUT_NAMES, [*h[k], *dh[k]])
        fmu.step()
    u = np.concatenate([h[5], dh[5]])
    for i, (fd, dd) in enumerate(derivative_pairs(fmu, u)):
        dw1 = OUTPUT_NAMES.index("dw1")
        if continuous:
            assert dd[dw1] == 0.0
        elif i < 4:
            assert abs(fd[dw1]) > 1.0   # 1/s: the jump rule, a step of h moves dw at once (b/m)


@pytest.mark.parametrize("ramp", [False, True])
def test_pythonfmu_plate_agrees_with_the_native_one(fmu_dir, fmus, ramp):
    """The pythonfmu plate (numpy: AffinePlate sampled from step_spread, FOHStepper.on_inputs)
    and the native one (C) with continuous_inputs, at rest or riding the initial ramp: every
    output within 1e-12 of its peak over the 200 sampled steps."""
    from fmu_support import Slave, plate_fmu

    h, dh = samples()
    py = Slave(plate_fmu(fmu_dir))
    py.init({**P5.as_dict(), "xA": XA, "yA": YA, "start_on_inputs": True,
             "start_on_ramp": ramp, "continuous_inputs": True}, h[0], dh[0])
    c = Plate(fmus[2], 2)
    c.init(h[0], continuous=True, ramp=ramp, dh0=dh[0])
    got, ref = np.empty((N, len(OUTPUT_NAMES))), np.empty((N, len(OUTPUT_NAMES)))
    for k in range(N):
        py.set_inputs(h[k], dh[k])
        c.set(INPUT_NAMES, [*h[k], *dh[k]])
        got[k], ref[k] = py.y(), c.get(OUTPUT_NAMES)
        if k < N - 1:
            py.step(DT)
            c.step()
    peak = np.abs(ref).max(axis=0)
    peak[peak == 0] = 1.0
    assert np.all(np.abs(got - ref) <= 1e-12 * peak), np.abs(got - ref).max(axis=0) / peak


# --- start_on_ramp: riding the initial ramp ------------------------------------------------------
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("continuous", [False, True])
def test_ramp_start_rides_a_ramp_without_transient(fmus, version, continuous):
    """start_on_inputs with start_on_ramp on inputs that follow the ramp h0 + dh0 t exactly: the
    plate moves as q0 + qd t with K qd = G k dh0 and K q0 = G (k h0 + b dh0) - B qd, solved here
    with numpy from the matrices of plate3dof.model; every output of the body's motion within
    1e-12 of its peak at every point, no transient. At rest on h0 (start_on_ramp false) the
    dampers see dh0 at once and the plate leaves that line by more than 1 % of the peak."""
    model = PlateModel(P5)
    K, B, G, k, b = model.K, model.B, model.G, P5.k, P5.b
    h0 = np.array([3e-3, -1e-3, 2e-3, 4e-3])
    dh0 = np.array([0.05, -0.02, 0.11, 0.03])    # a twisting ramp (not a plane of the supports)
    qd = np.linalg.solve(K, G @ (k * dh0))
    q0 = np.linalg.solve(K, G @ (k * h0 + b * dh0) - B @ qd)
    idx = [OUTPUT_NAMES.index(n) for n in MOTIONS if n not in ("wA", "dwA")]
    gap = {}
    for ramp in (True, False):
        fmu = Plate(fmus[version], version)
        if version == 2:
            fmu.fmu.setupExperiment(startTime=0.0)
            fmu.fmu.enterInitializationMode()
        else:
            fmu.fmu.enterInitializationMode(startTime=0.0)
        fmu.set(list(P5.as_dict()), list(P5.as_dict().values()))
        for name, value in (("start_on_inputs", True), ("start_on_ramp", ramp),
                            ("continuous_inputs", continuous)):
            fmu.fmu.setBoolean([fmu.vr[name]], [value])
        fmu.set(INPUT_NAMES, [*h0, *dh0])
        fmu.fmu.exitInitializationMode()
        got, ref = [], []
        for kk in range(300):
            t = kk * DT
            fmu.set(INPUT_NAMES, [*(h0 + dh0 * t), *dh0])
            got.append(fmu.get(OUTPUT_NAMES)[idx])
            q, v = q0 + qd * t, qd
            w = G.T @ q
            dw = G.T @ v
            ref.append(np.concatenate([q, v, w, dw]))
            fmu.step()
        got, ref = np.array(got), np.array(ref)
        gap[ramp] = (np.abs(got - ref) / np.abs(ref).max(axis=0)).max()
    assert gap[True] <= 1e-12, gap
    assert gap[False] > 1e-2, gap


def test_ramp_start_directional_derivatives_in_initialization_are_finite_differences(fmus):
    """In initialization mode with start_on_ramp the outputs follow the initial state, which
    moves with h and dh: fmi2GetDirectionalDerivative against central differences there."""
    fmu = Plate(fmus[2], 2)
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    params = {**P5.as_dict(), "xA": XA, "yA": YA}
    fmu.set(list(params), list(params.values()))
    for name in ("start_on_inputs", "start_on_ramp"):
        fmu.fmu.setBoolean([fmu.vr[name]], [True])
    u = np.array([3e-3, -1e-3, 2e-3, 4e-3, 0.05, -0.02, 0.11, 0.03])
    for i, (fd, dd) in enumerate(derivative_pairs(fmu, u)):
        if i >= 4:   # the initial rates move with dh: a ramp start, not a start at rest
            assert abs(fd[OUTPUT_NAMES.index("dw")]) > 1e-3


# --- two input rules that do not combine -----------------------------------------------------
@pytest.mark.parametrize("version", [2, 3])
def test_unilateral_with_continuous_inputs_is_refused_with_the_reason(fmus, version):
    """Lift-off steps keep the exact jump rule: both switches on is an error naming both (the
    FMU must not pick one silently), and the instance takes the valid setting after it."""
    from fmpy.fmi1 import FMICallException

    fmu = Plate(fmus[version], version)
    refused = False
    try:
        fmu.fmu.setBoolean([fmu.vr["unilateral"]], [True])
        fmu.init([0.0] * 4, continuous=True)
    except FMICallException:
        refused = True
    assert refused
    assert any("unilateral = true with continuous_inputs = true" in m for m in fmu.logs.errors())
