"""Child process of the plain-fmpy exit check (issue 34 item 13): what a user's script does with
the pythonfmu plate FMU and nothing of plate3dof. fmpy's FMU2Slave: instantiate, set a
parameter and the inputs, step, read an output, terminate, free; then the interpreter exits
normally and its exit status is the result. plate3dof is never imported here (so neither is
plate3dof.cosim.teardown, the project's own exit helper): the FMU alone must exit cleanly.

    python tests/plain_fmpy_exit.py [--steps N] PLATE.FMU [SOURCE.FMU]

With a source FMU (a pythonfmu track source) it is run the same way first, in the same process.
--steps: communication steps of the plate (default 5), every output read after each. Prints one
line: the plate's w after the steps.
"""
from __future__ import annotations

import shutil
import sys
import tempfile


def run(fmu: str, params: dict[str, float], inputs: dict[str, float], output: str,
        steps: int = 5, dt: float = 1e-3) -> float:
    """One instance of `fmu` for `steps` steps; the value of `output` at the end."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    where = extract(fmu, unzipdir=tempfile.mkdtemp(prefix="plain_fmpy_"))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=where,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="user")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.setReal([vr[n] for n in params], list(params.values()))
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    outputs = [v.valueReference for v in md.modelVariables
                if v.causality == "output" and v.type == "Real"]
    t = 0.0
    for _ in range(steps):
        slave.setReal([vr[n] for n in inputs], list(inputs.values()))
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        slave.getReal(outputs)
        t += dt
    value = slave.getReal([vr[output]])[0]
    slave.terminate()
    slave.freeInstance()
    _extracted.append(where)
    return value


_extracted: list[str] = []   # the unzipped FMUs, deleted when the script is done


def main(argv: list[str]) -> int:
    steps = 5
    if argv[:1] == ["--steps"]:
        steps, argv = int(argv[1]), argv[2:]
    if len(argv) > 1:
        run(argv[1], {}, {}, "h1")
    w = run(argv[0], {"m": 50.0}, {"h1": 0.01}, "w", steps)
    print(f"{w:.17g}", flush=True)
    for where in _extracted:
        shutil.rmtree(where, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
