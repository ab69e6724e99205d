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


# ---- the contract fuzzer (tests/fuzz/contract_fuzz.c, issue 33) ---------------------------------
# It judges the FMU by public FMI calls only; what it knows of the model comes from the
# modelDescription the project builds (plate3dof.fmu_build.native.model_description), turned
# into a small C table by contract_table() below, never from instance.h or config.h.

CONTRACT_C = Path(__file__).resolve().parent / "fuzz" / "contract_fuzz.c"
# the models of the contract fuzzer: the plate and the wheelsets (inputs, states, contacts)
CONTRACT_MODELS: tuple[str, ...] = tuple(m for m in ("plate", "plate_unilateral", "wheelset",
                                                     "wheelset_spring", "wheelset_unilateral")
                                         if m in MODELS)
FUZZ_GUID = "{fuzz}"   # the token write_sources puts into config.h and the modelDescription


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def contract_table(model: str, version: int) -> str:
    """contract_model.h: the variables (name, value reference, type, causality, variability,
    initial with the standard's defaults, start), the continuous states and their derivatives,
    the outputs, initial unknowns and event indicators of the model's modelDescription.xml."""
    from xml.etree import ElementTree as ET
    from plate3dof.fmu_build.native import model_description
    spec = MODELS[model]
    root = model_description(spec, version, FUZZ_GUID, [])
    root = ET.fromstring(ET.tostring(root))   # exactly what a host reads: the XML
    mv = root.find("ModelVariables")
    rows, by_index, by_vr = [], {}, {}
    for i, el in enumerate(mv):
        if version == 2:
            t = el[0]
            typ, attrs = t.tag, {**el.attrib, **t.attrib}
        else:
            typ = {"Float64": "Real", "Int32": "Integer"}.get(el.tag, el.tag)
            attrs = dict(el.attrib)
            start = el.find("Start")
            if start is not None:
                attrs["start"] = start.get("value")
        caus = attrs.get("causality", "local")
        var = attrs.get("variability", "discrete" if typ != "Real" else "continuous")
        init = attrs.get("initial")
        if init is None:   # FMI 2.0.4 section 2.2.7 / FMI 3.0.2 section 2.4.7.5: the defaults
            if caus in ("parameter", "structuralParameter"):
                init = "exact"
            elif caus == "input":
                init = "exact" if version == 3 else "none"   # FMI 2: inputs have no initial
            elif caus == "independent":
                init = "none"
            elif var == "constant":
                init = "exact"
            else:
                init = "calculated"
        s = attrs.get("start")
        start = {"true": 1.0, "false": 0.0}.get(s, None) if typ == "Boolean" else \
            (float(s) if s is not None and typ in ("Real", "Integer") else None)
        vr = int(attrs["valueReference"])
        rows.append(dict(name=attrs["name"], vr=vr, type=typ, caus=caus, var=var, init=init,
                         start=start, deriv=attrs.get("derivative")))
        by_index[i + 1] = rows[-1]
        by_vr[vr] = rows[-1]
    ms = root.find("ModelStructure")
    if version == 2:
        def refs(tag):
            node = ms.find(tag)
            return [] if node is None else [by_index[int(u.get("index"))]["vr"] for u in node]
        outputs, derivs, initial = refs("Outputs"), refs("Derivatives"), refs("InitialUnknowns")
        n_ind = int(root.get("numberOfEventIndicators", "0"))
        state_of = {r["vr"]: by_index[int(r["deriv"])]["vr"] for r in rows if r["deriv"]}
    else:
        def refs(tag):
            return [int(u.get("valueReference")) for u in ms.findall(tag)]
        outputs, derivs = refs("Output"), refs("ContinuousStateDerivative")
        initial, n_ind = refs("InitialUnknown"), len(ms.findall("EventIndicator"))
        state_of = {r["vr"]: int(r["deriv"]) for r in rows if r["deriv"]}
    states = [state_of[d] for d in derivs]
    token = root.get("guid") if version == 2 else root.get("instantiationToken")
    de = root.find("DefaultExperiment")
    code = {"Real": "'R'", "Boolean": "'B'", "Integer": "'I'", "String": "'S'"}
    caus_c = {"parameter": "'p'", "calculatedParameter": "'c'", "input": "'i'", "output": "'o'",
              "local": "'l'", "independent": "'t'", "structuralParameter": "'s'"}
    var_c = {"constant": "'k'", "fixed": "'f'", "tunable": "'t'", "discrete": "'d'",
             "continuous": "'c'"}
    init_c = {"exact": "'e'", "approx": "'a'", "calculated": "'c'", "none": "0"}
    lines = [f"/* generated by tests/fuzz_support.py from the modelDescription of {model}, "
             f"FMI {version} */",
             f"#define CM_MODEL {_c_string(model)}",
             f"#define CM_TOKEN {_c_string(token)}",
             f"#define CM_HAS_ME {1 if root.find('ModelExchange') is not None else 0}",
             f"#define CM_N_VARS {len(rows)}",
             f"#define CM_N_STATES {len(states)}",
             f"#define CM_N_OUTPUTS {len(outputs)}",
             f"#define CM_N_INITIAL {len(initial)}",
             f"#define CM_N_INDICATORS {n_ind}",
             f"#define CM_START_TIME {float(de.get('startTime')) !r}",
             "static const CmVar CM_VARS[CM_N_VARS] = {"]
    for r in rows:
        start = "NAN" if r["start"] is None else repr(r["start"])
        lines.append(f"    {{{_c_string(r['name'])}, {r['vr']}u, {code[r['type']]}, "
                     f"{caus_c[r['caus']]}, {var_c[r['var']]}, {init_c[r['init']]}, {start}}},")
    lines.append("};")

    def arr(name, values):
        body = ", ".join(f"{v}u" for v in values) or "0u"
        lines.append(f"static const unsigned {name}[] = {{{body}}};")
    arr("CM_STATE_VR", states)
    arr("CM_DERIV_VR", derivs)
    arr("CM_OUTPUT_VR", outputs)
    arr("CM_INITIAL_VR", initial)
    # co-simulation holds the inputs first-order, x + dx (t - t_k) over a step, for every input
    # x that has a rate input named "d" + x (docs/native_fmu.md "Co-simulation and model
    # exchange"): the split oracle continues that ramp at the half step
    names = {r["name"]: r for r in rows if r["caus"] == "input"}
    pairs = [(r["vr"], names["d" + n]["vr"]) for n, r in names.items() if "d" + n in names]
    lines.append(f"#define CM_N_RAMPS {len(pairs)}")
    arr("CM_RAMP_VALUE", [a for a, _ in pairs])
    arr("CM_RAMP_RATE", [b for _, b in pairs])
    return "\n".join(lines) + "\n"


def build_contract_fuzzer(model: str, version: int, out: Path, src: Path | None = None) -> Path:
    """The contract fuzzer compiled with a model's sources folder (written by write_sources
    unless src is given: a copy with planted defects) and its generated contract_model.h."""
    if src is None:
        src = write_sources(model, version, out)
    table = out / "contract"
    table.mkdir(parents=True, exist_ok=True)
    (table / "contract_model.h").write_text(contract_table(model, version))
    exe = out / f"contract_{model}_{version}"
    flags = ["gcc", "-std=c11", "-O1", "-g", "-fsanitize=address,undefined",
             "-fno-omit-frame-pointer", "-fno-sanitize-recover=all", f"-DFMI_VERSION={version}"]
    # the FMU's sources with their own headers; the fuzzer sees only fmiNFunctions.h of them
    units = [(p, ["-I", str(src)]) for p in sorted(src.glob("*.c"))] + \
        [(CONTRACT_C, ["-I", str(src), "-I", str(table)])]
    objs = table / "obj"
    objs.mkdir(exist_ok=True)

    def compile_one(unit):
        path, inc = unit
        obj = objs / (path.stem + ".o")
        r = subprocess.run([*flags, *inc, "-c", str(path), "-o", str(obj)], capture_output=True,
                           text=True)
        if r.returncode:
            raise RuntimeError(f"building the contract fuzzer failed ({path.name}):\n{r.stderr}")
        return str(obj)
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=2) as pool:   # the machine's two cores
        built = list(pool.map(compile_one, units))
    r = subprocess.run([*flags, *built, "-o", str(exe), "-lm"], capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(f"linking the contract fuzzer failed:\n{r.stderr}")
    return exe
