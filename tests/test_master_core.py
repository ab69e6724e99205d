"""The compiled stepping core of the co-simulation master (plate3dof.cosim.core, issue 31)
against the Python master, the reference it must reproduce:
- bit-identical results (np.array_equal, every column) on every variant of every shipped native
  SSP package (paper_matrix_native, railway_wagon_native, vehicle_system_native,
  vehicle_system_motion_native) with every scheme, and with inputs fed from arrays, a last
  shorter step and the generic exchange;
- the same CosimError, message for message, for an Error from a step past stopTime, an Error
  from a tunable parameter made invalid mid-run, a Discard, and the iterative scheme's
  non-convergence, and a Warning from a getter (an error unless allow_warnings); the
  instances run again afterwards as before the error;
- the iterative scheme's rollback: on a system without feedback loop every pass after the
  first repeats the step from the restored state with the same inputs, so the result equals
  the Jacobi run's bit for bit with two passes a step (without the rollback the FMU's time
  would have moved on and the second doStep be refused);
- without a compiler the Python master runs, said once in the log; a system with a pythonfmu
  FMU steps in Python (core 'c' refuses it, naming it);
- a script that ran the core and met an error inside the iterative passes exits cleanly;
- stepping.c under ASan + UBSan (gcc) runs the closed loops, their errors included, clean.
"""
from __future__ import annotations

import ctypes
import logging
import math
from pathlib import Path

import numpy as np
import pytest

from plate3dof.cosim import core
from plate3dof.cosim.master import Cosimulation, CosimError, plate_connections
from plate3dof.cosim.ssp import SSPRunner, list_variants, pack_ssp

from support.cache import cached_build, copy_of

SCHEMES = ("jacobi", "gauss-seidel", "iterative")
PACKAGES = ("paper_matrix_native", "railway_wagon_native", "vehicle_system_native",
            "vehicle_system_motion_native")
# seconds per run: enough steps for the closed loops to move (the wedge, the rails' first
# metres), short enough for 2 x 3 x (72 + 15) runs in the time budget
STOP = {"paper_matrix_native": 0.05, "railway_wagon_native": 0.1, "vehicle_system_native": 0.1,
        "vehicle_system_motion_native": 0.1}


@pytest.fixture(scope="module")
def native_fmus(tmp_path_factory) -> Path:
    """Every default native FMU, FMI 2, for the host (the master is an FMI 2 master)."""
    from plate3dof.fmu_build.native import DEFAULT_MODELS, build_natives

    out = tmp_path_factory.mktemp("core_fmu")
    built = cached_build("native2-host", lambda d: build_natives(d, DEFAULT_MODELS, (2,), "host"),
                         fallback=out)
    return built if built == out else copy_of(built, out)


@pytest.fixture(scope="module")
def ssps(native_fmus, tmp_path_factory) -> dict[str, Path]:
    from plate3dof.cosim.ssp_packages import NATIVE, packages

    fmus = {p.name: p for p in native_fmus.glob("*.fmu")}
    out = tmp_path_factory.mktemp("core_ssp")
    return {pkg.name: pack_ssp(out / pkg.file_name, pkg.default, fmus, dict(pkg.variants))
            for pkg in packages((NATIVE,))}


@pytest.fixture(scope="module")
def lib():
    lib = core.library()
    assert lib is not None, "the stepping core did not compile (see the log)"
    return lib


def same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype.names == b.dtype.names and all(np.array_equal(a[n], b[n]) for n in a.dtype.names)


@pytest.mark.parametrize("package", PACKAGES)
def test_every_variant_and_scheme_bit_identical_to_the_python_master(ssps, lib, package):
    variants = [None] + list_variants(ssps[package])
    runs = 0
    with SSPRunner(ssps[package]) as runner:
        for variant in variants:
            for scheme in SCHEMES:
                res, cores, its = [], [], []
                for c in ("python", "c"):
                    res.append(runner.run(variant, stop_time=STOP[package], scheme=scheme, core=c))
                    cores.append(runner.last.core)
                    its.append(runner.last.iterations.copy())
                assert cores == ["python", "c"]
                assert same(*res), (package, variant, scheme)
                assert np.array_equal(*its)
                assert np.all(np.isfinite(res[1]["time"])) and len(res[1]) == round(STOP[package] / 1e-3) + 1
                runs += 1
    assert runs == 3 * len(variants)


def test_auto_takes_the_core_for_native_fmus_and_the_result_is_the_reference(ssps, lib):
    with SSPRunner(ssps["railway_wagon_native"]) as runner:
        auto = runner.run("fra4_120kmh", stop_time=0.05)
        assert runner.last.core == "c"
        ref = runner.run("fra4_120kmh", stop_time=0.05, core="python")
    assert same(auto, ref)


def plate_alone(native_fmus):
    return {"plate": (native_fmus / "Plate3dofNative2.fmu", {})}


def test_inputs_from_arrays_a_shorter_last_step_and_the_generic_exchange(native_fmus, lib):
    """Inputs fed from arrays (the plate alone on a ramp and a bump), a stop time that is no
    whole number of steps (the last step shorter), and the libcosim-like generic exchange."""
    from plate3dof.cosim.master import time_points

    stop, dt = 0.0505, 1e-3
    t = time_points(0.0, stop, dt)
    assert not math.isclose(t[-1] - t[-2], dt)
    inputs = {f"plate.h{j}": 1e-3 * j * np.sin(40 * t) for j in range(1, 5)}
    inputs.update({f"plate.dh{j}": 40e-3 * j * np.cos(40 * t) for j in range(1, 5)})
    with Cosimulation(plate_alone(native_fmus)) as sim:
        py, c = (sim.run(stop, dt, inputs=inputs, core=k) for k in ("python", "c"))
        assert same(py, c) and not np.all(py["plate.w"] == py["plate.w"][0])
    with Cosimulation({"source": (native_fmus / "SourceHarmonicNative2.fmu", {}),
                       "plate": (native_fmus / "Plate3dofNative2.fmu", {})},
                      plate_connections()) as sim:
        py, c = (sim.run(0.05, dt, exchange="generic", core=k) for k in ("python", "c"))
        assert sim.core == "c" and same(py, c)


def errors_of(run) -> tuple[str, str]:
    out = []
    for c in ("python", "c"):
        with pytest.raises(CosimError) as e:
            run(c)
        out.append(str(e.value))
    return tuple(out)


def test_a_step_past_stop_time_is_the_same_error(ssps, lib, monkeypatch):
    """FMI 2.0.4 (4.2.2, fmi2DoStep): a step past the stopTime given in fmi2SetupExperiment
    is an error. The plate's stopTime is shortened to 0.02 s; the run to 0.05 s then fails at
    the step from t = 0.02 with the plate's Error and its logged reason, in both cores."""
    for scheme in SCHEMES:
        with SSPRunner(ssps["vehicle_system_native"]) as runner:
            runner.run(stop_time=0.003, scheme=scheme)   # the instances exist now
            plate = runner.last.instances["plate"]
            real = plate.fmu.setupExperiment
            monkeypatch.setattr(plate.fmu, "setupExperiment",
                                lambda tol, start, stop: real(tol, start, 0.02))
            py, c = errors_of(lambda k: runner.run(stop_time=0.05, scheme=scheme, core=k))
            assert py == c, scheme
            assert "'plate'" in c and "fmi2DoStep at t = 0.02 returned fmi2Error" in c and "stop" in c.lower(), c
            monkeypatch.setattr(plate.fmu, "setupExperiment", real)
            after = [runner.run(stop_time=0.05, scheme=scheme, core=k) for k in ("python", "c")]
            assert same(*after)


def wrap_do_step(inst, action):
    """Replace the instance's fmi2DoStep (the function both cores call) by one that first runs
    action(t) and returns its status if it gives one."""
    real = inst.fmu.dll.fmi2DoStep
    proto = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                             ctypes.c_int)

    def do_step(comp, t, dt, flag):
        status = action(t)
        return status if status is not None else real(comp, t, dt, flag)

    wrapper = proto(do_step)
    inst.fmu.dll.fmi2DoStep = wrapper
    inst._wrapper = wrapper   # kept alive with the instance
    return real


@pytest.mark.parametrize("scheme", SCHEMES)
def test_an_invalid_parameter_mid_run_and_a_discard_are_the_same_error(ssps, lib, scheme):
    """The plate's tunable mass set to -1 kg at t = 0.01 s (docs/native_fmu.md: every DoStep
    refuses with Error until valid, reason logged), and a Discard returned by the front
    wheelset's step at t = 0.02 s: the same CosimError from both cores, naming the instance,
    the call, the status and the time; the iterative scheme frees its saved states and the
    instances run again."""
    with SSPRunner(ssps["vehicle_system_motion_native"]) as runner:
        runner.run(stop_time=0.003, scheme=scheme)
        sim = runner.last
        plate, front = sim.instances["plate"], sim.instances["front"]
        m = plate.var("m").valueReference

        def bad_mass(t):
            if abs(t - 0.01) < 1e-9:
                plate.fmu.setReal([m], [-1.0])
            return None

        real = wrap_do_step(plate, bad_mass)
        py, c = errors_of(lambda k: runner.run(stop_time=0.05, scheme=scheme, core=k))
        assert py == c
        assert "'plate'" in c and "fmi2DoStep at t = 0.01 returned fmi2Error" in c and "parameter m = -1" in c, c
        plate.fmu.dll.fmi2DoStep = real

        real = wrap_do_step(front, lambda t: 2 if abs(t - 0.02) < 1e-9 else None)
        py, c = errors_of(lambda k: runner.run(stop_time=0.05, scheme=scheme, core=k))
        assert py == c
        assert "'front'" in c and "fmi2DoStep at t = 0.02 returned fmi2Discard" in c, c
        front.fmu.dll.fmi2DoStep = real
        after = [runner.run(stop_time=0.03, scheme=scheme, core=k) for k in ("python", "c")]
        assert same(*after)


def test_no_convergence_is_the_same_error(ssps, lib):
    with SSPRunner(ssps["vehicle_system_native"]) as runner:
        py, c = errors_of(lambda k: runner.run("fra4_120kmh", stop_time=0.05, scheme="iterative",
                                               tolerance=1e-15, abs_tolerance=0.0,
                                               max_iterations=2, core=k))
        assert py == c and "no convergence in 2 passes" in c, c
        after = [runner.run("fra4_120kmh", stop_time=0.02, scheme="iterative", core=k)
                 for k in ("python", "c")]
        assert same(*after)


def test_iterative_rollback_repeats_the_step_exactly(ssps, lib):
    """railway_wagon_native has no feedback loop: the iterative scheme's second pass sets the
    same inputs (every input is fed from outside a loop: its value at t_k) and steps again
    from the restored states, so it must reproduce the first pass, which is Jacobi: two passes
    a step and Jacobi's result bit for bit."""
    with SSPRunner(ssps["railway_wagon_native"]) as runner:
        jac = runner.run("fra4_120kmh", stop_time=0.2, core="c")
        it = runner.run("fra4_120kmh", stop_time=0.2, scheme="iterative", core="c")
        assert runner.last.core == "c" and np.all(runner.last.iterations == 2)
        assert same(jac, it)
        assert np.ptp(it["plate.w"]) > 0


def test_without_a_compiler_the_python_master_runs_said_once(ssps, monkeypatch, tmp_path, caplog):
    def no_compiler(path):
        raise RuntimeError("no C compiler: install the ziglang package")

    monkeypatch.setattr(core, "_library", [])
    monkeypatch.setattr(core, "library_path", lambda: tmp_path / "absent" / "p3stepping.so")
    monkeypatch.setattr(core, "_compile", no_compiler)
    caplog.set_level(logging.WARNING, logger="plate3dof.cosim.core")
    with SSPRunner(ssps["railway_wagon_native"]) as runner:
        a = runner.run(stop_time=0.02)
        assert runner.last.core == "python"
        b = runner.run(stop_time=0.02)
        with pytest.raises(ValueError, match="core = 'c': the compiled stepping core is not available"):
            runner.run(stop_time=0.02, core="c")
    assert same(a, b)
    said = [r for r in caplog.records if "stepping core is not available" in r.getMessage()]
    assert len(said) == 1 and "no C compiler" in said[0].getMessage()


def test_core_argument_is_checked(ssps):
    with SSPRunner(ssps["railway_wagon_native"]) as runner:
        with pytest.raises(ValueError, match="core = 'fast' must be 'auto', 'python' or 'c'"):
            runner.run(stop_time=0.02, core="fast")


def test_pythonfmu_fmus_step_in_python_and_core_c_refuses_them(fmu_dir, native_fmus):
    """pythonfmu's calls enter the interpreter: a system with one (the pythonfmu Heaviside
    source on the native plate) steps in Python under core 'auto'; core 'c' names it."""
    comps = {"source": (fmu_dir / "SourceHeaviside.fmu", {"case": 3, "amplitude": 0.01}),
             "plate": (native_fmus / "Plate3dofNative2.fmu", {})}
    with Cosimulation(comps, plate_connections()) as sim:
        sim.run(0.01, 1e-3)
        assert sim.core == "python"
        with pytest.raises(ValueError, match=r"core = 'c' needs the project's native C FMUs only; "
                                             r"not native: source \(SourceHeaviside.fmu\)"):
            sim.run(0.01, 1e-3, core="c")


EXIT_SCRIPT = """
import sys
import numpy as np
from plate3dof.cosim.master import CosimError
from plate3dof.cosim.ssp import SSPRunner
with SSPRunner(sys.argv[1]) as runner:
    for scheme in ("jacobi", "gauss-seidel", "iterative"):
        print(scheme, repr(float(runner.run(stop_time=0.05, scheme=scheme)["plate.w"][-1])))
        assert runner.last.core == "c"
    plate = runner.last.instances["plate"]
    real = plate.fmu.setupExperiment
    plate.fmu.setupExperiment = lambda tol, start, stop: real(tol, start, 0.02)
    try:
        runner.run(stop_time=0.05, scheme="iterative")
    except CosimError as e:
        print("error", "fmi2DoStep at t = 0.02 returned fmi2Error" in str(e))
"""


def test_the_process_exits_cleanly_after_core_runs_and_errors(ssps, lib):
    """A script that runs the vehicle in the core with every scheme and an error inside the
    iterative scheme's passes, then exits normally: exit status 0, nothing on stderr, every
    time (five processes), and the values the Python master gives here."""
    import subprocess
    import sys

    ssp = ssps["vehicle_system_native"]
    with SSPRunner(ssp) as runner:
        want = [f"{s} {float(runner.run(stop_time=0.05, scheme=s, core='python')['plate.w'][-1])!r}"
                for s in SCHEMES] + ["error True"]
    for _ in range(5):
        r = subprocess.run([sys.executable, "-c", EXIT_SCRIPT, str(ssp)], capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 0 and r.stderr == "", (r.returncode, r.stderr[-2000:])
        assert r.stdout.split("\n")[:-1] == want


@pytest.mark.parametrize("scheme", SCHEMES)
def test_a_warning_from_a_getter_is_the_same_error_or_passes_when_allowed(native_fmus, lib, scheme):
    """docs/native_fmu.md: with a tunable parameter invalid the plate's computed outputs are
    NaN, read with Warning. The mass set to -1 kg right after the step from t = 0.01 s: the
    master's next read of the plate (its outputs at 0.011 s) returns Warning, an error unless
    allow_warnings; allowed, the next step refuses with Error. The same in both cores."""
    comps = {"source": (native_fmus / "SourceHarmonicNative2.fmu", {}),
             "plate": (native_fmus / "Plate3dofNative2.fmu", {})}
    for allow, call in ((False, "fmi2GetReal at t = 0.011"), (True, "fmi2DoStep at t = 0.011")):
        with Cosimulation(comps, plate_connections(), allow_warnings=allow) as sim:
            sim.run(0.003, 1e-3, scheme=scheme)
            plate = sim.instances["plate"]
            m = plate.var("m").valueReference
            real = plate.fmu.dll.fmi2DoStep
            proto = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double,
                                     ctypes.c_double, ctypes.c_int)

            def do_step(comp, t, dt, flag):
                status = real(comp, t, dt, flag)
                if abs(t - 0.01) < 1e-9:
                    plate.fmu.setReal([m], [-1.0])
                return status

            plate.fmu.dll.fmi2DoStep = keep = proto(do_step)
            py, c = errors_of(lambda k: sim.run(0.05, 1e-3, scheme=scheme, core=k))
            assert py == c, (allow, scheme)
            assert call in c and ("fmi2Warning" if not allow else "fmi2Error") in c, c
            plate.fmu.dll.fmi2DoStep = real
            del keep


SANITIZED_SCRIPT = """
import sys
from pathlib import Path
import numpy as np
from plate3dof.cosim import core
core.library_path = lambda: Path(sys.argv[1])     # the sanitized build
from plate3dof.cosim.master import CosimError
from plate3dof.cosim.ssp import SSPRunner
for ssp in sys.argv[2:]:
    with SSPRunner(ssp) as r:
        for scheme in ("jacobi", "gauss-seidel", "iterative"):
            a = r.run(stop_time=0.03, scheme=scheme, core="python")
            b = r.run(stop_time=0.03, scheme=scheme, core="c")
            assert all(np.array_equal(a[n], b[n]) for n in a.dtype.names), (ssp, scheme)
            plate = r.last.instances["plate"]
            real = plate.fmu.setupExperiment
            plate.fmu.setupExperiment = lambda tol, start, stop: real(tol, start, 0.02)
            msgs = []
            for c in ("python", "c"):
                try:
                    r.run(stop_time=0.03, scheme=scheme, core=c)
                except CosimError as e:
                    msgs.append(str(e))
            plate.fmu.setupExperiment = real
            assert len(msgs) == 2 and msgs[0] == msgs[1], msgs
        msgs = []
        for c in ("python", "c"):
            try:
                r.run(stop_time=0.03, scheme="iterative", tolerance=1e-15, abs_tolerance=0.0,
                      max_iterations=2, core=c)
            except CosimError as e:
                msgs.append(str(e))
        assert len(msgs) == 2 and msgs[0] == msgs[1], msgs
print("ok")
"""


@pytest.mark.needs_tool("gcc")
def test_the_core_under_address_and_undefined_behaviour_sanitizers(ssps, tmp_path):
    """stepping.c built with gcc's ASan + UBSan (aborting on the first finding) and loaded into
    a child interpreter in the core's place: both closed-loop vehicles in every scheme, an
    Error inside the passes and non-convergence (the saved states freed from Python), the
    results and errors the Python master's; the child ends with "ok" and status 0."""
    import subprocess
    import sys

    lib = tmp_path / "p3stepping.so"
    cmd = ["gcc", "-std=c11", "-O1", "-g", "-fsanitize=address,undefined", "-fno-omit-frame-pointer",
           "-fno-sanitize-recover=all", "-ffp-contract=off", "-shared", "-fPIC", str(core.SOURCE),
           "-o", str(lib), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    runtime = [subprocess.run(["gcc", f"-print-file-name={n}"], capture_output=True, text=True,
                              check=True).stdout.strip() for n in ("libasan.so", "libubsan.so")]
    env = {**__import__("os").environ, "LD_PRELOAD": ":".join(runtime),
           "ASAN_OPTIONS": "detect_leaks=0:abort_on_error=1", "UBSAN_OPTIONS": "print_stacktrace=1"}
    r = subprocess.run([sys.executable, "-c", SANITIZED_SCRIPT, str(lib),
                        str(ssps["vehicle_system_native"]), str(ssps["vehicle_system_motion_native"])],
                       capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0 and r.stdout.strip() == "ok", (r.returncode, r.stdout[-500:], r.stderr[-3000:])
