"""The vehicle packages fully parameterised in every master (issue 27, items 3 and 4): what ecos,
libcosim and the project's runner apply of each variant, read back from the FMUs after init
with each master's own getter, against values computed here from plate3dof.vehicles (the
rigid plate's statics by force and moment balance, not the SSD's numbers); the first samples
against the 7-DOF model's static loads and its steady response to the rails' initial ramp; the
force package's start and which package is stable in generic masters.

ecos reads only an archive's SystemStructure.ssd and applies one parameter set, named at
init; libcosim (through libcosimpy) applies each component's first binding of the SSD it
opens; the runner applies the bindings in order (SSP) or one named set (parameter_set).
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from plate3dof.cosim.ssp import (SSPRunner, ecos_target, masters_note, parameter_set_names, resolve,
                                 run_ssp_ecos, run_ssp_libcosim)
from plate3dof.cosim.ssp_packages import (AXLES, DEFAULT_VEHICLE_RUN, VEHICLE_RUNS, ramp_inputs,
                                          vehicle_run)
from plate3dof.vehicle_system import wagon_system
from plate3dof.vehicles import KMH, wagon

from test_ssp_vehicle import motion_ssp, native_fmus, ssp  # noqa: F401  (module fixtures)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from vehicle_ssp import STATE, profile  # noqa: E402

needs_ecos = pytest.mark.needs_tool("libtbb12")
PACKAGES = ("ssp", "motion_ssp")


def statics_Q0() -> np.ndarray:
    """Static support loads of the wagon's rigid plate: planar deflections, Q_j = k_j (a + b X_j
    + c Y_j), force and both moments in balance (m g at the gravity centre ex, ey)."""
    p = wagon(damped=True)
    X = np.array([p.lx1, -p.lx2, -p.lx3, p.lx4])
    Y = np.array([p.ly1, p.ly2, -p.ly3, -p.ly4])
    k = np.array([p.k1, p.k2, p.k3, p.k4])
    A = np.array([[k.sum(), (k * X).sum(), (k * Y).sum()],
                  [(k * X).sum(), (k * X * X).sum(), (k * X * Y).sum()],
                  [(k * Y).sum(), (k * X * Y).sum(), (k * Y * Y).sum()]])
    mg = p.m * p.g
    a, b, c = np.linalg.solve(A, [mg, mg * p.ex, mg * p.ey])
    return k * (a + b * X + c * Y)


READBACK = ([f"{ws}.Q0_{s}" for ws, _, _ in AXLES for s in "LR"]
            + [f"{ws}.start_on_inputs" for ws, _, _ in AXLES]
            + ["plate.m", "plate.k1", "plate.start_on_inputs", "plate.start_on_ramp", "track.v"])


def expected(variant: str) -> dict[str, float]:
    Q0 = statics_Q0()
    out = {}
    for ws, _, (left, right) in AXLES:
        out[f"{ws}.Q0_L"], out[f"{ws}.Q0_R"] = Q0[left - 1], Q0[right - 1]
        out[f"{ws}.start_on_inputs"] = True
    p = wagon(damped=True)
    out.update({"plate.m": p.m, "plate.k1": p.k1, "plate.start_on_inputs": True,
                "plate.start_on_ramp": True, "track.v": vehicle_run(variant).speed_kmh * KMH})
    return out


def check_readback(res, variant: str, master: str) -> None:
    bad = {c: (float(res[c][0]), v) for c, v in expected(variant).items()
           if not np.isclose(float(res[c][0]), float(v), rtol=1e-12, atol=0)}
    assert not bad, f"{master}, {variant}: held (value, expected): {bad}"


def test_ecos_set_names_are_the_variant_names(ssp, motion_ssp):
    """Every component of SystemStructure.ssd binds first the default variant and carries a set
    named after each variant on the same FMUs (the rail variants); ecos runs those from the
    archive itself, the others (another track FMU) from their own SSD."""
    rail = sorted(r.name for r in VEHICLE_RUNS if r.source == "rail")
    for pkg in (ssp, motion_ssp):
        for comp, names in parameter_set_names(pkg).items():
            assert names[0] == names[-1] == DEFAULT_VEHICLE_RUN, comp
            assert sorted(set(names)) == rail, comp
        with tempfile.TemporaryDirectory() as tmp:
            for run in VEHICLE_RUNS:
                archive, pset = ecos_target(pkg, run.name, Path(tmp))
                assert pset == run.name
                assert (archive == Path(pkg)) == (run.source == "rail")


@needs_ecos
@pytest.mark.parametrize("package", PACKAGES)
@pytest.mark.parametrize("variant", [None, "fra4_80kmh", "dipped_joint_100kmh"])
def test_ecos_applies_every_value_of_the_variant(request, package, variant):
    """On today's packages ecos held rear.Q0_L = 116078.46 N (the FMU's default) instead of
    81808.86 N and start_on_inputs = false: the set it applied by name held the track and the
    plate only."""
    pkg = request.getfixturevalue(package)
    res = run_ssp_ecos(pkg, variant, outputs=READBACK, stop_time=1e-3, step_size=1e-3)
    check_readback(res, variant or DEFAULT_VEHICLE_RUN, "ecos")


@pytest.mark.parametrize("package", PACKAGES)
@pytest.mark.parametrize("variant", [None, "fra4_80kmh", "dipped_joint_100kmh"])
def test_libcosim_and_the_runner_apply_every_value_of_the_variant(request, package, variant):
    """libcosim opens SystemStructure.ssd (variant None: the default) or the variant's SSD; the
    runner resolves the same SSD, and with parameter_set the set of that name (ecos's rule)."""
    pkg = request.getfixturevalue(package)
    lc = run_ssp_libcosim(pkg, variant, outputs=READBACK, stop_time=1e-3, step_size=1e-3)
    check_readback(lc, variant or DEFAULT_VEHICLE_RUN, "libcosim")
    with SSPRunner(pkg) as runner:
        own = runner.run(variant, stop_time=1e-3, step_size=1e-3, outputs=READBACK)
        check_readback(own, variant or DEFAULT_VEHICLE_RUN, "runner")
        if variant == "fra4_80kmh":   # SystemStructure.ssd by name, as ecos reads it
            named = runner.run(None, stop_time=1e-3, step_size=1e-3, outputs=READBACK,
                               parameter_set=variant)
            check_readback(named, variant, "runner, by name")


def test_systemstructure_is_the_default_variant_not_a_copy(ssp):
    """The default SSD differs from its variant's SSD (it carries the named sets) but resolves
    to the same values."""
    assert resolve(ssp).components == resolve(ssp, DEFAULT_VEHICLE_RUN).components


N = [f"{ws}.N_{s}" for ws, _, _ in AXLES for s in "LR"]


@needs_ecos
@pytest.mark.parametrize("package", PACKAGES)
def test_flat_start_wheel_loads_are_static_in_every_master(request, package):
    """The dipped joint lies 72 ms ahead: the first samples of every master are the 7-DOF
    model's static wheel loads (they carry the wheelsets' weight) to 1e-6. (On today's force
    package ecos's first N was -6.3e6 N.)"""
    pkg = request.getfixturevalue(package)
    N0 = wagon_system().static_contact_loads[[0, 3, 1, 2]]   # wheel j runs under support j
    name = "dipped_joint_100kmh"
    ec = run_ssp_ecos(pkg, name, outputs=N, stop_time=3e-3, step_size=1e-3)
    lc = run_ssp_libcosim(pkg, name, outputs=N, stop_time=3e-3, step_size=1e-3)
    with SSPRunner(pkg) as runner:
        own = runner.run(name, stop_time=3e-3, step_size=1e-3, outputs=N)
    for master, res in (("ecos", ec), ("libcosim", lc), ("runner", own)):
        got = np.column_stack([res[c][:3] for c in N])
        assert np.abs(got / N0 - 1).max() < 1e-6, master


def ramp(name: str) -> np.ndarray:
    """The 7-DOF wagon's steady response to the rails' initial ramp (LinearSystem.on_ramp, one
    solve over the whole vehicle, from the profile the source FMU samples)."""
    prof = profile(vehicle_run(name))
    return wagon_system().system.on_ramp(prof.h(np.zeros(1))[0], prof.dh(np.zeros(1))[0])


PLATE_RATES = ["plate.dw", "plate.dphi_x", "plate.dphi_y"]


def unseeded(pkg, name: str) -> dict[str, dict[str, float]]:
    """start_values that set every loop input the package seeds (ramp_inputs) to 0 instead:
    the project's master iterates the loop at initialization until it agrees, so its start
    does not depend on them (a reference that does not share the seeds)."""
    bound = {inst: vals for inst, (_, vals) in resolve(pkg, name).components.items()}
    return {inst: {k: 0.0 for k in seeds if k in bound[inst]}
            for inst, seeds in ramp_inputs(name).items()}


@needs_ecos
@pytest.mark.parametrize("package", PACKAGES)
@pytest.mark.parametrize("name", ["fra4_120kmh", "german_low_160kmh"])
def test_moving_rails_start_on_the_ramp_in_every_master(request, package, name):
    """On a random track the rails move at t0 (front.dz 0.048 m/s on FRA 4 at 120 km/h). The
    project's master, its loop inputs started at 0 (not the package's seeds), starts the
    plate with the rates of the whole vehicle's steady ramp response (7-DOF on_ramp) to 1e-6 of
    the largest rate; ecos, which exchanges the loop's values once per instance at
    initialization, starts where that converged loop does to 1e-9 of each state's and rate's
    largest magnitude (the inputs' start values in the sets agree with it: before they were
    bound, 1.9e-3 of the displacements and 1.2e-3 of the rates off on the motion package). The
    force package's loop agrees at another point (its wheelsets get Q_j without its rate: their
    roll rates are 0.2 % off the 7-DOF steady state), so ecos's passes from the seeds leave
    1e-8 there (bound 1e-7). On today's force package the plate started at rest (dw = 0)."""
    pkg = request.getfixturevalue(package)
    x = ramp(name)
    with SSPRunner(pkg) as runner:
        own = runner.run(name, stop_time=1e-3, step_size=1e-3, outputs=STATE,
                         start_values=unseeded(pkg, name))
    ec = run_ssp_ecos(pkg, name, outputs=STATE, stop_time=1e-3, step_size=1e-3)
    got = np.array([own[c][0] for c in PLATE_RATES])
    assert np.abs(x[7:10]).max() > 0.02   # the plate does move at t0 (m/s, rad/s)
    assert np.abs(got - x[7:10]).max() <= 1e-6 * np.abs(x[7:]).max(), (got, x[7:10])
    a = np.array([own[c][0] for c in STATE])
    b = np.array([ec[c][0] for c in STATE])
    tol = {"ssp": 1e-7, "motion_ssp": 1e-9}[package]
    assert np.abs(a - b)[:7].max() <= tol * np.abs(a[:7]).max()
    assert np.abs(a - b)[7:].max() <= tol * np.abs(a[7:]).max()


def iterative_peaks(pkg, dt: float) -> tuple[float, float]:
    with SSPRunner(pkg) as runner:
        it = runner.run("dipped_joint_100kmh", stop_time=dt * round(3.0 / dt), step_size=dt,
                        outputs=["plate.w1"], scheme="iterative")
    w = np.abs(it["plate.w1"])
    return w.max(), w[-len(w) // 5:].max()


@needs_ecos
@pytest.mark.parametrize("dt", [1.5e-3, 1.7e-3])
def test_motion_package_is_bounded_in_ecos_and_libcosim_where_the_force_package_is_not(
        ssp, motion_ssp, dt):
    """The dipped joint, 3 s. The motion package (offered for generic masters): peak |w1| over
    the run and over its last fifth below twice the project master's iterative scheme's (measured
    equal to 1e-9). The force package in ecos grows (1.5 ms: 2.1 -> 12.9 mm, 1.7 ms: to 0.78 m,
    as in libcosim): its SSD says it is for the project's master only."""
    stop = dt * round(3.0 / dt)
    peak, tail = iterative_peaks(motion_ssp, dt)
    for master, run in (("ecos", run_ssp_ecos), ("libcosim", run_ssp_libcosim)):
        w = np.abs(run(motion_ssp, "dipped_joint_100kmh", outputs=["plate.w1"], stop_time=stop,
                       step_size=dt)["plate.w1"])
        assert np.isfinite(w).all() and w.max() < 2 * peak and w[-len(w) // 5:].max() < 2 * tail, master
    w = np.abs(run_ssp_ecos(ssp, "dipped_joint_100kmh", outputs=["plate.w1"], stop_time=stop,
                            step_size=dt)["plate.w1"])
    assert w[-len(w) // 5:].max() > 100 * tail
    note = masters_note(ssp)
    assert "master only" in note and "Not offered for generic masters" in note
    assert "vehicle_system_motion_native.ssp" in note and masters_note(motion_ssp) == ""


@needs_ecos
@pytest.mark.parametrize("name", ["fra4_120kmh", "german_low_160kmh"])
def test_three_masters_step_the_motion_package_to_the_same_numbers(motion_ssp, name):
    """ecos, libcosim and the project's master in the generic Jacobi order (exchange='generic')
    are one algorithm on this package: 0.5 s at 1 ms, every recorded motion within 1e-9 of its
    peak (measured 1e-12; before the loop inputs' start values were bound ecos started 2e-3 and
    libcosim 5e-6 of the peak off)."""
    from test_ssp_vehicle import MOTIONS

    with SSPRunner(motion_ssp) as runner:
        gen = runner.run(name, stop_time=0.5, step_size=1e-3, outputs=MOTIONS, scheme="jacobi",
                         exchange="generic")
    lc = run_ssp_libcosim(motion_ssp, name, outputs=MOTIONS, stop_time=0.5, step_size=1e-3)
    ec = run_ssp_ecos(motion_ssp, name, outputs=MOTIONS, stop_time=0.5, step_size=1e-3)
    np.testing.assert_allclose(ec["time"], gen["time"], rtol=0, atol=1e-12)
    for c in MOTIONS:
        peak = np.abs(gen[c]).max()
        assert np.abs(lc[c] - gen[c][1:]).max() <= 1e-9 * peak, ("libcosim", c)
        assert np.abs(ec[c] - gen[c]).max() <= 1e-9 * peak, ("ecos", c)


@pytest.fixture(scope="module")
def wagon_ssp(tmp_path_factory, native_fmus) -> Path:
    from plate3dof.cosim.ssp import pack_ssp
    from plate3dof.cosim.ssp_packages import packages

    (pkg,) = [p for p in packages() if p.name == "railway_wagon_native"]
    return pack_ssp(tmp_path_factory.mktemp("wagon_ssp") / pkg.file_name, pkg.default,
                    native_fmus, dict(pkg.variants))


@needs_ecos
@pytest.mark.parametrize("variant", [None, "fra4_80kmh"])
def test_railway_wagon_applies_its_set_in_ecos_and_libcosim(wagon_ssp, variant):
    """railway_wagon_native.ssp: one set for plate and source, named as the run, so ecos's
    init(parameter_set=run) applies the wagon and the track (on main the set was
    'wagon_<run>'); the plate rides the track's initial ramp (start_on_ramp)."""
    from plate3dof.cosim.ssp_packages import DEFAULT_WAGON_RUN, wagon_run

    name = variant or DEFAULT_WAGON_RUN
    assert {n for names in parameter_set_names(wagon_ssp, variant).values() for n in names} == {name}
    p = wagon(damped=True)
    want = {"plate.m": p.m, "plate.Jy": p.Jy, "plate.k3": p.k3, "plate.start_on_inputs": True,
            "plate.start_on_ramp": True, "source.v": wagon_run(name).speed_kmh * KMH,
            "source.lx2": p.lx2}
    for master, run in (("ecos", run_ssp_ecos), ("libcosim", run_ssp_libcosim)):
        res = run(wagon_ssp, variant, outputs=list(want), stop_time=1e-3, step_size=1e-3)
        for c, v in want.items():
            assert np.isclose(float(res[c][0]), float(v), rtol=1e-12, atol=0), (master, c)
