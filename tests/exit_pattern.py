"""Child process of the exit-crash checks (issue 22): the pattern that aborted Python scripts at
exit, cut to its essentials. Several pythonfmu FMUs in one process through the project's master
(the first code block of docs/master_and_ssp.md, shortened): two `cosimulate` runs, then one
`Cosimulation` reused (fmi2Reset) over two step sizes, every instance freed; then the process
exits normally, and its exit status is the result.

    python tests/exit_pattern.py FMU_DIR [--no-release] [--state]

--no-release switches the project's fix off (plate3dof.cosim.teardown's release of the
pythonfmu binaries, at close and at exit), to measure the crash rate without it. --state
prints, after the pattern, one JSON line per pythonfmu binary still loaded: its file and the
two words of its static `std::shared_ptr<PyState> pyState` (the object and the control block,
read from memory at the address its symbol table gives) and, if the control block is set, the
use count in it: the block that exit() frees in the C++ static destructors and that
pythonfmu's `finalizePythonInterpreter` then decrements once more from the fini array.
"""
from __future__ import annotations

import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    fmu_dir = Path(argv[0])
    import plate3dof.cosim.teardown as teardown

    if "--no-release" in argv:
        import atexit

        atexit.unregister(teardown.release_pythonfmu_binaries)
        teardown.release_pythonfmu_binaries = lambda: []     # the master looks it up here
        import plate3dof.cosim.master as master
        import plate3dof.cosim.status as status

        master.release_pythonfmu_binaries = status.release_pythonfmu_binaries = lambda: []
    from plate3dof.cosim.master import Cosimulation, cosimulate, plate_connections

    road = (str(fmu_dir / "SourceISO8608.fmu"), {"road_class": "C", "v": 10.0})
    step = (str(fmu_dir / "SourceHeaviside.fmu"), {"case": 3, "amplitude": 0.01})
    plate = (str(fmu_dir / "Plate3dofPlate.fmu"), {"start_on_inputs": True})
    peaks = []
    for source in (road, step):
        r = cosimulate({"source": source, "plate": plate}, plate_connections(), stop_time=0.01,
                       step_size=1e-3)
        peaks.append(float(abs(r["plate.w"]).max()))
    with Cosimulation({"source": step, "plate": plate}, plate_connections()) as sim:
        for dt in (2e-3, 1e-3):
            peaks.append(float(abs(sim.run(0.01, dt)["plate.w"]).max()))
    print(" ".join(f"{p:.17g}" for p in peaks), flush=True)
    if "--state" in argv:
        for line in static_states(teardown):
            print(line, flush=True)
    return 0


def static_states(teardown) -> list[str]:
    """The --state lines (see the module docstring)."""
    import ctypes
    import json

    bases = {n.decode(): base for n, base in teardown.loaded_objects()}
    lines = []
    for name in teardown.pythonfmu_binaries():
        at = bases[name] + symbol_value(name, b"_ZN12_GLOBAL__N_17pyStateE")
        ptr, ctrl = (ctypes.c_void_p * 2).from_address(at)
        use = ctypes.c_int.from_address(ctrl + 8).value if ctrl else None
        lines.append(json.dumps({"binary": name, "ptr": ptr or 0, "ctrl": ctrl or 0, "use": use}))
    return lines


def symbol_value(path: str, symbol: bytes) -> int:
    """st_value of `symbol` in the .symtab of a little-endian ELF64 file (a local symbol, which
    dlsym cannot see; parsed by hand: lief, run in this process, crashed on libstdc++'s unique
    symbols that the pythonfmu binary defines for the whole process)."""
    import struct

    data = open(path, "rb").read()
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    for _name, kind, _f, _a, off, size, link, _i, _al, entsize in sections:
        if kind != 2:   # SHT_SYMTAB
            continue
        stroff = sections[link][4]
        for k in range(size // entsize):
            st_name, _info, _other, _shndx, value, _size = struct.unpack_from(
                "<IBBHQQ", data, off + k * entsize)
            end = data.index(b"\0", stroff + st_name)
            if data[stroff + st_name:end] == symbol:
                return value
    raise LookupError(f"{symbol.decode()} not in the symbol table of {path}")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
