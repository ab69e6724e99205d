"""Build the native (C, Python-free) FMUs: the plate for FMI 2.0 and FMI 3.0, each with
co-simulation and model exchange, and on request the copy FMU of the benchmarks.

Everything comes from the variable table (plate3dof.variables): config.h (native_config), both
modelDescriptions (units, descriptions, start values, DefaultExperiment, ModelStructure), the
SourceFiles listing (FMI 2) and sources/buildDescription.xml (FMI 3). The C sources are
fmu_src/native/: the model-agnostic glue (instance.c, fmi2Functions.c, fmi3Functions.c,
model.h) and one folder per model (model.c, model_data.h). The compiler is `python -m ziglang
cc` (every platform from one machine); without the ziglang package the system C compiler
builds the host platform only (and says so): plate3dof.fmu_build.toolchain.

    build_native(out_dir)                          # Plate3dofNative2.fmu, Plate3dofNative3.fmu
    build_native(out_dir, platforms="host")        # this machine's binary only (fast tests)
    build_native(out_dir, model="copy", fmi_versions=(2,))
    build_natives(out_dir, DEFAULT_MODELS)         # several models in one pool of compiles
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence
from xml.etree import ElementTree as ET

from ..outputs import OUTPUT_NAMES
from ..params import PARAMETER_NAMES
from ..profiles.tables import OUTPUT_VARIABLES, SOURCES
from ..variables import INPUT_NAMES, PLATE_VARIABLES, Variable, generic_output_map
from .model_description import _start_text, _xml_bytes, content_guid, unit_definitions, write_zip
from .native_config import config_header, variability
from ..paths import build_dir, native_dir
from . import toolchain
# the toolchain's names, also importable from here as before the toolchain had its own module
from .toolchain import (CFLAGS, MACOS_MIN, TARGETS, Target, compile_binary, compile_object,  # noqa: F401
                        compiler_command, fmi_headers_dir, have_zig, host_compiler, host_platform,
                        universal_macho)

NATIVE_DIR = native_dir()   # fmu_src/native of the checkout, or the wheel's copy (plate3dof.paths)
GLUE_SOURCES = ("instance.c",)
GLUE_HEADERS = ("model.h", "instance.h")
DEFAULT_EXPERIMENT = (0.0, 2.0, 1e-3)
LOG_CATEGORIES = (   # the order of LogCategory in model.h
    ("logStatusError", "errors: a refused call and why (always reported)"),
    ("logStatusWarning", "warnings (always reported)"),
    ("logEvents", "life-cycle events such as the end of initialization (with logging on)"),
)

# ME continuous states of the plate: (state, derivative) = outputs (w, dw), ..., (dphi_y, ddphi_y)
PLATE_STATES: tuple[tuple[str, str], ...] = tuple(zip(OUTPUT_NAMES[0:6], OUTPUT_NAMES[3:9]))


@dataclass(frozen=True)
class NativeModel:
    name: str                       # folder under fmu_src/native/
    identifiers: dict[int, str]     # FMI version -> model identifier (= FMU file name)
    description: str
    sources: tuple[str, ...]        # the model's C sources besides model.c (in fmu_src/native/)
    headers: tuple[str, ...]
    states: tuple[tuple[str, str], ...]   # () = co-simulation only
    table: tuple[Variable, ...] = PLATE_VARIABLES
    parameters: tuple[str, ...] = PARAMETER_NAMES   # config.h's PAR_* (the model reads these)
    outputs: tuple[str, ...] = OUTPUT_NAMES         # OUT_*
    inputs: tuple[str, ...] = INPUT_NAMES           # IN_*
    defines: tuple[tuple[str, str], ...] = ()       # further macros of config.h
    generated: tuple[tuple[str, Callable[[], str]], ...] = ()   # further generated sources
    default_experiment: tuple[float, float, float] = DEFAULT_EXPERIMENT
    resources: tuple[tuple[str, Path], ...] = ()   # files shipped in the FMU's resources/
    # model exchange: each output's direct dependencies on the states and inputs (None: the
    # plate's, read off its generic output map)
    me_dependencies: Callable[[], dict[str, tuple[str, ...]]] | None = None
    # model exchange: the variables whose values are the event indicators (FMI 2's
    # numberOfEventIndicators, FMI 3's EventIndicator elements; config.h's N_EVENT_INDICATORS)
    event_indicators: tuple[str, ...] = ()


MODELS: dict[str, NativeModel] = {
    "plate": NativeModel(
        "plate", {2: "Plate3dofNative2", 3: "Plate3dofNative3"},
        "Rigid plate on four spring-damper supports, 3 DOF (bounce w, roll phi_x, pitch phi_y), "
        "with mass, support and excitation asymmetry; co-simulation: exact first-order-hold "
        "step with the damper-jump rule; model exchange: the continuous model (plate3dof, "
        "native C)", ("plate_model.c", "plate_contact.c", "root_brent.c", "linalg.c", "pyrepr.c"),
        ("plate_model.h", "plate_contact.h", "root_brent.h", "linalg.h", "pyrepr.h"), PLATE_STATES,
        event_indicators=tuple(f"z{j}" for j in range(1, 5))),
    "copy": NativeModel(
        "copy", {2: "Plate3dofCopy2", 3: "Plate3dofCopy3"},
        "The plate's variables with no physics: output i is a copy of input i mod 8 (the floor "
        "of the FMI calls for the benchmarks)", (), (), ()),
}

def _unilateral_by_default(base: NativeModel, identifier: str, what: str) -> NativeModel:
    """`base` with unilateral = true by default (its table's one entry changed): for the fuzzer
    (tests/fuzz_support.FUZZ_MODELS), so that its random sequences run the lift-off code
    (contact events, indicators, states with an open contact set) from the first call."""
    from dataclasses import replace

    table = tuple(v._replace(start=True) if v.name == "unilateral" else v for v in base.table)
    return replace(base, identifiers={v: f"{identifier}{v}" for v in (2, 3)},
                   description=f"{base.description}; {what} (lift-off) by default", table=table)


MODELS["plate_unilateral"] = _unilateral_by_default(MODELS["plate"], "Plate3dofNativeUnilateral",
                                                     "unilateral supports")


def _source_models() -> dict[str, NativeModel]:
    """One native FMU per source kind of plate3dof.profiles.SOURCES: its SourceSpec table, the
    shared source/model.c and sources.c, SOURCE_KIND telling which profile."""
    from ..profiles.measured import EXAMPLE_CSV, example_csv_path
    from .native_sources import KIND_INDEX, TABLES_H, source_tables_header

    out = {}
    for name, spec in SOURCES.items():
        out[f"source_{name}"] = NativeModel(
            "source", {2: f"{spec.model_name}Native2", 3: f"{spec.model_name}Native3"},
            spec.description + " (native C: plate3dof's sources.c)", ("sources.c",),
            ("sources.h", TABLES_H), (), spec.variables,
            parameters=tuple(p.name for p in spec.parameters),
            outputs=tuple(v.name for v in OUTPUT_VARIABLES), inputs=(),
            defines=(("SOURCE_KIND", f"{KIND_INDEX[name]}  /* {name} */"),),
            generated=((TABLES_H, source_tables_header),), default_experiment=(0.0, 1.0, 1e-3),
            resources=((EXAMPLE_CSV, example_csv_path()),) if name == "csv" else ())
    return out


MODELS.update(_source_models())


def _wheelset_model() -> NativeModel:
    """The wheelset of the vehicle system (issue 18): every field named, none the plate's."""
    from ..wheelset_variables import (RAIL_ACCELERATION_INPUTS, WHEELSET_INPUTS, WHEELSET_OUTPUTS,
                                      WHEELSET_PARAMETERS,
                                      WHEELSET_STATES, WHEELSET_VARIABLES,
                                      wheelset_me_dependencies)

    return NativeModel(
        name="wheelset", identifiers={2: "Plate3dofWheelset2", 3: "Plate3dofWheelset3"},
        description="One rigid wheelset with its two axle boxes on the rail (bounce z, roll "
        "theta), a Kelvin wheel-rail element per wheel; inputs the axle-box spring forces and "
        "the rail heights and rates, outputs the axle-box heights and rates (no direct "
        "feedthrough from the forces) and the wheel-rail forces; co-simulation: exact "
        "first-order-hold step with the damper-jump rule; model exchange: the continuous "
        "model (plate3dof, native C)",
        sources=("root_brent.c", "linalg.c", "pyrepr.c"),
        headers=("root_brent.h", "linalg.h", "pyrepr.h"), states=WHEELSET_STATES,
        table=WHEELSET_VARIABLES, parameters=WHEELSET_PARAMETERS, outputs=WHEELSET_OUTPUTS,
        inputs=(*WHEELSET_INPUTS, *RAIL_ACCELERATION_INPUTS), defines=(), generated=(),
        default_experiment=(0.0, 1.0, 1e-4),
        resources=(), me_dependencies=wheelset_me_dependencies,
        event_indicators=("zN_L", "zN_R"))


MODELS["wheelset"] = _wheelset_model()


def _spring_wheelset_model() -> NativeModel:
    """The motion-coupled wheelset (plate3dof.motion_coupling): the wheelset's model.c and
    sources with WHEELSET_MOTION, carrying the plate's two axle-box springs; for generic
    masters. Its own variables, the rest the wheelset's."""
    from dataclasses import replace

    from ..wheelset_variables import (RAIL_ACCELERATION_INPUTS, SPRING_WHEELSET_INPUTS,
                                      SPRING_WHEELSET_OUTPUTS,
                                      SPRING_WHEELSET_PARAMETERS, SPRING_WHEELSET_VARIABLES,
                                      spring_wheelset_me_dependencies)

    return replace(
        MODELS["wheelset"],
        identifiers={2: "Plate3dofWheelsetSpring2", 3: "Plate3dofWheelsetSpring3"},
        description="One rigid wheelset with its two axle boxes on the rail (bounce z, roll "
        "theta), a Kelvin wheel-rail element per wheel, carrying the plate's two axle-box "
        "spring-dampers; inputs the plate's body motion above the springs and the rail heights "
        "and rates, outputs the axle-box heights and rates (no direct feedthrough: motion "
        "coupling, stable in a generic master), the springs' and the wheel-rail forces; "
        "co-simulation: exact first-order-hold step, the plate's motion a continuous input, "
        "the damper-jump rule for the rails; model exchange: the continuous model (plate3dof, "
        "native C)",
        table=SPRING_WHEELSET_VARIABLES, parameters=SPRING_WHEELSET_PARAMETERS,
        outputs=SPRING_WHEELSET_OUTPUTS, inputs=(*SPRING_WHEELSET_INPUTS, *RAIL_ACCELERATION_INPUTS),
        defines=(("WHEELSET_MOTION", "1  /* the motion-coupled form */"),),
        me_dependencies=spring_wheelset_me_dependencies)


MODELS["wheelset_spring"] = _spring_wheelset_model()


MODELS["wheelset_unilateral"] = _unilateral_by_default(
    MODELS["wheelset"], "Plate3dofWheelsetUnilateral", "unilateral wheel-rail contacts")
# what build_all builds: the plate, every source and both wheelsets (the copy FMU only for the
# benchmarks)
DEFAULT_MODELS: tuple[str, ...] = ("plate", *(m for m in MODELS if m.startswith("source_")),
                                   "wheelset", "wheelset_spring")


def fmu_file(model: str, fmi_version: int = 2) -> str:
    """The FMU file name of a native model (SSP packages refer to the FMI 2.0 ones)."""
    return f"{MODELS[model].identifiers[fmi_version]}.fmu"

FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}


# ---- the modelDescriptions -------------------------------------------------------------------

def _me_dependencies(table: Sequence[Variable], states: Sequence[tuple[str, str]],
                     given: Callable[[], dict[str, tuple[str, ...]]] | None = None
                     ) -> dict[str, tuple[str, ...]]:
    """Model exchange: each output's direct dependencies on the states and inputs (no jump):
    the model's own (given), else the plate's from its generic output map."""
    if not states:
        return {}
    if given is not None:
        return given()
    C, Dh, Dr, _ = generic_output_map().matrices
    state_names = [s for s, _ in states]
    out = {}
    for i, name in enumerate(OUTPUT_NAMES):
        out[name] = tuple([s for k, s in enumerate(state_names) if C[i, k] != 0] +
                          [f"h{j + 1}" for j in range(4) if Dh[i, j] != 0] +
                          [f"dh{j + 1}" for j in range(4) if Dr[i, j] != 0])
    names = {v.name for v in table}
    for j in range(1, 5):   # the force transmitted: Q_j's (or 0 while open)
        if f"F{j}" in names:
            out[f"F{j}"] = out[f"Q{j}"]
    return out


def _dependencies(table: Sequence[Variable], states, given=None) -> dict[str, list[str]]:
    """Union of the co-simulation and the model-exchange dependencies of every output, in
    table order (for a Boolean output such as liftoff: every input, and every state)."""
    me = _me_dependencies(table, states, given)
    order = {v.name: i for i, v in enumerate(table)}
    out = {}
    for v in table:
        if v.causality != "output":
            continue
        deps = set(v.depends) | set(me.get(v.name, ()))
        if v.type != "Real" and states:
            deps |= {s for s, _ in states}
        out[v.name] = sorted(deps, key=order.get)
    return out


def model_description(model: NativeModel, fmi_version: int, guid: str,
                      source_files: Sequence[str]) -> ET.Element:
    """The modelDescription of one native FMU (FMI 2.0 or 3.0) from the variable table."""
    table = model.table
    ident = model.identifiers[fmi_version]
    vr = {v.name: i for i, v in enumerate(table)}
    derivative_of = {d: s for s, d in model.states}
    deps = _dependencies(table, model.states, model.me_dependencies)
    me_deps = _me_dependencies(table, model.states, model.me_dependencies)
    caps = {"canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "true", "canNotUseMemoryManagementFunctions": "true",
            "canBeInstantiatedOnlyOncePerProcess": "false", "needsExecutionTool": "false"}
    if fmi_version == 2:
        root = ET.Element("fmiModelDescription", {
            "fmiVersion": "2.0", "modelName": ident, "guid": guid, "description": model.description,
            "generationTool": "plate3dof", "variableNamingConvention": "flat",
            "numberOfEventIndicators": str(len(model.event_indicators))})

        def files(parent: ET.Element) -> None:
            sf = ET.SubElement(parent, "SourceFiles")
            for f in source_files:
                ET.SubElement(sf, "File", name=f)
        if model.states:
            me = ET.SubElement(root, "ModelExchange", {"modelIdentifier": ident, **caps,
                                                       "completedIntegratorStepNotNeeded": "true"})
            files(me)
        cs = ET.SubElement(root, "CoSimulation", {
            "modelIdentifier": ident, **caps, "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0",
            "canRunAsynchronuously": "false"})
        files(cs)
    else:
        caps3 = {"canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
                 "providesDirectionalDerivatives": "true", "providesAdjointDerivatives": "true",
                 "canBeInstantiatedOnlyOncePerProcess": "false", "needsExecutionTool": "false"}
        root = ET.Element("fmiModelDescription", {
            "fmiVersion": "3.0", "modelName": ident, "instantiationToken": guid,
            "description": model.description, "generationTool": "plate3dof",
            "variableNamingConvention": "flat"})
        if model.states:
            ET.SubElement(root, "ModelExchange", {"modelIdentifier": ident, **caps3,
                                                  "needsCompletedIntegratorStep": "false"})
        ET.SubElement(root, "CoSimulation", {"modelIdentifier": ident, **caps3,
                                             "canHandleVariableCommunicationStepSize": "true"})
    units = [v.unit for v in table if v.type == "Real"] + (["s"] if fmi_version == 3 else [])
    root.append(unit_definitions(units))
    cats = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", name=name, description=text)
    start, stop, step = model.default_experiment
    ET.SubElement(root, "DefaultExperiment", startTime=repr(start), stopTime=repr(stop),
                  stepSize=repr(step))
    mv = ET.SubElement(root, "ModelVariables")
    if fmi_version == 3:   # FMI 3 requires the independent variable; its vr follows the table's
        ET.SubElement(mv, "Float64", name="time", valueReference=str(len(table)),
                      causality="independent", variability="continuous", unit="s",
                      description="simulation time")
    for i, v in enumerate(table):
        if not v.description:
            raise ValueError(f"variable {v.name} has no description")
        attrs = {"name": v.name, "valueReference": str(i), "description": v.description,
                 "causality": v.causality, "variability": variability(v)}
        if v.causality in ("output", "calculatedParameter"):
            attrs["initial"] = "calculated"
        type_attrs = {}
        if v.type == "Real":
            type_attrs["unit"] = v.unit
            if v.name in derivative_of:   # FMI 2: 1-based index of the state; FMI 3: its vr
                s = vr[derivative_of[v.name]]
                type_attrs["derivative"] = str(s + 1 if fmi_version == 2 else s)
        start_element = None
        if v.causality in ("parameter", "input"):
            if v.start is None:
                raise ValueError(f"{v.causality} {v.name} needs a start value")
            if v.type == "String" and fmi_version == 3:   # FMI 3: <Start value=".."/>
                start_element = _start_text(v)
            else:
                type_attrs["start"] = _start_text(v)
        if fmi_version == 2:
            sv = ET.SubElement(mv, "ScalarVariable", attrs)
            ET.SubElement(sv, v.type, type_attrs)
        else:
            tag = {"Real": "Float64", "Boolean": "Boolean", "Integer": "Int32", "String": "String"}[v.type]
            el = ET.SubElement(mv, tag, {**attrs, **type_attrs})
            if start_element is not None:
                ET.SubElement(el, "Start", value=start_element)
    ref = (lambda n: str(vr[n] + 1)) if fmi_version == 2 else (lambda n: str(vr[n]))
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [v.name for v in table if v.causality == "output"]
    derivatives = [d for _, d in model.states]
    initial = sorted({*outputs, *derivatives,
                      *(v.name for v in table if v.causality == "calculatedParameter")}, key=vr.get)
    if fmi_version == 2:
        node = ET.SubElement(ms, "Outputs")
        for n in outputs:
            ET.SubElement(node, "Unknown", index=ref(n), dependencies=" ".join(map(ref, deps[n])))
        if derivatives:
            node = ET.SubElement(ms, "Derivatives")
            for d in derivatives:
                ET.SubElement(node, "Unknown", index=ref(d),
                              dependencies=" ".join(map(ref, sorted(me_deps[d], key=vr.get))))
        node = ET.SubElement(ms, "InitialUnknowns")
        for n in initial:   # no dependencies attribute: may depend on every known
            ET.SubElement(node, "Unknown", index=ref(n))
    else:
        for n in outputs:
            ET.SubElement(ms, "Output", valueReference=ref(n),
                          dependencies=" ".join(map(ref, deps[n])))
        for d in derivatives:
            ET.SubElement(ms, "ContinuousStateDerivative", valueReference=ref(d),
                          dependencies=" ".join(map(ref, sorted(me_deps[d], key=vr.get))))
        for n in initial:
            ET.SubElement(ms, "InitialUnknown", valueReference=ref(n))
        for z in model.event_indicators:
            ET.SubElement(ms, "EventIndicator", valueReference=ref(z))
    return root


def build_description(model: NativeModel, sources: Sequence[str]) -> bytes:
    """sources/buildDescription.xml of an FMI 3.0 FMU."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    bc = ET.SubElement(root, "BuildConfiguration", modelIdentifier=model.identifiers[3])
    fs = ET.SubElement(bc, "SourceFileSet", language="C99")
    for s in sources:
        ET.SubElement(fs, "SourceFile", name=s)
    return _xml_bytes(root)


# ---- the build ---------------------------------------------------------------------------------

def _platforms(platforms: str | Iterable[str]) -> list[str]:
    if platforms == "all":
        if toolchain.have_zig():   # through the module: one name to patch in tests
            return list(TARGETS)
        warnings.warn("the ziglang package is not installed: building the native FMUs for the "
                      f"host platform only, with the system C compiler (missing: "
                      f"{', '.join(p for p in TARGETS if p != host_platform())}); "
                      "pip install ziglang to build them all")
        return [host_platform()]
    if platforms == "host":
        return [host_platform()]
    names = list(platforms)
    unknown = [p for p in names if p not in TARGETS]
    if unknown:
        raise ValueError(f"platforms {unknown} unknown (known: {', '.join(TARGETS)}, 'all', 'host')")
    return names


def source_tree(model: NativeModel, fmi_version: int, guid: str) -> dict[str, bytes]:
    """The flat sources folder of one FMU: glue, model, FMI headers and the generated config.h."""
    src = {}
    generated = {n for n, _ in model.generated}
    for name in (f"fmi{fmi_version}Functions.c", *GLUE_SOURCES, *GLUE_HEADERS,
                 *model.sources, *(h for h in model.headers if h not in generated)):
        src[name] = (NATIVE_DIR / name).read_bytes()
    for name in ("model.c", "model_data.h"):
        src[name] = (NATIVE_DIR / model.name / name).read_bytes()
    headers = fmi_headers_dir()
    for name in FMI_HEADERS[fmi_version]:
        src[name] = (headers / name).read_bytes()
    src["config.h"] = config_header(model.table, model_identifier=model.identifiers[fmi_version],
                                    guid=guid, states=model.states, parameters=model.parameters,
                                    outputs=model.outputs, inputs=model.inputs,
                                    defines=model.defines,
                                    event_indicators=model.event_indicators).encode()
    for name, text in model.generated:
        src[name] = text().encode()
    return src


def c_sources(model: NativeModel, fmi_version: int) -> list[str]:
    return [f"fmi{fmi_version}Functions.c", *GLUE_SOURCES, "model.c", *model.sources]


def _guid(model: NativeModel, fmi_version: int) -> str:
    """Hash of everything that goes into the binaries, so the same sources give the same guid."""
    src = source_tree(model, fmi_version, guid="")
    return content_guid(f"{model.identifiers[fmi_version]} FMI {fmi_version}".encode(), src)


def _source_folder(identifier: str, src: dict[str, bytes], fallback: Path) -> Path:
    """The folder the compiler runs in: one per distinct source tree, kept under
    build/native-src/ (plate3dof.paths.build_dir). zig's cache keys a C object by its path as
    well as its content, so a fresh temporary folder per build missed it every time (1.9 s per
    platform and FMI version, against 0.05 s from the cache, measured). Written to a sibling
    and renamed, so concurrent builds (the test workers) never see a half-written tree; where
    build/ is not writable, a folder inside `fallback`."""
    digest = hashlib.sha256(b"".join(hashlib.sha256(n.encode() + b"\0" + d).digest()
                                     for n, d in sorted(src.items()))).hexdigest()[:16]
    try:
        root = build_dir() / "native-src"
        final = root / f"{identifier}-{digest}"
        if not final.is_dir():
            root.mkdir(parents=True, exist_ok=True)
            part = Path(tempfile.mkdtemp(prefix=f".{identifier}-", dir=root))
            for name, data in src.items():
                (part / name).write_bytes(data)
            try:
                os.rename(part, final)
            except OSError:   # another process renamed the same tree first
                shutil.rmtree(part, ignore_errors=True)
        return final
    except OSError:
        folder = fallback / "sources"
        folder.mkdir(parents=True)
        for name, data in src.items():
            (folder / name).write_bytes(data)
        return folder


def _includes(src: dict[str, bytes], name: str, seen: set[str] | None = None) -> set[str]:
    """The sources folder's files `name` includes, directly or through another (#include "...")."""
    seen = set() if seen is None else seen
    for inc in re.findall(rb'^[ \t]*#[ \t]*include[ \t]*"([^"]+)"', src[name], re.M):
        inc = inc.decode()
        if inc in src and inc not in seen:
            seen.add(inc)
            _includes(src, inc, seen)
    return seen


def shared_sources(src: dict[str, bytes], sources: Sequence[str]) -> list[str]:
    """The C sources whose includes never reach config.h (the one generated, per-FMU header):
    their objects are the same in every model and FMI version of a platform (sources.c of the six
    source FMUs, with its tables: 0.8 s a compile), so build_natives compiles each once per
    platform, in one folder (zig's cache keys by path), and links it into every library."""
    return [n for n in sources if "config.h" not in _includes(src, n)]


def build_native(out_dir: Path, model: str = "plate", fmi_versions: Sequence[int] = (2, 3),
                 platforms: str | Iterable[str] = "all", jobs: int = 2) -> dict[str, Path]:
    """Build the native FMUs of one model; returns {model identifier: FMU path}.

    platforms: "all" (the default: every platform of TARGETS), "host", or a list of names."""
    return build_natives(out_dir, (model,), fmi_versions, platforms, jobs)


def build_natives(out_dir: Path, models: Sequence[str], fmi_versions: Sequence[int] = (2, 3),
                  platforms: str | Iterable[str] = "all", jobs: int = 2) -> dict[str, Path]:
    """Build the native FMUs of several models in one pool of compiles; returns {model
    identifier: FMU path}. The Windows links go last: from a cold cache they wait for zig's
    MinGW (tasks.py's warm-up builds it during the install), and in one pool every other
    platform's compiles of every model run meanwhile, where one pool per model waited at each."""
    names = _platforms(platforms)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    result = {}
    with tempfile.TemporaryDirectory(prefix="plate3dof_native_") as tmp:
        jobs_list = []
        trees = {}
        shared: dict[str, bytes] = {}
        for model in models:
            spec = MODELS[model]
            for version in fmi_versions:
                ident = spec.identifiers[version]
                guid = _guid(spec, version)
                src = source_tree(spec, version, guid)
                src_dir = _source_folder(ident, src, Path(tmp) / ident)
                trees[model, version] = (guid, src)
                sources = c_sources(spec, version)
                common = shared_sources(src, sources)
                for name in common:
                    for f in (name, *_includes(src, name)):
                        if shared.setdefault(f, src[f]) != src[f]:
                            raise ValueError(f"two models share the source {f} with other contents")
                own = [n for n in sources if n not in common]
                for p in names:   # the file name is the library's own name (soname, DLL name)
                    out = Path(tmp) / ident / p / f"{ident}{TARGETS[p].ext}"
                    out.parent.mkdir(parents=True)
                    objects = [Path(tmp) / "shared" / p / f"{n}.o" for n in common]
                    jobs_list.append((model, version, p, src_dir, own, objects, out))
        shared_dir = _source_folder("shared", shared, Path(tmp) / "shared-src") if shared else None
        objects = sorted({o for *_, objs, _ in jobs_list for o in objs})
        last = lambda p: p.endswith("windows")   # noqa: E731
        with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
            for o in objects:
                o.parent.mkdir(parents=True, exist_ok=True)
            for f in [pool.submit(compile_object, o.parent.name, shared_dir, o.stem, o)
                      for o in sorted(objects, key=lambda o: last(o.parent.name))]:
                f.result()
            futures = [pool.submit(compile_binary, p, d, own, o, objs)
                       for *_, p, d, own, objs, o in sorted(jobs_list, key=lambda j: last(j[2]))]
            for f in futures:
                f.result()
        for model in models:
            spec = MODELS[model]
            for version in fmi_versions:
                guid, src = trees[model, version]
                ident = spec.identifiers[version]
                built = {p: out.read_bytes() for m, v, p, *_, out in jobs_list
                         if (m, v) == (model, version)}
                result[ident] = write_zip(out_dir / f"{ident}.fmu",
                                          _fmu_files(spec, version, guid, src, built))
    return result


def _fmu_files(spec: NativeModel, version: int, guid: str, src: dict[str, bytes],
               built: dict[str, bytes]) -> dict[str, bytes]:
    """The FMU's files: each platform's binary where FMI puts it, the sources, the resources,
    the buildDescription (FMI 3) and the modelDescription."""
    ident = spec.identifiers[version]
    files: dict[str, bytes] = {}
    for p, data in built.items():
        t = TARGETS[p]
        if version == 3:
            files[f"binaries/{t.fmi3}/{ident}{t.ext}"] = data
        elif not p.endswith("darwin"):
            files[f"binaries/{t.fmi2}/{ident}{t.ext}"] = data
    darwin = {p: d for p, d in built.items() if p.endswith("darwin")}
    if version == 2 and darwin:   # FMI 2: one darwin64 folder, so one universal binary
        files[f"binaries/darwin64/{ident}.dylib"] = (universal_macho(darwin) if len(darwin) > 1
                                                     else next(iter(darwin.values())))
    for name, data in src.items():
        files[f"sources/{name}"] = data
    for name, path in spec.resources:
        files[f"resources/{name}"] = Path(path).read_bytes()
    sources = c_sources(spec, version)
    if version == 3:
        files["sources/buildDescription.xml"] = build_description(spec, sources)
    root = model_description(spec, version, guid, sources)
    files["modelDescription.xml"] = _xml_bytes(root)
    return files


def source_digest(model: str = "plate") -> str:
    """A short hash of the native sources and the table (for caching builds outside the repo)."""
    spec = MODELS[model]
    h = hashlib.sha256()
    for v in (2, 3):
        h.update(_guid(spec, v).encode())
    return h.hexdigest()[:16]


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("--model", default="plate", choices=sorted(MODELS))
    ap.add_argument("--platforms", default="all", help="all, host or a comma list")
    ap.add_argument("--fmi", default="2,3")
    a = ap.parse_args()
    plats = a.platforms if a.platforms in ("all", "host") else a.platforms.split(",")
    for ident, path in build_native(a.out, a.model, tuple(int(x) for x in a.fmi.split(",")),
                                    plats).items():
        print(f"{ident}: {path}")
