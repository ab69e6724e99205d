"""vehicle_system_native.ssp (issue 18, item 4): the wagon as a closed loop of native FMUs (track
source, two wheelsets, the plate), against independent values:
- every SSD and SSV of the archive against the SSP 1.0 XSDs (fmpy's and pyssp-standard's);
- the wheelsets' Q0_L, Q0_R against the rigid plate's statics solved here by force and moment
  balance with planar support deflections, their y_L, y_R against the plate's ly;
- a flat start: every component at rest in the one equilibrium of the whole vehicle (wheel
  loads of the 7-DOF model's statics, summing to the total weight written here);
- runs in the project's master and in libcosim against the monolithic 7-DOF model of
  plate3dof.vehicle_system (one exact stepper over all seven DOF, no coupling), on the
  continuous rail (issue 27: a reference sharing no input rule with the FMUs; the wheelsets
  hold the rails quadratically with the sources' ddh) and from the co-simulation's initial
  state (the plate riding the axle boxes' initial ramp, start_on_ramp).
"""
from __future__ import annotations

import math
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from plate3dof.cosim.ssp import SSPRunner, list_variants, pack_ssp, resolve, run_ssp_libcosim
from plate3dof.cosim.ssp_packages import AXLES, VEHICLE_RUNS, packages, vehicle_run
from plate3dof.vehicle_system import wagon_system

from test_ssp_writer import schemas_ok

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from vehicle_ssp import STATE, Study, errors, reference  # noqa: E402

NATIVE_MODELS = ("plate", "source_rail", "source_obstacles", "wheelset", "wheelset_spring")


@pytest.fixture(scope="module")
def native_fmus(tmp_path_factory) -> dict[str, Path]:
    """The host's native FMUs (built here: no pythonfmu needed), by file name."""
    from plate3dof.fmu_build.native import build_natives

    fmu_dir = tmp_path_factory.mktemp("vehicle_fmu")
    return {p.name: p for p in build_natives(fmu_dir, NATIVE_MODELS, platforms="host").values()}


@pytest.fixture(scope="module")
def ssp(tmp_path_factory, native_fmus) -> Path:
    """The package packed with the host's native FMUs only."""
    fmus = native_fmus
    (pkg,) = [p for p in packages() if p.name == "vehicle_system_native"]
    return pack_ssp(tmp_path_factory.mktemp("vehicle_ssp") / pkg.file_name, pkg.default, fmus,
                    dict(pkg.variants))


@pytest.fixture(scope="module")
def study(ssp):
    s = Study(ssp)
    yield s
    s.close()


def test_archive_validates_and_holds_the_variants_the_issue_asks_for(ssp):
    with zipfile.ZipFile(ssp) as zf:
        names = zf.namelist()
        xml = [n for n in names if n.endswith((".ssd", ".ssv"))]
        for n in xml:
            schemas_ok(n[-3:], zf.read(n))
    assert len(xml) == 1 + 5   # SystemStructure, 5 variants (every set inline, per component)
    assert list_variants(ssp) == sorted(["wedge_5kmh", "fra4_80kmh", "fra4_120kmh",
                                         "german_low_160kmh", "dipped_joint_100kmh"])
    assert sorted(n for n in names if n.endswith(".fmu")) == sorted(
        ["resources/Plate3dofNative2.fmu", "resources/Plate3dofWheelset2.fmu",
         "resources/SourceRailNative2.fmu", "resources/SourceObstaclesNative2.fmu"])


@pytest.mark.parametrize("variant", [r.name for r in VEHICLE_RUNS])
def test_wheelsets_carry_the_plates_static_loads_at_its_supports(ssp, variant):
    comps = {n: values for n, (_, values) in resolve(ssp, variant).components.items()}
    p = comps["plate"]
    X = np.array([p["lx1"], -p["lx2"], -p["lx3"], p["lx4"]])
    Y = np.array([p["ly1"], p["ly2"], -p["ly3"], -p["ly4"]])
    k = np.array([p[f"k{j}"] for j in range(1, 5)])
    # rigid plate: deflections planar, Q_j = k_j (a + b X_j + c Y_j); force and moments balance
    A = np.array([[np.sum(k), np.sum(k * X), np.sum(k * Y)],
                  [np.sum(k * X), np.sum(k * X * X), np.sum(k * X * Y)],
                  [np.sum(k * Y), np.sum(k * X * Y), np.sum(k * Y * Y)]])
    mg = p["m"] * p["g"]
    abc = np.linalg.solve(A, [mg, mg * p["ex"], mg * p["ey"]])
    Q0 = k * (abc[0] + abc[1] * X + abc[2] * Y)
    for ws, _, (left, right) in AXLES:
        w = comps[ws]
        assert w["start_on_inputs"] is True
        assert (w["y_L"], w["y_R"]) == (p[f"ly{left}"], p[f"ly{right}"])
        np.testing.assert_allclose([w["Q0_L"], w["Q0_R"]], [Q0[left - 1], Q0[right - 1]], rtol=1e-12)
        assert w["g"] == p["g"]
    assert p["start_on_inputs"] is True
    for n in ("lx1", "lx2", "lx3", "lx4", "ly1", "ly2", "ly3", "ly4"):   # wheel j under support j
        assert comps["track"][n] == p[n]


def test_flat_start_is_the_whole_vehicles_equilibrium(ssp):
    """The dipped joint lies 2 m ahead of the front wheels (72 ms at 100 km/h): until then the
    vehicle stands in its static equilibrium. Each wheelset's N equals the 7-DOF statics (which
    carry the wheelsets' weight, unlike the plate's Q0), the plate's spring forces are zero."""
    with SSPRunner(ssp) as runner:
        res = runner.run("dipped_joint_100kmh", stop_time=0.05, step_size=1e-3,
                         outputs=["plate.w", "plate.phi_x", "plate.S1", "plate.S3", "front.N_L",
                                  "front.N_R", "rear.N_L", "rear.N_R", "front.z", "rear.theta"])
    vs = wagon_system()
    N0 = vs.static_contact_loads[[0, 3, 1, 2]]   # contacts by wheel j = support j: 1, 4 front; 2, 3 rear
    m_ws = [resolve(ssp, "dipped_joint_100kmh").components[w][1]["m_ws"] for w in ("front", "rear")]
    comps = resolve(ssp, "dipped_joint_100kmh").components
    total = (comps["plate"][1]["m"] + sum(m_ws)) * comps["plate"][1]["g"]
    N = np.column_stack([res[c] for c in ("front.N_L", "front.N_R", "rear.N_L", "rear.N_R")])
    np.testing.assert_allclose(N.sum(axis=1), total, rtol=1e-12)
    np.testing.assert_allclose(N, np.broadcast_to(N0, N.shape), rtol=1e-12)
    for c in ("plate.w", "plate.phi_x", "front.z", "rear.theta"):
        assert np.abs(res[c]).max() < 1e-14, c
    for c in ("plate.S1", "plate.S3"):
        assert np.abs(res[c]).max() < 1e-8 * total, c


def test_random_track_start_plate_and_wheelsets_on_the_ramp(ssp):
    """On FRA 4 the rails move at t0. The wheelsets start riding the ramp (their velocity the
    rails' rate seen through their kinematics), the plate riding the axle boxes' ramp (its
    start_on_ramp; the rates against the whole vehicle's steady state are in
    test_ssp_parameter_sets); the loop's start values agree: the plate's S_j at t0 are the
    springs' forces k_j (h_j - w_j) + b_j (dh_j - dw_j) of those heights, rates and plate
    motion."""
    with SSPRunner(ssp) as runner:
        res = runner.run("fra4_120kmh", stop_time=0.002, step_size=1e-3,
                         outputs=STATE + [f"plate.{n}{j}" for n in ("S", "w", "h", "dh")
                                          for j in range(1, 5)] + ["track.dh1", "track.dh4"]
                         + [f"plate.dw{j}" for j in range(1, 5)])
    p = resolve(ssp, "fra4_120kmh").components["plate"][1]
    assert abs(res["plate.dw"][0]) > 0.05   # moving with the rails (m/s), not at rest
    for j in range(1, 5):
        S = (p[f"k{j}"] * (res[f"plate.h{j}"][0] - res[f"plate.w{j}"][0])
             + p[f"b{j}"] * (res[f"plate.dh{j}"][0] - res[f"plate.dw{j}"][0]))
        assert abs(res[f"plate.S{j}"][0] - S) <= 1e-9 * abs(S)
    # front wheelset's rates from its two rails: dz = (dr_L + dr_R)/2 (contacts at +-e0)
    assert math.isclose(res["front.dz"][0], (res["track.dh1"][0] + res["track.dh4"][0]) / 2,
                        rel_tol=1e-6)


@pytest.fixture(scope="module")
def fra4(study):
    run = vehicle_run("fra4_120kmh")
    return {dt: study.case(run, dt, 0.5) for dt in (1e-3, 5e-4)}


def test_project_master_against_the_monolithic_model_at_1ms(fra4):
    """Jacobi (inputs set before the outputs that depend on them are read) within the issue's
    displacement goal; the iterative scheme within both goals (2e-4 of peak, forces 0.2 %)."""
    e = fra4[1e-3]
    assert e["jacobi"]["w"] < 2e-4 and e["jacobi"]["S"] < 5e-3
    assert e["iterative"]["w"] < 2e-4 and e["iterative"]["S"] < 2e-3
    # first order in dt for the held spring forces (Jacobi)
    assert math.log2(e["jacobi"]["S"] / fra4[5e-4]["jacobi"]["S"]) > 0.8


def test_gauss_seidel_force_package_is_jacobis_and_why(fra4):
    """Gauss-Seidel steps the wheelsets first and hands the plate h_j(t_k) with the secant rate
    to their new h_j: the plate's hold ends where they are (no extrapolation, no damper jump),
    so what is left of its force error is what it shares with Jacobi, the wheelsets holding
    Q_j(t_k) over the step: within the displacement goal, forces within 5 % of Jacobi's (0.284
    against 0.278 % at 1 ms), first order; the iterative scheme, which hands the wheelsets the
    mean Q_j over the step, is 2.7 times closer. (Handing the plate h_j(t_k + dt) for the step
    from t_k gave 2.0e-2 of the peak and 38 %.)"""
    e = fra4[1e-3]
    assert e["gauss-seidel"]["w"] < 2e-4
    assert abs(e["gauss-seidel"]["S"] / e["jacobi"]["S"] - 1) < 0.05
    assert math.log2(e["gauss-seidel"]["S"] / fra4[5e-4]["gauss-seidel"]["S"]) > 0.8
    assert e["iterative"]["S"] < 0.5 * e["gauss-seidel"]["S"]


def test_libcosim_runs_it_and_converges(fra4):
    """libcosim (a generic Jacobi master: every output read right after doStep, then every input
    set) runs the package. Its displacements are within the goal against the continuous rail at
    1 ms (measured 4.3e-5, 0.5 ms 1.7e-5; before issue 27 4.7e-4 and 1.0e-4: the wheelsets'
    rates read right after doStep carried the jump to their own stale rail input, -b_c dr dt);
    the plate's support forces it reads belong to the previous step's inputs (S depends on dh
    directly), so they are off by O(dt) (3.7 % at 1 ms)."""
    a, b = fra4[1e-3]["libcosim"], fra4[5e-4]["libcosim"]
    assert a["w"] < 1e-4 and b["w"] < a["w"]
    assert 0.8 < math.log2(a["S"] / b["S"]) < 1.2


def test_libcosim_with_the_plate_as_it_ships_goes_unstable_at_1_5ms(study):
    """The issue's instability of a generic Jacobi master: after the dipped joint the springs'
    force decays at 1 ms and grows at 1.5 ms (the project's master, which reads the support
    forces after setting the axle-box motion, decays)."""
    run = vehicle_run("dipped_joint_100kmh")
    assert not study.stable(run, 1.5e-3, 3.0, "libcosim")
    assert study.stable(run, 1.5e-3, 3.0, "jacobi")
    assert study.stable(run, 1e-3, 3.0, "libcosim")


def test_libcosim_is_the_generic_jacobi_order(ssp, study):
    """libcosim (C++) and the project's master in the generic order (exchange='generic': every
    output read right after doStep, then every input set) step the same FMUs to the same
    states: the displacements agree to rounding. libcosim's observer records the outputs before
    the new inputs are set, so its S_j (direct feedthrough from dh_j) are the old inputs'."""
    cols = [f"plate.w{j}" for j in range(1, 5)] + ["plate.phi_x"]
    gen = study.runner.run("fra4_120kmh", stop_time=0.3, step_size=1e-3, outputs=cols,
                           scheme="jacobi", exchange="generic")
    lc = run_ssp_libcosim(ssp, "fra4_120kmh", outputs=cols, stop_time=0.3, step_size=1e-3)
    np.testing.assert_allclose(lc["time"], gen["time"][1:], rtol=0, atol=1e-12)   # integer ns there
    for c in cols:
        assert np.abs(lc[c] - gen[c][1:]).max() <= 1e-12 * np.abs(gen[c]).max(), c


# --- vehicle_system_motion_native.ssp: the package for generic masters -------------------------
MOTIONS = [f"plate.{n}{j}" for n in ("w", "dw") for j in range(1, 5)] + [
    f"{ws}.{n}_{side}" for ws, _, _ in AXLES for n in ("h", "dh") for side in ("L", "R")]


@pytest.fixture(scope="module")
def motion_ssp(tmp_path_factory, native_fmus) -> Path:
    (pkg,) = [p for p in packages() if p.name == "vehicle_system_motion_native"]
    return pack_ssp(tmp_path_factory.mktemp("vehicle_motion_ssp") / pkg.file_name, pkg.default,
                    native_fmus, dict(pkg.variants))


def spring_forces(res, plate: dict) -> dict[int, np.ndarray]:
    """{j: S_j} computed here from recorded motions only: k_j (h_j - w_j) + b_j (dh_j - dw_j)
    with the wheelsets' axle-box h, dh and the plate's w_j, dw_j (all states, no direct
    feedthrough, so a generic master records them at the same instant)."""
    out = {}
    for ws, _, (left, right) in AXLES:
        for side, j in (("L", left), ("R", right)):
            out[j] = (plate[f"k{j}"] * (res[f"{ws}.h_{side}"] - res[f"plate.w{j}"])
                      + plate[f"b{j}"] * (res[f"{ws}.dh_{side}"] - res[f"plate.dw{j}"]))
    return out


def test_motion_package_validates_and_carries_the_plates_springs(motion_ssp, ssp):
    """Same variants as the force package, XSD-valid, native FMUs only (Python-free), and one
    spring per support: each wheelset's k_L, k_R, b_L, b_R are the plate's k_j, b_j above it,
    its Q0, y those of the force package's wheelset (checked against the statics above). The
    plate is the force package's with continuous_inputs (its h, dh are the wheelsets' states)
    and start_on_ramp (it starts riding the initial ramp, as the wheelsets do; so does the force
    package's plate)."""
    with zipfile.ZipFile(motion_ssp) as zf:
        names = zf.namelist()
        xml = [n for n in names if n.endswith((".ssd", ".ssv"))]
        for n in xml:
            schemas_ok(n[-3:], zf.read(n))
    assert len(xml) == 1 + 5
    assert list_variants(motion_ssp) == sorted(r.name for r in VEHICLE_RUNS)
    assert sorted(n for n in names if n.endswith(".fmu")) == sorted(
        ["resources/Plate3dofNative2.fmu", "resources/Plate3dofWheelsetSpring2.fmu",
         "resources/SourceRailNative2.fmu", "resources/SourceObstaclesNative2.fmu"])
    for run in VEHICLE_RUNS:
        comps = {n: values for n, (_, values) in resolve(motion_ssp, run.name).components.items()}
        forced = {n: values for n, (_, values) in resolve(ssp, run.name).components.items()}
        p = comps["plate"]
        own = ("continuous_inputs",)
        assert {k: v for k, v in p.items() if k not in own} == forced["plate"]
        assert comps["track"] == forced["track"]
        assert p["start_on_inputs"] is True and p["start_on_ramp"] is True and p["continuous_inputs"] is True
        assert not set(own) & set(forced["plate"])   # the force package: the exact rule
        for ws, _, (left, right) in AXLES:
            w = comps[ws]
            assert (w["k_L"], w["k_R"], w["b_L"], w["b_R"]) == (
                p[f"k{left}"], p[f"k{right}"], p[f"b{left}"], p[f"b{right}"])
            assert w["b_L"] > 0   # the damped wagon: the dampers are carried too
            # the loop inputs' start values differ with the coupling (w, dw here, Q there)
            mine = ("k_L", "k_R", "b_L", "b_R", "w_L", "w_R", "dw_L", "dw_R")
            assert {k: v for k, v in w.items() if k not in mine} == {
                k: v for k, v in forced[ws].items() if k not in ("Q_L", "Q_R")}


@pytest.mark.parametrize("dt", [1e-4, 2e-4, 5e-4, 1e-3, 1.4e-3, 1.5e-3, 2e-3, 3e-3, 5e-3, 1e-2])
def test_motion_package_is_stable_in_libcosim(motion_ssp, dt):
    """libcosim on the dipped joint, 3 s: the springs' forces (from the recorded motions, and
    the plate's S_j as libcosim records them) decay to the static level (S_j = 0) after the
    joint, on the grid of benchmarks/vehicle_ssp.py from 0.1 to 10 ms (1.4 to 2 ms: the
    force-coupled package's unstable window)."""
    run = vehicle_run("dipped_joint_100kmh")
    plate = resolve(motion_ssp, run.name).components["plate"][1]
    lc = run_ssp_libcosim(motion_ssp, run.name, outputs=MOTIONS + [f"plate.S{j}" for j in range(1, 5)],
                          stop_time=dt * round(3.0 / dt), step_size=dt)
    S = spring_forces(lc, plate)
    for force in (np.column_stack(list(S.values())),
                  np.column_stack([lc[f"plate.S{j}"] for j in range(1, 5)])):
        peak = np.abs(force).max(axis=1)
        assert np.all(np.isfinite(peak))
        n = len(peak)
        # the joint did excite it: the 7-DOF model's peak |S_j| over the 2 mrad joint is 2.6 kN
        # (0.3 % of it is left in the last fifth); 13 kN over the 10 mrad joint of before
        assert peak[:n // 2].max() > 2e3
        assert peak[-n // 5:].max() < 0.01 * peak[:n // 2].max(), dt
        assert peak[-n // 5:].max() < peak[-2 * n // 5:-n // 5].max()   # still decaying


def ramp_state(name: str) -> np.ndarray:
    """The 7-DOF wagon's steady response to the rails' initial ramp r0 + dr0 t (its on_ramp)."""
    from vehicle_ssp import profile

    prof = profile(vehicle_run(name))
    return wagon_system().system.on_ramp(prof.h(np.zeros(1))[0], prof.dh(np.zeros(1))[0])


@pytest.mark.parametrize("name", ["fra4_120kmh", "german_low_160kmh"])
def test_motion_package_starts_in_the_vehicles_steady_state_on_the_moving_rails(motion_ssp, name):
    """Issue 18's initialization on a random track, whose rails move at t0: every component
    starting on its inputs' ramp (the plate with start_on_ramp, the wheelsets), the project's
    master's loop converged, the start is the 7-DOF model's steady response to the rails' ramp
    (LinearSystem.on_ramp of the whole vehicle, solved in one piece) within 1e-9 of each
    coordinate's and each rate's largest magnitude. (Measured: 1e-12 m, 1e-12 m/s.)"""
    with SSPRunner(motion_ssp) as runner:
        own = runner.run(name, stop_time=2e-3, step_size=1e-3, outputs=STATE)
    got = np.array([own[c][0] for c in STATE])
    x = ramp_state(name)
    assert np.abs(got - x)[:7].max() <= 1e-9 * np.abs(x[:7]).max()
    assert np.abs(got - x)[7:].max() <= 1e-9 * np.abs(x[7:]).max()
    assert np.abs(x[7:]).max() > 1e-2   # the rails do move (m/s): at rest would not be this


@pytest.fixture(scope="module")
def motion_errors(motion_ssp):
    """{variant: {dt: (w error, S error from motions), 'own': S error of the project's master}}
    against the 7-DOF model on the continuous rail (vehicle_ssp.reference: no input rule shared
    with the FMUs; issue 27), started in its steady state on the rails' initial ramp
    (ramp_state; the co-simulation starts there, test above), 0.5 s."""
    out = {}
    with SSPRunner(motion_ssp) as runner:
        for name in ("fra4_120kmh", "german_low_160kmh"):
            run = vehicle_run(name)
            plate = resolve(motion_ssp, name).components["plate"][1]
            out[name] = {}
            for dt in (1e-3, 5e-4):
                own = runner.run(name, stop_time=0.5, step_size=dt, outputs=STATE + MOTIONS)
                schemes = {scheme: runner.run(name, stop_time=0.5, step_size=dt, outputs=MOTIONS,
                                              scheme=scheme)
                           for scheme in ("gauss-seidel", "iterative")}
                ref = reference(run, dt, 0.5, ramp_state(name))
                lc = run_ssp_libcosim(motion_ssp, name, outputs=STATE + MOTIONS[8:] + [
                    f"plate.w{j}" for j in range(1, 5)] + [f"plate.dw{j}" for j in range(1, 5)],
                    stop_time=0.5, step_size=dt)
                for label, res, first in (("libcosim", lc, 1), ("own", own, 0),
                                          *((k, v, 0) for k, v in schemes.items())):
                    n = len(res)
                    ew = max(np.abs(res[f"plate.w{j}"] - ref[f"w{j}"][first:first + n]).max()
                             / np.abs(ref[f"w{j}"]).max() for j in range(1, 5))
                    eS = max(np.abs(S - ref[f"S{j}"][first:first + n]).max()
                             / np.abs(ref[f"S{j}"]).max()
                             for j, S in spring_forces(res, plate).items())
                    out[name][label, dt] = (ew, eS)
    return out


@pytest.mark.parametrize("variant", ["fra4_120kmh", "german_low_160kmh"])
def test_motion_package_displacements_in_libcosim_within_the_goal_at_1ms(motion_errors, variant):
    """The issue's displacement goal in libcosim at 1 ms: within 2e-4 of the peak, second order
    (measured against the continuous rail, the rails' ddh connected: 7.1e-5 on FRA 4 at
    120 km/h, 1.3e-4 on German low at 160 km/h)."""
    e = motion_errors[variant]
    assert e["libcosim", 1e-3][0] < 2e-4
    assert math.log2(e["libcosim", 1e-3][0] / e["libcosim", 5e-4][0]) > 1.7


@pytest.mark.parametrize("variant", ["fra4_120kmh", "german_low_160kmh"])
def test_motion_package_forces_in_libcosim_within_the_goal_at_1ms(motion_errors, variant):
    """The issue's force goal in libcosim at 1 ms: the springs' forces from libcosim's recorded
    motions within 0.2 % of the peak, second order (measured against the continuous rail with
    the rails' ddh connected: 0.016 % on FRA 4 at 120 km/h, 0.026 % on German low at 160 km/h;
    with the first-order rail hold against its own rail samples 0.11 / 0.13 %, against the
    continuous rail 0.64 %; 0.50 / 0.56 % with the plate's exact jump rule and the wheelsets
    ramping out libcosim's last start values, a floor that did not fall with dt)."""
    e = motion_errors[variant]
    assert e["libcosim", 1e-3][1] < 2e-3
    assert math.log2(e["libcosim", 1e-3][1] / e["libcosim", 5e-4][1]) > 1.7


@pytest.mark.parametrize("variant", ["fra4_120kmh", "german_low_160kmh"])
def test_motion_package_forces_in_the_project_master_within_the_goal_at_1ms(motion_errors, variant):
    """The same package in the project's master (Jacobi): the springs' forces within 0.2 %,
    second order."""
    e = motion_errors[variant]
    assert e["own", 1e-3][1] < 2e-3
    assert math.log2(e["own", 1e-3][1] / e["own", 5e-4][1]) > 1.7


@pytest.mark.parametrize("variant", ["fra4_120kmh", "german_low_160kmh"])
@pytest.mark.parametrize("scheme", ["gauss-seidel", "iterative"])
def test_motion_package_other_schemes_within_both_goals_at_1ms(motion_errors, variant, scheme):
    """Gauss-Seidel and the iterative scheme on the motion package: displacements within 2e-4
    and the springs' forces within 0.2 % of the peak at 1 ms, second order (measured on FRA 4
    at 120 km/h against the continuous rail: 2.6e-5 and 0.015 % both). Each hands a loop input that comes with its rate
    (h_j, dh_j; w, dw) its value at t_k with the secant rate to the value at t_k + dt; before,
    Gauss-Seidel set the new value itself (a shift by one step: 1.9e-2, 4.8 %) and the iterative
    scheme the mean of both ends (4.9e-3, 1.1 %)."""
    e = motion_errors[variant]
    assert e[scheme, 1e-3][0] < 2e-4 and e[scheme, 1e-3][1] < 2e-3
    assert math.log2(e[scheme, 1e-3][0] / e[scheme, 5e-4][0]) > 1.7
    assert math.log2(e[scheme, 1e-3][1] / e[scheme, 5e-4][1]) > 1.7


def test_libcosim_records_the_plates_direct_feedthrough_forces_one_step_stale(motion_ssp):
    """Why the plate's forces above come from the motions: libcosim's observer samples after
    doStep and before the new inputs are set, so an output with direct feedthrough shows the
    old input. The plate's S_j as recorded equals the spring force of the plate's new w_j, dw_j
    and the previous row's axle-box h_j, dh_j. The wheelsets record at the end of their
    inputs' hold instead (issue 27): the wheelset's S_L is that of its new h_L, dh_L and the
    plate's w, dw extrapolated quadratically from the previous two rows, w + dw dt + a dt^2/2,
    dw + a dt with a = (dw_k - dw_k-1) / dt, which is closer to the fresh force than the stale
    one by more than ten times."""
    name = "fra4_120kmh"
    dt = 1e-3
    plate = resolve(motion_ssp, name).components["plate"][1]
    lc = run_ssp_libcosim(motion_ssp, name, outputs=MOTIONS + ["plate.S1", "front.S_L"],
                          stop_time=0.1, step_size=dt)
    k, b = plate["k1"], plate["b1"]
    h, dh, w, dw = (lc[c] for c in ("front.h_L", "front.dh_L", "plate.w1", "plate.dw1"))
    stale_plate = k * (h[:-1] - w[1:]) + b * (dh[:-1] - dw[1:])
    a = (dw[1:-1] - dw[:-2]) / dt
    w_e, dw_e = w[1:-1] + dw[1:-1] * dt + 0.5 * a * dt * dt, dw[1:-1] + a * dt
    held_ws = k * (h[2:] - w_e) + b * (dh[2:] - dw_e)
    stale_ws = k * (h[1:] - w[:-1]) + b * (dh[1:] - dw[:-1])
    peak = np.abs(lc["plate.S1"]).max()
    np.testing.assert_allclose(lc["plate.S1"][1:], stale_plate, rtol=0, atol=1e-9 * peak)
    np.testing.assert_allclose(lc["front.S_L"][2:], held_ws, rtol=0, atol=1e-9 * peak)
    fresh = spring_forces(lc, plate)[1]
    assert np.abs(lc["plate.S1"][1:] - fresh[1:]).max() > 1e-3 * peak   # the staleness is visible
    assert (np.abs(lc["front.S_L"][2:] - fresh[2:]).max()
            < 0.1 * np.abs(stale_ws - fresh[1:]).max())


def test_libcosim_records_the_states_the_project_master_records(motion_ssp):
    """On the flat start (dipped joint) libcosim's recorded motions equal the project's master
    in the generic order (exchange='generic') to rounding, the plate's rates dw_j included: with
    continuous_inputs nothing the plate outputs moves when libcosim sets the new h_j, dh_j after
    recording (with the exact jump rule dw_j moved by several per cent of the peak). On a random
    track too, since the sets give the loop's inputs start values that agree with the vehicle's
    steady state (ramp_inputs): before, libcosim's finite exchanges started 5e-6 (FRA 4) of the
    peak off the project master's converged start (measured now: 4e-13)."""
    dt, stop = 1e-3, 0.5
    for name, tol in (("dipped_joint_100kmh", 1e-12), ("fra4_120kmh", 1e-9)):
        with SSPRunner(motion_ssp) as runner:
            gen = runner.run(name, stop_time=stop, step_size=dt, outputs=MOTIONS, scheme="jacobi",
                             exchange="generic")
        lc = run_ssp_libcosim(motion_ssp, name, outputs=MOTIONS, stop_time=stop, step_size=dt)
        for c in MOTIONS:
            d = np.abs(lc[c] - gen[c][1:]).max() / np.abs(gen[c]).max()
            assert d < tol, (name, c, d)


def test_libcosim_records_right_wheel_loads_and_spring_forces_at_1ms(motion_ssp):
    """Issue 27 (items 1 and 2): what libcosim records of the wheelsets, against the 7-DOF wagon
    on the continuous rail (vehicle_ssp.reference: no input rule shared with the FMUs) from the
    steady state of the rails' initial ramp, FRA 4 at 120 km/h, 1 ms, 1 s: the wheel loads
    within |dN/N0 - reference| <= 0.01 of the static wheel load, the wheelsets' S_L, S_R within
    0.2 % of the peak. Before (rails held r + dr tau, outputs of the stale inputs): the loads
    off by 680-920 %, S by 0.55 %. Measured: benchmarks/closed_loop_recorded_results.txt."""
    name, dt, stop = "fra4_120kmh", 1e-3, 1.0
    wheels = {f"{ws}.{n}_{side}": (n, j) for ws, _, (left, right) in AXLES
              for side, j in (("L", left), ("R", right)) for n in ("N", "S")}
    lc = run_ssp_libcosim(motion_ssp, name, outputs=list(wheels), stop_time=stop, step_size=dt)
    ref = reference(vehicle_run(name), dt, stop, ramp_state(name))
    N0 = np.asarray(wagon_system().static_contact_loads)
    n = len(lc)
    assert n == round(stop / dt)
    for c, (q, j) in wheels.items():
        want = ref[f"{q}{j}"][1:1 + n]     # libcosim's rows start at t0 + dt
        err = np.abs(np.asarray(lc[c]) - want).max()
        if q == "N":
            assert err / N0[j - 1] <= 0.01, (c, err / N0[j - 1])
        else:
            assert err <= 2e-3 * np.abs(want).max(), (c, err / np.abs(want).max())


# --- issue 27: every variant inside the model (no linear contact in tension) -------------------
CONTACT_PACKAGES = ("railway_wagon_native", "vehicle_system_native", "vehicle_system_motion_native")
SHIPPED = [(p.name, v) for p in packages() if p.name in CONTACT_PACKAGES for v in p.variants]


@pytest.fixture(scope="module")
def shipped(tmp_path_factory, native_fmus) -> dict[str, Path]:
    """Every native package with linear contacts (the plate alone on its springs, and the two
    vehicle packages), packed with the host's native FMUs."""
    out = tmp_path_factory.mktemp("shipped")
    return {p.name: pack_ssp(out / p.file_name, p.default, native_fmus, dict(p.variants))
            for p in packages() if p.name in CONTACT_PACKAGES}


@pytest.mark.parametrize("package, variant", SHIPPED)
def test_every_shipped_variant_keeps_its_linear_contacts_pressed(shipped, package, variant):
    """Every variant of every package with contacts, run in the project's master at 1 ms for its
    default duration: every recorded wheel load N_L, N_R of a linear (two-sided) contact > 0,
    of a unilateral one >= 0, every spring load Q_j > 0 (the plate alone stands on them), and
    the runner flags no contact. (Before issue 27: the wedge's drop pulled front.N_L to
    -2.97e7 N at 1.080 s and plate.Q1 to -1.46e6 N, the 10 mrad dipped joint rear.N_R to
    -9.55e4 N at 0.436 s; now the least wheel load is 2.55e4 N, FRA 4 at 120 km/h.)"""
    ssp = shipped[package]
    r = resolve(ssp, variant)
    loads = [f"plate.Q{j}" for j in range(1, 5)] + [
        f"{ws}.{n}" for ws, _, _ in AXLES if ws in r.components for n in ("N_L", "N_R")]
    with SSPRunner(ssp) as runner:
        res = runner.run(variant, step_size=1e-3, outputs=loads)
        assert runner.flags == []
    assert res["time"][-1] == pytest.approx(r.stop_time, abs=1e-9)
    for c in loads:
        if r.components[c.partition(".")[0]][1].get("unilateral", False):
            assert res[c].min() >= 0, (c, res[c].min())
        else:
            assert res[c].min() > 0, (c, res[c].min(), res["time"][np.argmin(res[c])])


@pytest.mark.parametrize("name", ["wedge_5kmh", "dipped_joint_100kmh"])
def test_obstacle_variants_keep_every_wheel_loaded_in_the_monolithic_model(name):
    """The same, with a margin, independent of the FMUs: the 7-DOF model (plate3dof.
    vehicle_system, one exact stepper over the whole vehicle) on the variant's rails sampled at
    0.25 ms (a kink of the obstacles between two samples of the FMUs' 1 ms grid shows here),
    starting riding the rails: every wheel keeps at least 0.45 of its static load N0_j
    (measured: the wedge climbed and rolled down 0.671, the 2 mrad dipped joint 0.512; the
    wedge's drop was -237 N0, the 10 mrad joint -1.44 N0)."""
    from vehicle_ssp import profile

    from plate3dof.vehicle_system import simulate_vehicle

    run, vs, dt = vehicle_run(name), wagon_system(), 2.5e-4
    prof = profile(run)
    t = dt * np.arange(int(round(run.stop_time / dt)) + 1)
    res = simulate_vehicle(vs, prof.h(t), prof.dh(t), dt, on_inputs=True)
    N = np.column_stack([res[f"N{j}"] for j in range(1, 5)])
    ratio = (N / vs.static_contact_loads).min()
    assert ratio >= 0.45, ratio
    assert (N / vs.static_contact_loads).max() > 1.2   # the track does load the wheels


# --- the SSP runner's contact flags (plate3dof.validity.contact_flags) -------------------------
@pytest.fixture(scope="module")
def lifting(tmp_path_factory, native_fmus) -> Path:
    from support.lifting import lifting_ssp

    return lifting_ssp(tmp_path_factory.mktemp("lifting") / "lifting.ssp", native_fmus)


def _first_below(res, name: str, columns) -> float:
    """The first time any of `columns` of the 7-DOF result is below 0."""
    bad = np.column_stack([res[c] < 0 for c in columns]).any(axis=1)
    assert bad.any(), name
    return float(res.t[np.argmax(bad)])


def test_runner_flags_a_linear_contact_in_tension_and_a_wheel_that_lifts(lifting):
    """The 10 mrad joint lifts every wheel. With the linear contacts the runner flags each
    wheelset contact_tension, naming the output and the first recorded time a load was below 0;
    with unilateral wheelsets it flags each liftoff. The times against the 7-DOF model on the
    same rail samples (its linear N_j below 0; its unilateral contacts' first opening event),
    within a step; the flags are ValidityWarnings too, and the columns returned are those asked
    for (the contact outputs are recorded besides)."""
    from support.lifting import STOP, lifting_run
    from vehicle_ssp import profile

    from plate3dof.validity import ValidityWarning
    from plate3dof.vehicle_system import simulate_vehicle

    dt, vs = 1e-3, wagon_system()
    prof = profile(lifting_run("joint"))
    t = dt * np.arange(int(round(STOP / dt)) + 1)
    lin = simulate_vehicle(vs, prof.h(t), prof.dh(t), dt, on_inputs=True)
    uni = simulate_vehicle(vs, prof.h(t), prof.dh(t), dt, on_inputs=True, unilateral=True)
    opens = {}
    for e in uni.events:   # contact i is wheel i + 1: front 1 and 4, rear 2 and 3
        if not e.closing:
            opens.setdefault("front" if e.element in (0, 3) else "rear", e.t)
    expected = {"front": (_first_below(lin, "front", ("N1", "N4")), opens["front"]),
                "rear": (_first_below(lin, "rear", ("N2", "N3")), opens["rear"])}
    with SSPRunner(lifting) as runner:
        with pytest.warns(ValidityWarning) as warned:
            res = runner.run("joint_linear", outputs=["plate.w"])
            tension = runner.flags
            runner.run("joint_unilateral", outputs=["plate.w"])
            lifted = runner.flags
        assert res.dtype.names == ("time", "plate.w")
    assert [str(w.message) for w in warned] == [str(f) for f in tension + lifted]
    assert [f.code for f in tension] == ["contact_tension"] * 2
    assert [f.code for f in lifted] == ["liftoff"] * 2
    for flags, which in ((tension, 0), (lifted, 1)):
        for f, ws in zip(flags, ("front", "rear")):
            assert f.message.startswith(f"{ws}.")
            at = float(f.message.split(" at t = ")[1].split(" s")[0])
            ref = expected[ws][which]
            assert ref - 1e-9 <= at <= ref + dt + 1e-9, (f, ref)


def test_runner_flags_nothing_where_every_wheel_stays_on_the_rail(lifting):
    """The shipped 2 mrad joint, linear contacts, and the same with the unilateral wheelsets of
    the lifting package's other variant: no flag, no ValidityWarning."""
    import warnings

    from plate3dof.validity import ValidityWarning

    with SSPRunner(lifting) as runner, warnings.catch_warnings():
        warnings.simplefilter("error", ValidityWarning)
        runner.run("dipped_joint_100kmh", outputs=["plate.w"])
        assert runner.flags == []
        shallow = resolve(lifting, "dipped_joint_100kmh").components["track"][1]["obstacles"]
        runner.run("joint_unilateral", outputs=["plate.w"], start_values={"track": {"obstacles": shallow}})
        assert runner.flags == []
