"""SSP 1.0 packages of the project's systems: SSD/SSV writer, .ssp packer and an SSP runner.

Writer. A `System` (components, each an FMU with its variable table; connections; one
parameter binding per component; the experiment) becomes SystemStructure.ssd; a `ParameterSet`
becomes an .ssv file. Connectors come from the components' `Variable` tables (inputs and
outputs; parameters are reached through bindings, not connectors), with units from the same
entries. Written so that three tools read the same file:
- fmpy (`read_ssd` validates against the SSP 1.0 XSDs; `simulate_ssp` ignores bindings);
- libcosim: it applies only the FIRST ParameterBinding of each component, ignores bindings on
  the system, needs startElement and endElement on every connection and a type on every
  connector, and takes its step size from the OSP FixedStepAlgorithm annotation of the
  DefaultExperiment. Hence the binding a component is run with comes first, at component level;
  a set shared by two components (vehicle geometry and speed: lx1..lx4, ly1..ly4, v) is one
  .ssv file bound to both, each component taking the names it has (SSP: names a component lacks
  are not applied to it);
- ecos: it reads only SystemStructure.ssd and applies, at init(parameter_set=name), the sets of
  that name (the ssv:ParameterSet's name attribute) of every component. Hence every set is
  named as its run or variant, and a component may carry further variants' sets after its
  binding (`Component.alternatives`; the binding is repeated last, so that SSP's rule, every
  binding applied with a later one taking priority, gives the binding's values too);
- the runner below, and `run_ssp_libcosim`, `run_ssp_ecos` (the other two masters).

Archive (`pack_ssp`): SystemStructure.ssd at the root (the default scenario), variant SSDs
<name>.ssd beside it (SSP 1.0: further .ssd files at the root are variants of the system), FMUs
and .ssv files under resources/.

Runner (`run_ssp`): reads the SSD with fmpy's reader (validating), applies the ParameterBindings
of the system and of each component (.ssv files and inline values; a component's in order, or
only the sets of one name with `parameter_set`), the DefaultExperiment and
its step size, and runs the components with plate3dof.cosim.master in dependency order (the
master's Gauss-Seidel order). A cycle in the component graph runs when the master can break
it at outputs without direct feedthrough (a feedback loop, e.g. the vehicle system's plate and
wheelsets); an algebraic loop is refused with its connections named. `SSPRunner` reuses the FMU instances across the variants.
"""
from __future__ import annotations

import math
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from lxml import etree

from ..variables import Variable
from .master import endpoint_problem

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION = "com.opensimulationplatform"
MASTERS_ANNOTATION = "org.plate3dof.masters"
P3_NS = "urn:plate3dof:ssp"
# osp declared on the root: libcosim iterates osp:Algorithm's children with boost's property
# tree, where an xmlns attribute on that element would read as an algorithm named <xmlattr>
NSMAP_SSD = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS}
NSMAP_SSV = {"ssv": SSV_NS, "ssc": SSC_NS}
SSP_VERSION = "1.0"
FMU_TYPE = "application/x-fmu-sharedlibrary"
DEFAULT_SSD = "SystemStructure.ssd"
GENERATOR = "plate3dof.cosim.ssp"
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)

Value = float | int | bool | str


class SSPError(ValueError):
    """An SSP (or a system to be written as one) breaks a rule; the message names it."""


# --- the description of a system ---------------------------------------------------------------
@dataclass(frozen=True)
class ParameterSet:
    """Named values; written as resources/<name>.ssv (or inline)."""

    name: str
    values: Mapping[str, Value]
    description: str = ""

    @property
    def resource(self) -> str:
        return f"resources/{self.name}.ssv"


@dataclass(frozen=True)
class Component:
    """One FMU instance. `binding`: the ParameterSet bound to it, its first ParameterBinding
    (libcosim applies a component's first binding); `inline`: write the sets into the SSD
    instead of files. `alternatives`: further named sets of the same names (other variants of
    the system) for masters that apply a parameter set by name (ecos: init(parameter_set=...));
    written after the binding, and the binding once more after them, so that SSP's rule (every
    binding applied, a later one taking priority) gives the binding's values too."""

    name: str
    fmu: str                                   # file name under resources/
    variables: tuple[Variable, ...]
    binding: ParameterSet | None = None
    inline: bool = False
    alternatives: tuple[ParameterSet, ...] = ()

    @property
    def bindings(self) -> tuple[ParameterSet, ...]:
        """The sets in the order they are written (see the class)."""
        if self.binding is None:
            return ()
        if not self.alternatives:
            return (self.binding,)
        return (self.binding, *self.alternatives, self.binding)

    @property
    def source(self) -> str:
        return f"resources/{self.fmu}"

    def variable(self, name: str) -> Variable:
        for v in self.variables:
            if v.name == name:
                return v
        raise SSPError(f"component {self.name} ({self.fmu}) has no variable {name!r}")


Connection = tuple[str, str, str, str]   # (start element, start connector, end element, end connector)


@dataclass(frozen=True)
class System:
    name: str
    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    stop_time: float
    step_size: float
    start_time: float = 0.0
    description: str = ""
    masters: str = ""   # which masters the system is offered for: an org.plate3dof.masters annotation

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise SSPError(f"system {self.name} has no component {name!r} "
                       f"(components: {', '.join(c.name for c in self.components)})")

    @property
    def parameter_sets(self) -> dict[str, ParameterSet]:
        """The file-bound sets, by name (a set bound to several components appears once)."""
        out: dict[str, ParameterSet] = {}
        for c in self.components:
            for ps in (() if c.inline else c.bindings):
                seen = out.setdefault(ps.name, ps)
                if seen is not ps and dict(seen.values) != dict(ps.values):
                    raise SSPError(f"two different parameter sets are named {ps.name!r}")
        return out


def connect_by_name(src: Component, dst: Component, names: Iterable[str]) -> tuple[Connection, ...]:
    """src.n -> dst.n for each name (the source FMUs' outputs carry the plate's input names)."""
    return tuple((src.name, n, dst.name, n) for n in names)


# --- checks --------------------------------------------------------------------------------------
_CONNECTOR_KINDS = {"input": "input", "output": "output"}


def check_system(system: System) -> None:
    """Raise SSPError on the first broken rule: names, connections, bindings, experiment."""
    names = [c.name for c in system.components]
    if len(set(names)) != len(names):
        raise SSPError(f"system {system.name}: component names must be unique, got {names}")
    fmus: dict[str, tuple] = {}
    for c in system.components:
        if fmus.setdefault(c.fmu, c.variables) != c.variables:
            raise SSPError(f"system {system.name}: FMU {c.fmu} is given two different variable tables")
    fed: dict[tuple[str, str], Connection] = {}
    for con in system.connections:
        s, sv, d, dv = con
        problem = endpoint_problem(con, system.component(s).variable(sv),
                                   system.component(d).variable(dv))
        if problem:
            raise SSPError(f"connection {con}: {problem}")
        if (d, dv) in fed:
            raise SSPError(f"input {d}.{dv} is connected twice: {fed[(d, dv)]} and {con}")
        fed[(d, dv)] = con
    for c in system.components:   # fmpy's reader needs every input connector connected
        for v in c.variables:
            if v.causality == "input" and (c.name, v.name) not in fed:
                raise SSPError(f"input {c.name}.{v.name} is not connected (every input connector "
                               "needs a connection)")
    for c in system.components:
        for alt in c.alternatives:
            if c.binding is None or set(alt.values) != set(c.binding.values):
                raise SSPError(f"component {c.name}: alternative parameter set {alt.name} must bind "
                               f"the names its binding binds (SSP applies every binding, the "
                               f"last taking priority: the binding is repeated last)")
        if len({ps.name for ps in c.alternatives} | {c.binding.name if c.binding else None}) \
                != len(c.alternatives) + 1:
            raise SSPError(f"component {c.name}: two of its parameter sets have one name")
    for ps in system.parameter_sets.values():
        holders = [c for c in system.components if any(b.name == ps.name for b in c.bindings)]
        for n in ps.values:
            if not any(n in {v.name for v in c.variables} for c in holders):
                raise SSPError(f"parameter set {ps.name}: {n!r} is a variable of none of the "
                               f"components bound to it ({', '.join(c.name for c in holders)})")
    for c in system.components:
        for ps in c.bindings:
            for n, val in ps.values.items():
                if n in {v.name for v in c.variables}:
                    v = c.variable(n)
                    if v.causality not in ("parameter", "input"):
                        raise SSPError(f"parameter set {ps.name}: {c.name}.{n} is an "
                                       f"{v.causality}, only parameters and inputs can be bound")
                    _check_value(v, val, f"parameter set {ps.name}: {c.name}.{n}")
                elif c.inline:
                    raise SSPError(f"inline parameter set {ps.name}: {c.name} has no variable {n!r}")
    for label, val in (("start_time", system.start_time), ("stop_time", system.stop_time),
                       ("step_size", system.step_size)):
        if not math.isfinite(val):
            raise SSPError(f"system {system.name}: {label} = {val!r} must be finite")
    if not system.stop_time > system.start_time:
        raise SSPError(f"system {system.name}: stop_time {system.stop_time} must exceed start_time "
                       f"{system.start_time}")
    if not system.step_size > 0:
        raise SSPError(f"system {system.name}: step_size {system.step_size} must be > 0")


def _check_value(v: Variable, val: Value, where: str) -> None:
    ok = {"Real": isinstance(val, (int, float)) and not isinstance(val, bool),
          "Integer": isinstance(val, int) and not isinstance(val, bool),
          "Boolean": isinstance(val, bool), "String": isinstance(val, str)}[v.type]
    if not ok:
        raise SSPError(f"{where} = {val!r}: must be a {v.type}")
    if v.type == "Real" and not math.isfinite(float(val)):
        raise SSPError(f"{where} = {val!r}: must be finite")


# --- XML writing ---------------------------------------------------------------------------------
def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def _value_text(vtype: str, val: Value) -> str:
    if vtype == "Boolean":
        return "true" if val else "false"
    if vtype == "Real":
        return repr(float(val))   # shortest text that reads back to the same double
    return str(val)


def _units_element(ns: str, units: Iterable[str]) -> etree._Element | None:
    from ..fmu_build.model_description import base_units   # the one unit grammar of the project

    units = sorted(set(units))
    if not units:
        return None
    node = etree.Element(_q(ns, "Units"))
    for u in units:
        un = etree.SubElement(node, _q(SSC_NS, "Unit"), name=u)
        etree.SubElement(un, _q(SSC_NS, "BaseUnit"), {k: str(e) for k, e in base_units(u).items()})
    return node


def _parameters_element(ps: ParameterSet, types: Mapping[str, Variable]) -> etree._Element:
    """ssv:ParameterSet with one ssv:<Type> per value, typed and unit-tagged from the tables."""
    root = etree.Element(_q(SSV_NS, "ParameterSet"), nsmap=NSMAP_SSV, version=SSP_VERSION,
                         name=ps.name)
    if ps.description:
        root.set("description", ps.description)
    params = etree.SubElement(root, _q(SSV_NS, "Parameters"))
    units = []
    for n, val in ps.values.items():
        v = types[n]
        p = etree.SubElement(params, _q(SSV_NS, "Parameter"), name=n)
        if v.description:
            p.set("description", v.description)
        attrs = {"value": _value_text(v.type, val)}
        if v.type == "Real":
            attrs["unit"] = v.unit
            units.append(v.unit)
        etree.SubElement(p, _q(SSV_NS, v.type), attrs)
    un = _units_element(SSV_NS, units)
    if un is not None:
        root.append(un)
    return root


def _set_types(system: System, ps: ParameterSet) -> dict[str, Variable]:
    types: dict[str, Variable] = {}
    for c in system.components:
        if any(b.name == ps.name for b in c.bindings):
            for v in c.variables:
                if v.name in ps.values:
                    seen = types.setdefault(v.name, v)
                    if (seen.type, seen.unit) != (v.type, v.unit):
                        raise SSPError(f"parameter set {ps.name}: {v.name} is {seen.type} [{seen.unit}] "
                                       f"in one component and {v.type} [{v.unit}] in another")
    return types


def _xml_bytes(root: etree._Element) -> bytes:
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def ssv_bytes(system: System, ps: ParameterSet) -> bytes:
    """The .ssv file of a parameter set bound in `system`."""
    return _xml_bytes(_parameters_element(ps, _set_types(system, ps)))


def ssd_bytes(system: System) -> bytes:
    """SystemStructure.ssd of the system (checked first)."""
    check_system(system)
    root = etree.Element(_q(SSD_NS, "SystemStructureDescription"), nsmap=NSMAP_SSD,
                         version=SSP_VERSION, name=system.name, generationTool=GENERATOR)
    if system.description:
        root.set("description", system.description)
    sysel = etree.SubElement(root, _q(SSD_NS, "System"), name=system.name)
    if system.description:
        sysel.set("description", system.description)
    elements = etree.SubElement(sysel, _q(SSD_NS, "Elements"))
    units = []
    for c in system.components:
        comp = etree.SubElement(elements, _q(SSD_NS, "Component"), name=c.name, type=FMU_TYPE,
                                source=c.source)
        conns = etree.SubElement(comp, _q(SSD_NS, "Connectors"))
        for v in c.variables:
            kind = _CONNECTOR_KINDS.get(v.causality)
            if kind is None:
                continue
            con = etree.SubElement(conns, _q(SSD_NS, "Connector"), name=v.name, kind=kind)
            if v.description:
                con.set("description", v.description)
            attrs = {"unit": v.unit} if v.type == "Real" else {}
            if v.type == "Real":
                units.append(v.unit)
            etree.SubElement(con, _q(SSC_NS, v.type), attrs)
        if c.binding is not None:
            pbs = etree.SubElement(comp, _q(SSD_NS, "ParameterBindings"))
            for ps in c.bindings:
                if c.inline:
                    pb = etree.SubElement(pbs, _q(SSD_NS, "ParameterBinding"))
                    pv = etree.SubElement(pb, _q(SSD_NS, "ParameterValues"))
                    pv.append(_parameters_element(ps, {v.name: v for v in c.variables}))
                else:
                    etree.SubElement(pbs, _q(SSD_NS, "ParameterBinding"), source=ps.resource)
    connections = etree.SubElement(sysel, _q(SSD_NS, "Connections"))
    for s, sv, d, dv in system.connections:
        etree.SubElement(connections, _q(SSD_NS, "Connection"), startElement=s,
                         startConnector=sv, endElement=d, endConnector=dv)
    un = _units_element(SSD_NS, units)
    if un is not None:
        root.append(un)
    de = etree.SubElement(root, _q(SSD_NS, "DefaultExperiment"),
                          startTime=repr(float(system.start_time)), stopTime=repr(float(system.stop_time)))
    ann = etree.SubElement(etree.SubElement(de, _q(SSD_NS, "Annotations")), _q(SSC_NS, "Annotation"),
                           type=OSP_ANNOTATION)
    alg = etree.SubElement(ann, _q(OSP_NS, "Algorithm"))
    etree.SubElement(alg, _q(OSP_NS, "FixedStepAlgorithm"), baseStepSize=repr(float(system.step_size)))
    if system.masters:
        ann = etree.SubElement(etree.SubElement(root, _q(SSD_NS, "Annotations")),
                               _q(SSC_NS, "Annotation"), type=MASTERS_ANNOTATION)
        etree.SubElement(ann, _q(P3_NS, "Masters"), nsmap={"p3": P3_NS}).text = system.masters
    return _xml_bytes(root)


def masters_note(ssp: Path, variant: str | None = None) -> str:
    """The org.plate3dof.masters annotation of an SSD (which masters it is offered for), or ""."""
    el = _ssd_root(ssp, variant).find(f"{{{SSD_NS}}}Annotations/{{{SSC_NS}}}Annotation"
                                      f"[@type='{MASTERS_ANNOTATION}']/{{{P3_NS}}}Masters")
    return "" if el is None else el.text or ""


def system_files(system: System) -> dict[str, bytes]:
    """{archive path: bytes} of the SSD and its .ssv files (no FMUs)."""
    files = {DEFAULT_SSD: ssd_bytes(system)}
    for ps in system.parameter_sets.values():
        files[ps.resource] = ssv_bytes(system, ps)
    return files


# --- packing -------------------------------------------------------------------------------------
def pack_ssp(path: Path, system: System, fmus: Mapping[str, Path],
             variants: Mapping[str, System] = {}) -> Path:
    """Write the .ssp archive: SystemStructure.ssd (`system`), variant SSDs <name>.ssd at the
    root, FMUs and .ssv files under resources/. `fmus` maps FMU file names to built FMUs.
    Deterministic: sorted entries with a fixed time stamp."""
    files = system_files(system)
    for vname, var in variants.items():
        if vname + ".ssd" == DEFAULT_SSD or "/" in vname:
            raise SSPError(f"variant name {vname!r}: must be a plain name other than SystemStructure")
        vf = system_files(var)
        files[f"{vname}.ssd"] = vf.pop(DEFAULT_SSD)
        for k, b in vf.items():
            if files.setdefault(k, b) != b:
                raise SSPError(f"variant {vname}: {k} differs from the file of that name in the archive")
    needed = {c.fmu for s in (system, *variants.values()) for c in s.components}
    missing = needed - set(fmus)
    if missing:
        raise SSPError(f"FMU file(s) {sorted(missing)} needed by {system.name} were not given "
                       f"(given: {sorted(fmus)})")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".ssp.tmp")
    with zipfile.ZipFile(tmp, "w") as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, files[name])
        for fmu in sorted(needed):
            info = zipfile.ZipInfo(f"resources/{fmu}", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_STORED   # an FMU is a zip already
            info.external_attr = 0o644 << 16
            zf.writestr(info, Path(fmus[fmu]).read_bytes())
    tmp.replace(path)
    return path


# --- reading and running -------------------------------------------------------------------------
@dataclass
class Resolved:
    """An SSP read and resolved: what the master needs to run it."""

    name: str
    components: dict[str, tuple[str, dict[str, Value]]]   # instance -> (FMU path in archive, start values)
    connections: list[Connection]
    start_time: float
    stop_time: float | None
    step_size: float | None
    bound_by: dict[tuple[str, str], str] = field(default_factory=dict)   # (instance, var) -> binding


def list_variants(ssp: Path) -> list[str]:
    """Names of the variant SSDs at the archive root (SystemStructure.ssd excluded)."""
    with zipfile.ZipFile(ssp) as zf:
        return sorted(n[:-4] for n in zf.namelist()
                      if n.endswith(".ssd") and "/" not in n and n != DEFAULT_SSD)


def _ssd_root(ssp: Path, variant: str | None) -> etree._Element:
    name = DEFAULT_SSD if variant is None else f"{variant}.ssd"
    with zipfile.ZipFile(ssp) as zf:
        if name not in zf.namelist():
            raise SSPError(f"{ssp}: no {name} at the archive root (variants: "
                           f"{', '.join(list_variants(ssp)) or 'none'})")
        return etree.parse(zf.open(name)).getroot()


def read_system(ssp: Path, variant: str | None = None):
    """fmpy's reading of the SSD (validated against the SSP 1.0 XSD), for SystemStructure.ssd
    with fmpy.ssp.ssd.read_ssd, for a variant with the same reader functions (read_ssd itself
    only opens SystemStructure.ssd)."""
    from fmpy.ssp import ssd as fssd

    if variant is None:
        return fssd.read_ssd(str(ssp))
    root = _ssd_root(ssp, variant)
    fssd.validate_tree(root, "SystemStructureDescription.xsd")
    desc = fssd.SystemStructureDescription(version=root.get("version"), name=root.get("name"))
    desc.system = fssd.handle_system(root.find("ssd:System", namespaces=fssd.ns), filename=str(ssp))
    fssd.add_tree_info(desc.system)
    desc.system.parent = None
    return desc


def _experiment(root: etree._Element) -> tuple[float, float | None, float | None]:
    """startTime, stopTime and the OSP baseStepSize of the DefaultExperiment (fmpy's reader
    does not read the DefaultExperiment)."""
    de = root.find(_q(SSD_NS, "DefaultExperiment"))
    if de is None:
        return 0.0, None, None
    start = float(de.get("startTime", 0.0))
    stop = float(de.get("stopTime")) if de.get("stopTime") is not None else None
    step = None
    for alg in de.iterfind(f"{{{SSD_NS}}}Annotations/{{{SSC_NS}}}Annotation[@type='{OSP_ANNOTATION}']"
                           f"/{{{OSP_NS}}}Algorithm/{{{OSP_NS}}}FixedStepAlgorithm"):
        step = float(alg.get("baseStepSize"))
    return start, stop, step


def _typed(param, where: str) -> Value:
    t, text = param.type, param.value
    if t == "Real":
        return float(text)
    if t == "Integer":
        return int(text)
    if t == "Boolean":
        if text in ("true", "1"):
            return True
        if text in ("false", "0"):
            return False
        raise SSPError(f"{where}: Boolean value {text!r} must be true, false, 1 or 0")
    if t == "String":
        return text
    raise SSPError(f"{where}: parameter type {t} is not supported")


def _model_variables(zf: zipfile.ZipFile, source: str) -> dict[str, object]:
    from fmpy import read_model_description

    with tempfile.TemporaryDirectory(prefix="plate3dof_ssp_md_") as tmp:
        p = Path(tmp) / "m.fmu"
        p.write_bytes(zf.read(source))
        md = read_model_description(str(p), validate=False)
    return {v.name: v for v in md.modelVariables}


def resolve(ssp: Path, variant: str | None = None, parameter_set: str | None = None) -> Resolved:
    """Read the SSD and apply its ParameterBindings: system-level sets (names qualified
    `component.variable`) and component-level sets (plain names), from .ssv files or inline.
    A component's bindings apply in order, a later one taking priority (SSP); with
    `parameter_set` only the sets of that name apply (ecos's rule: the project's SSDs carry
    the other variants as named sets, see Component), and a component bound to sets none of
    which has that name is an error. A component-level name the component lacks is skipped only
    when the same set is also bound to a component that has it (a shared vehicle set);
    otherwise it is an error, as is a variable bound twice to different values by different
    sources (other than a component's later binding), a binding with a prefix or a mapping, and
    a value whose type is not the variable's."""
    from fmpy.ssp.ssd import Component as FComponent, System as FSystem

    ssp = Path(ssp)
    desc = read_system(ssp, variant)
    root = _ssd_root(ssp, variant)
    sysobj = desc.system
    for el in sysobj.elements:
        if isinstance(el, FSystem):
            raise SSPError(f"{ssp}: nested system {el.name!r}: only flat systems are supported")
    comps = [el for el in sysobj.elements if isinstance(el, FComponent)]
    with zipfile.ZipFile(ssp) as zf:
        mvars = {c.name: _model_variables(zf, c.source) for c in comps}
    starts: dict[str, dict[str, Value]] = {c.name: {} for c in comps}
    bound_by: dict[tuple[str, str], str] = {}

    def assign(comp: str, var: str, param, label: str, override: bool = False) -> None:
        where = f"{label}: {comp}.{var}"
        mv = mvars[comp][var]
        if mv.causality not in ("parameter", "input"):
            raise SSPError(f"{where} is an {mv.causality}; only parameters and inputs can be bound")
        val = _typed(param, where)
        want = {"Real": float, "Integer": int, "Boolean": bool, "String": str}[mv.type]
        if type(val) is not want:
            raise SSPError(f"{where}: binding gives a {param.type}, the FMU variable is {mv.type}")
        key = (comp, var)
        if key in bound_by and starts[comp][var] != val and not override:
            raise SSPError(f"{where} bound twice with different values: {starts[comp][var]!r} "
                           f"({bound_by[key]}) and {val!r} ({label})")
        starts[comp][var] = val
        bound_by[key] = label

    def sets_of(binding, owner: str):
        if binding.prefix:
            raise SSPError(f"{owner}: ParameterBinding prefix {binding.prefix!r} is not supported")
        if binding.parameterMapping:
            raise SSPError(f"{owner}: ParameterMapping is not supported")
        label = binding.source or "inline values"
        return [(label, ps) for ps in binding.parameterValues]

    for b in sysobj.parameterBindings:       # system level: component.variable names
        for label, ps in sets_of(b, f"system {sysobj.name}"):
            for p in ps.parameters:
                comp, _, var = p.name.partition(".")
                if comp not in mvars or var not in mvars[comp]:
                    raise SSPError(f"{label}: {p.name!r} names no variable of a component "
                                   f"(components: {', '.join(mvars)})")
                assign(comp, var, p, label)
    holders: dict[str, set[str]] = {}          # .ssv file -> names some bound component has
    for c in comps:
        for b in c.parameterBindings:
            if b.source:
                holders.setdefault(b.source, set()).update(mvars[c.name])
    for c in comps:
        sets = [(b, label, ps) for b in c.parameterBindings
                for label, ps in sets_of(b, f"component {c.name}")]
        if parameter_set is not None and sets:
            names = sorted({ps.name for _, _, ps in sets})
            sets = [s for s in sets if s[2].name == parameter_set]
            if not sets:
                raise SSPError(f"{ssp}: component {c.name} has no parameter set named "
                               f"{parameter_set!r} (its sets: {', '.join(names)})")
        own: set[str] = set()   # names this component's earlier bindings gave: a later one overrides
        for b, label, ps in sets:
            for p in ps.parameters:
                if p.name in mvars[c.name]:
                    assign(c.name, p.name, p, label, override=p.name in own)
                    own.add(p.name)
                elif not (b.source and p.name in holders[b.source]):
                    raise SSPError(f"{label}: {p.name!r} is a variable of no component it is "
                                   f"bound to (bound to {c.name})")
    connections = []
    for con in sysobj.connections:
        if con.startElement is None or con.endElement is None:
            raise SSPError(f"{ssp}: connection {con}: connections to the system's own connectors "
                           "are not supported (give startElement and endElement)")
        if getattr(con, "linearTransformation", None) is not None:
            raise SSPError(f"{ssp}: connection {con}: transformations are not supported")
        for el, var in ((con.startElement, con.startConnector), (con.endElement, con.endConnector)):
            if el not in mvars or var not in mvars[el]:
                raise SSPError(f"{ssp}: connection {con}: {el}.{var} is no FMU variable")
        connections.append((con.startElement, con.startConnector, con.endElement, con.endConnector))
    start, stop, step = _experiment(root)
    return Resolved(desc.name, {c.name: (c.source, starts[c.name]) for c in comps}, connections,
                    start, stop, step, bound_by)


class SSPRunner:
    """Runs an .ssp's SystemStructure.ssd and its variants with plate3dof's co-simulation
    master, reusing FMU instances: the FMUs are extracted once, and every variant with the same
    components and connections runs on the same instances (reset between runs, each run given
    all of its bound values), and each variant's SSD is read and resolved once (the archive
    is taken as unchanged while the runner is open, as its extracted FMUs are). Use as a
    context manager, or call close()."""

    def __init__(self, ssp: Path):
        self.ssp = Path(ssp)
        self._tmp = tempfile.TemporaryDirectory(prefix="plate3dof_ssp_")
        self._files: dict[str, Path] = {}
        self._sims: dict[tuple, object] = {}
        self._resolved: dict[tuple[str | None, str | None], Resolved] = {}
        self.last = None   # the Cosimulation of the last run (its messages, iterations)
        self.flags: list = []   # the last run's validity.Flags (contacts: `_contact_flags`)

    def _fmu(self, source: str) -> Path:
        if source not in self._files:
            path = Path(self._tmp.name) / f"{len(self._files)}" / Path(source).name
            path.parent.mkdir()
            with zipfile.ZipFile(self.ssp) as zf:
                path.write_bytes(zf.read(source))
            self._files[source] = path
        return self._files[source]

    def run(self, variant: str | None = None, *, stop_time: float | None = None,
            step_size: float | None = None, outputs: Sequence[str] | None = None,
            start_values: Mapping[str, Mapping[str, Value]] | None = None,
            parameter_set: str | None = None, **options):
        """One run. Bindings and DefaultExperiment come from the SSD (`variant`: <variant>.ssd;
        `parameter_set`: only the component sets of that name, as ecos applies them, see
        `resolve`); `stop_time`, `step_size` override them, `start_values` ({instance: {var:
        value}}) override bound values; `options` (scheme, tolerance, ...) go to
        Cosimulation.run. Returns the master's structured array ('time' and
        'instance.variable'). Every component's contact outputs are recorded too (returned only
        if asked for): `self.flags` says whether a linear contact pulled or a unilateral one
        lifted (plate3dof.validity.contact_flags, each flag also a ValidityWarning), as the
        library's runs flag what the model cannot vouch for."""
        from .master import Cosimulation, dependency_order

        if (variant, parameter_set) not in self._resolved:   # reading and validating: some 40 ms
            self._resolved[variant, parameter_set] = resolve(self.ssp, variant, parameter_set)
        r = self._resolved[variant, parameter_set]
        stop = stop_time if stop_time is not None else r.stop_time
        step = step_size if step_size is not None else r.step_size
        if stop is None:
            raise SSPError(f"{self.ssp}: no stopTime in the DefaultExperiment; give stop_time")
        if step is None:
            raise SSPError(f"{self.ssp}: no step size (OSP FixedStepAlgorithm baseStepSize) in the "
                           "DefaultExperiment; give step_size")
        unknown = set(start_values or {}) - set(r.components)
        if unknown:
            raise SSPError(f"start_values for unknown component(s) {sorted(unknown)}")
        try:
            order = dependency_order(r.components, r.connections)
        except ValueError:   # a feedback loop: the master breaks it or names its algebraic loop
            order = list(r.components)
        key = (tuple((n, r.components[n][0]) for n in order), tuple(r.connections))
        sim = self._sims.get(key)
        if sim is None:
            sim = self._sims[key] = Cosimulation(
                {n: (self._fmu(r.components[n][0]), {}) for n in order}, r.connections)
        values = {n: {**r.components[n][1], **((start_values or {}).get(n, {}))} for n in order}
        self.last = sim
        watched = _contact_columns(sim)
        asked = None if outputs is None else list(outputs)
        recorded = None if asked is None else asked + [c for c in watched if c not in asked]
        logged = {n: len(inst.log.messages) for n, inst in sim.instances.items()}
        res = sim.run(stop, step, r.start_time, start_values=values, outputs=recorded, **options)
        self.flags = _contact_flags(sim, res, watched, values) + _logged_flags(sim, logged)
        if asked is not None and len(recorded) > len(asked):
            from numpy.lib.recfunctions import repack_fields

            res = repack_fields(res[["time", *asked]])
        return res

    def close(self) -> None:
        try:
            for sim in self._sims.values():
                sim.close()
        finally:
            self._sims = {}
            self._tmp.cleanup()

    def __enter__(self) -> "SSPRunner":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _contact_columns(sim) -> list[str]:
    """'instance.variable' of every contact output of the system's components (validity.
    contact_outputs: contact_lost, liftoff, N_L, N_R, contact_*, n_liftoff*, t_flight*): each
    run records them, asked for or not, so that it can say whether a contact left the model."""
    from ..validity import contact_outputs

    return [f"{n}.{v}" for n, inst in sim.instances.items()
            for v in contact_outputs(v.name for v in inst.md.modelVariables
                                     if v.causality == "output")]


def _truthy(value) -> bool:
    return value is True or (isinstance(value, str) and value.strip().lower() in ("true", "1")) \
        or (isinstance(value, (int, float)) and not isinstance(value, bool) and value != 0)


def _contact_flags(sim, res, columns: Sequence[str], values: Mapping[str, Mapping]) -> list:
    """The run's contact flags (validity.contact_flags): a component is unilateral when its
    `unilateral` parameter is true in the run's values or, unset, by its start value. Each flag
    is also issued as a validity.ValidityWarning (a library caller's warnings filter sees it)."""
    import warnings

    from ..validity import ValidityWarning, contact_flags

    unilateral = {}
    for n, inst in sim.instances.items():
        var = inst.vars.get("unilateral")
        if var is not None:
            unilateral[n] = _truthy(values.get(n, {}).get("unilateral", var.start))
    flags = contact_flags({c: res[c] for c in columns}, res["time"], unilateral)
    for f in flags:
        warnings.warn(str(f), ValidityWarning, stacklevel=3)
    return flags


# flags only an FMU can raise (it alone knows its table and the experiment's stop time); the
# plate's own (static_load, coarse_sampling, short_run) the caller computes from the bindings
FMU_FLAG_CODES = ("track_length",)
VALIDITY_PREFIX = "results outside the model's validity: "   # the FMUs' warning text


def _logged_flags(sim, since: Mapping[str, int]) -> list:
    """The FMU_FLAG_CODES flags the components logged as warnings during the run (a source's
    table shorter than the drive), each named by its instance; also a ValidityWarning."""
    import warnings

    from ..validity import Flag, ValidityWarning

    flags = []
    for n, inst in sim.instances.items():
        for _, status, _, msg in inst.log.messages[since.get(n, 0):]:
            code, _, text = msg.partition(VALIDITY_PREFIX)[2].partition(": ")
            if status == 1 and code in FMU_FLAG_CODES:
                flags.append(Flag(code, f"{n}: {text}"))
    for f in flags:
        warnings.warn(str(f), ValidityWarning, stacklevel=3)
    return flags


def run_ssp(ssp: Path, variant: str | None = None, *, stop_time: float | None = None,
            step_size: float | None = None, outputs: Sequence[str] | None = None,
            start_values: Mapping[str, Mapping[str, Value]] | None = None):
    """One run of an .ssp (SystemStructure.ssd or a variant) with plate3dof's master; see
    SSPRunner.run. For many runs of one archive use an SSPRunner (instances are reused). A
    contact that left the linear model (validity.contact_flags) is a ValidityWarning; an
    SSPRunner keeps the last run's flags in `flags`."""
    with SSPRunner(ssp) as runner:
        return runner.run(variant, stop_time=stop_time, step_size=step_size, outputs=outputs,
                          start_values=start_values)


def run_ssp_libcosim(ssp: Path, variant: str | None = None, *, outputs: Sequence[str],
                     stop_time: float | None = None, step_size: float | None = None):
    """Run an .ssp with libcosim (libcosimpy), a second, C++ master. Time is integer
    nanoseconds there, so start, stop and step must be whole nanoseconds. libcosim applies each
    component's first ParameterBinding (component level only) and steps all components in
    parallel, then transfers outputs to inputs (Jacobi); it transfers at initialization too, so
    a source's values at t0 reach the plate's first step. Its observers sample t0 before
    initialization, so rows start at t0 + dt. `outputs`: 'instance.variable' names (Real or
    Boolean). Returns a structured array like `run_ssp`'s (without the t0 row).

    libcosim runs in a child process, which exits without tearing down: it loads the pythonfmu
    FMUs into its own (Python) process fine, but when it destroys the execution it unloads their
    binaries while the interpreter still holds objects made by them, and the next garbage
    collection may crash; and a process that has also loaded the same FMUs through fmpy crashes
    or fails to instantiate (two copies of binaries exporting the same fmi2 symbols, one
    embedded slave module)."""
    import json
    import os
    import subprocess
    import sys

    import numpy as np

    with tempfile.TemporaryDirectory(prefix="plate3dof_libcosim_out_") as tmp:
        out = Path(tmp) / "result.npy"
        args = json.dumps([str(Path(ssp).resolve()), variant, list(outputs), stop_time, step_size,
                           str(out)])
        scratch = Path(tmp) / "scratch"   # the child's TMPDIR: libcosim's FMU folders end here
        scratch.mkdir()
        env = {**os.environ, "TMPDIR": str(scratch)}
        proc = subprocess.run([sys.executable, "-c", "import sys, plate3dof.cosim.ssp as s; "
                               "s._libcosim_child(sys.argv[1])", args],
                              capture_output=True, text=True, env=env)
        if proc.returncode != 0:
            tail = "\n".join((proc.stderr or proc.stdout).strip().splitlines()[-5:])
            raise SSPError(f"libcosim run of {ssp} ({variant or 'SystemStructure'}) failed: {tail}")
        return np.load(out)


def _libcosim_child(args: str) -> None:
    """Child process body: run, save, and leave at once (no unloading, no final collection)."""
    import gc
    import json
    import os
    import sys

    import numpy as np

    gc.disable()
    ssp, variant, outputs, stop, step, out = json.loads(args)
    try:
        result, _execution = _run_libcosim_here(Path(ssp), variant, outputs, stop, step)
        np.save(out, result)
    except Exception as e:   # report, then leave without teardown either way
        sys.stderr.write(f"{type(e).__name__}: {e}\n")
        sys.stderr.flush()
        os._exit(1)
    sys.stdout.flush()
    os._exit(0)


def _run_libcosim_here(ssp: Path, variant: str | None, outputs: Sequence[str],
                       stop_time: float | None, step_size: float | None):
    import numpy as np
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    root = _ssd_root(ssp, variant)
    start, stop, step = _experiment(root)
    stop = stop_time if stop_time is not None else stop
    step = step_size if step_size is not None else step
    ns = {}
    for label, val in (("start time", start), ("stop time", stop), ("step size", step)):
        if val is None:
            raise SSPError(f"{ssp}: no {label} in the DefaultExperiment; give it")
        ns[label] = round(val * 1e9)
        if abs(ns[label] - val * 1e9) > 1e-3:   # more than a picosecond off
            raise SSPError(f"{label} {val!r} s is not a whole number of nanoseconds (libcosim's time)")
    n_steps = (ns["stop time"] - ns["start time"]) // ns["step size"]
    log_output_level(CosimLogLevel.ERROR)
    with tempfile.TemporaryDirectory(prefix="plate3dof_libcosim_") as tmp:
        with zipfile.ZipFile(ssp) as zf:
            zf.extractall(tmp)
        ssd = Path(tmp) / (DEFAULT_SSD if variant is None else f"{variant}.ssd")
        ex = CosimExecution.from_ssp_file(str(ssd), step_size=ns["step size"])
        infos = {s.name.decode(): s.index for s in ex.slave_infos()}
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        reads = []   # (column, slave index, value reference, type)
        for col in outputs:
            inst, _, var = col.partition(".")
            if inst not in infos:
                raise SSPError(f"output {col!r}: no instance {inst!r} (instances: {', '.join(infos)})")
            vs = {v.name.decode(): v for v in ex.slave_variables(infos[inst])}
            if var not in vs:
                raise SSPError(f"output {col!r}: {inst} has no variable {var!r}")
            reads.append((col, infos[inst], vs[var].reference, CosimVariableType(vs[var].type)))
        dtype = [("time", float)] + [(c, bool if t == CosimVariableType.BOOLEAN else float)
                                     for c, _, _, t in reads]
        groups: dict[tuple[int, CosimVariableType], list[tuple[str, int]]] = {}
        for col, idx, ref, t in reads:   # one observer call per instance and type and step
            groups.setdefault((idx, t), []).append((col, ref))
        out = np.zeros(n_steps, dtype=dtype)
        for k in range(n_steps):
            if not ex.step():
                raise RuntimeError(f"libcosim step {k + 1} failed: {ex.status()}")
            out["time"][k] = ex.status().current_time * 1e-9
            for (idx, t), cols in groups.items():
                get = obs.last_boolean_values if t == CosimVariableType.BOOLEAN else obs.last_real_values
                for (col, _), val in zip(cols, get(idx, [r for _, r in cols])):
                    out[col][k] = val
        return out, ex   # the caller keeps the execution alive (see run_ssp_libcosim)


def parameter_set_names(ssp: Path, variant: str | None = None) -> dict[str, list[str]]:
    """{component: the names of its bound parameter sets, in binding order} of an SSD (the name
    attribute of each ssv:ParameterSet, inline or in its .ssv file: what ecos and libcosim call
    a parameter set)."""
    root = _ssd_root(ssp, variant)
    out: dict[str, list[str]] = {}
    with zipfile.ZipFile(ssp) as zf:
        for comp in root.iterfind(f"{{{SSD_NS}}}System/{{{SSD_NS}}}Elements/{{{SSD_NS}}}Component"):
            names = out.setdefault(comp.get("name"), [])
            for pb in comp.iterfind(f"{{{SSD_NS}}}ParameterBindings/{{{SSD_NS}}}ParameterBinding"):
                if pb.get("source"):
                    ps = etree.fromstring(zf.read(pb.get("source")))
                else:
                    ps = pb.find(f"{{{SSD_NS}}}ParameterValues/{{{SSV_NS}}}ParameterSet")
                names.append(ps.get("name"))
    return out


def variant_archive(ssp: Path, variant: str, dest: Path) -> Path:
    """A copy of the archive at `dest` whose SystemStructure.ssd is the variant's SSD (and no
    other SSD): for masters that read only SystemStructure.ssd, such as ecos."""
    dest = Path(dest)
    with zipfile.ZipFile(ssp) as src:
        if f"{variant}.ssd" not in src.namelist():
            raise SSPError(f"{ssp}: no variant {variant!r} (variants: {', '.join(list_variants(ssp))})")
        with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zf:
            for n in src.namelist():
                if n.endswith(".ssd") and "/" not in n:
                    if n == f"{variant}.ssd":
                        zf.writestr(DEFAULT_SSD, src.read(n))
                    continue
                zf.writestr(n, src.read(n), zipfile.ZIP_STORED if n.endswith(".fmu") else None)
    return dest


def ecos_target(ssp: Path, variant: str | None, folder: Path) -> tuple[Path, str]:
    """(archive, parameter set) that run a variant in ecos, which reads only SystemStructure.ssd
    and applies one named parameter set at init: the archive itself when every component of its
    SystemStructure.ssd carries a set of the variant's name (None: the set every component
    binds first, the default), else a `variant_archive` in `folder` (a variant on other FMUs)
    with the set its components bind first."""
    names = parameter_set_names(ssp)
    if variant is not None and all(variant in n for n in names.values() if n):
        return Path(ssp), variant
    archive = Path(ssp) if variant is None else variant_archive(ssp, variant, Path(folder) / f"{variant}.ssp")
    firsts = {n[0] for n in parameter_set_names(archive).values() if n}
    if len(firsts) != 1:
        raise SSPError(f"{ssp} ({variant or 'SystemStructure'}): its components bind first the "
                       f"different sets {sorted(firsts)}; ecos applies one: give parameter_set")
    return archive, firsts.pop()


def run_ssp_ecos(ssp: Path, variant: str | None = None, *, outputs: Sequence[str],
                 stop_time: float | None = None, step_size: float | None = None,
                 parameter_set: str | None = None):
    """Run an .ssp with ecos (ecospy), a third master, as a user would: it reads the archive's
    SystemStructure.ssd and applies the parameter set named at init (`ecos_target` picks the
    archive and the set of a variant; `parameter_set` overrides the set). ecos steps its
    instances in parallel, then transfers (Jacobi). Rows start at t0 (read after init).
    `outputs`: 'instance.variable' names of any causality (Real, Integer or Boolean: parameters
    read back as the FMU holds them). Runs in a child process, as run_ssp_libcosim does."""
    import json
    import os
    import subprocess
    import sys

    import numpy as np

    with tempfile.TemporaryDirectory(prefix="plate3dof_ecos_out_") as tmp:
        out = Path(tmp) / "result.npy"
        if parameter_set is None:
            target, pset = ecos_target(ssp, variant, Path(tmp))
        else:
            target = Path(ssp) if variant is None else variant_archive(ssp, variant, Path(tmp) / "v.ssp")
            pset = parameter_set
        root = _ssd_root(ssp, variant)
        start, stop, step = _experiment(root)
        stop = stop_time if stop_time is not None else stop
        step = step_size if step_size is not None else step
        if stop is None or step is None:
            raise SSPError(f"{ssp}: no stop time or step size in the DefaultExperiment; give them")
        with zipfile.ZipFile(ssp) as zf:
            sources = {c.get("name"): c.get("source") for c in root.iterfind(
                f"{{{SSD_NS}}}System/{{{SSD_NS}}}Elements/{{{SSD_NS}}}Component")}
            types = {}
            for col in outputs:
                inst, _, var = col.partition(".")
                if inst not in sources:
                    raise SSPError(f"output {col!r}: no instance {inst!r} (instances: {', '.join(sources)})")
                mv = _model_variables(zf, sources[inst])
                if var not in mv:
                    raise SSPError(f"output {col!r}: {inst} has no variable {var!r}")
                types[col] = mv[var].type
        args = json.dumps([str(target.resolve()), pset, types, start, stop, step,
                           str(out)])
        proc = subprocess.run([sys.executable, "-c", "import sys, plate3dof.cosim.ssp as s; "
                               "s._ecos_child(sys.argv[1])", args],
                              capture_output=True, text=True, env={**os.environ, "TMPDIR": tmp})
        if proc.returncode != 0:
            tail = "\n".join((proc.stderr or proc.stdout).strip().splitlines()[-5:])
            raise SSPError(f"ecos run of {ssp} ({variant or 'SystemStructure'}) failed: {tail}")
        return np.load(out)


def _ecos_child(args: str) -> None:
    """Child process body: run, save, and leave at once (no teardown)."""
    import os
    import json
    import sys

    import numpy as np

    target, pset, types, start, stop, step, out = json.loads(args)
    try:
        from ecospy import EcosSimulation
        from ecospy.lib import EcosLib

        EcosLib.set_log_level("err")
        sim = EcosSimulation(ssp_path=target, step_size=step)
        sim.init(start_time=start, parameter_set=pset)
        n = int(round((stop - start) / step))
        getters = {"Real": sim.get_real, "Integer": sim.get_integer, "Boolean": sim.get_bool}
        cols = [(c, getters[t], c.replace(".", "::", 1)) for c, t in types.items()]
        res = np.zeros(n + 1, dtype=[("time", float)] + [(c, bool if t == "Boolean" else float)
                                                         for c, t in types.items()])
        for k in range(n + 1):
            if k:
                sim.step(1)
            res["time"][k] = sim.get_time()
            for c, get, ident in cols:
                res[c][k] = get(ident)
        np.save(out, res)
    except Exception as e:
        sys.stderr.write(f"{type(e).__name__}: {e}\n")
        sys.stderr.flush()
        os._exit(1)
    sys.stdout.flush()
    os._exit(0)


def fmpy_parameter_set(r: Resolved):
    """The bound values of a resolved SSP as the `parameter_set` fmpy.ssp.simulate_ssp takes
    (it ignores the SSD's bindings): names 'instance.variable', values as Python numbers (fmpy
    sets a Boolean to `value != 0.0`, so the text 'false' would read as true). fmpy cannot set
    String variables: a String binding is refused here."""
    from fmpy.ssp.ssd import Parameter, ParameterSet as FParameterSet

    ps = FParameterSet(name="bindings")
    for inst, (_, values) in r.components.items():
        for var, val in values.items():
            if isinstance(val, str):
                raise SSPError(f"{inst}.{var} is a String; fmpy.simulate_ssp cannot set Strings")
            ps.parameters.append(Parameter(name=f"{inst}.{var}", value=val))
    return ps
