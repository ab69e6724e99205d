"""Build and run the FMI fuzzer (tests/fuzz/fmi_fuzz.c) against a native model's own sources.

`build_fuzzer(model, version, out)` writes the model's flat sources folder exactly as it goes
into the FMU (plate3dof.fmu_build.native.source_tree: glue, model.c, physics, generated config.h)
and compiles it with the fuzzer by the system gcc with AddressSanitizer and
UndefinedBehaviorSanitizer. Any model of plate3dof.fmu_build.native.MODELS can be named: a new
native model (its folder and registry entry) is fuzzed by adding its name to FUZZ_MODELS.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from host_support import SANITIZER_ENV
from plate3dof.fmu_build.native import MODELS, source_tree

FUZZER_C = Path(__file__).resolve().parent / "fuzz" / "fmi_fuzz.c"
# the plate, the copy FMU and every track source; "wheelset" joins once it is registered
FUZZ_MODELS: tuple[str, ...] = tuple(m for m in ("plate", "plate_unilateral", "copy", "wheelset",
                                                 "wheelset_spring", "wheelset_unilateral")
                                     if m in MODELS) + \
    tuple(sorted(m for m in MODELS if m.startswith("source_")))
SANITIZER_MARKERS = ("AddressSanitizer", "LeakSanitizer", "runtime error:")


def have_gcc() -> bool:
    return shutil.which("gcc") is not None


def write_sources(model: str, version: int, out: Path, glue: Path | None = None) -> Path:
    """The model's sources folder (as in its FMU) in out/sources; glue: another folder whose
    instance.c, instance.h, model.h and fmiNFunctions.c replace the current ones (to show that a
    check fails on an older glue)."""
    src = out / "sources"
    src.mkdir(parents=True, exist_ok=True)
    for name, data in source_tree(MODELS[model], version, guid="{fuzz}").items():
        (src / name).write_bytes(data)
    if glue is not None:
        for name in ("instance.c", "instance.h", "model.h", f"fmi{version}Functions.c"):
            shutil.copy(glue / name, src / name)
        for name in ("model.c", "model_data.h"):
            if (glue / MODELS[model].name / name).exists():
                shutil.copy(glue / MODELS[model].name / name, src / name)
    return src


def compile_fuzzer(src: Path, version: int, exe: Path) -> Path:
    """Compile the fuzzer with a sources folder (gcc, -O1, ASan + UBSan); returns the program."""
    sources = sorted(str(p) for p in src.glob("*.c"))
    cmd = ["gcc", "-std=c11", "-O1", "-g", "-fsanitize=address,undefined",
           "-fno-omit-frame-pointer", "-fno-sanitize-recover=all", f"-DFMI_VERSION={version}",
           "-I", str(src), *sources, str(FUZZER_C), "-o", str(exe), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(f"building the fuzzer failed:\n{' '.join(cmd)}\n{r.stderr}")
    return exe


def build_fuzzer(model: str, version: int, out: Path, glue: Path | None = None) -> Path:
    """The fuzzer compiled with the model's sources folder (see write_sources)."""
    src = write_sources(model, version, out, glue)
    return compile_fuzzer(src, version, out / f"fuzz_{model}_{version}")


def run(exe: Path, *args: str, timeout: float | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **SANITIZER_ENV})


def counters(stdout: str) -> dict[str, int]:
    """The fuzzer's "key value" lines."""
    out = {}
    for line in stdout.splitlines():
        key, _, value = line.partition(" ")
        if value.strip().lstrip("-").isdigit():
            out[key] = int(value)
    return out


def sanitizer_report(stderr: str) -> str | None:
    return next((m for m in SANITIZER_MARKERS if m in stderr), None)
