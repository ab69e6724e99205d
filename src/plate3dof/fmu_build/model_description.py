"""Fixes to pythonfmu's modelDescription.xml so a built FMU meets the Reference-FMUs bar.

pythonfmu 0.7.0 writes no units, no InitialUnknowns and output entries without dependencies.
From the FMU class's variable table (plate3dof.variables.Variable) this adds UnitDefinitions
and a unit on every Real, a description on every variable, exact start values, a
DefaultExperiment, ModelStructure/Outputs with each output's direct input dependencies and
ModelStructure/InitialUnknowns; then re-zips the FMU deterministically (same sources, same bytes).
"""
from __future__ import annotations

import hashlib
import re
import uuid
import zipfile
from pathlib import Path
from typing import Iterable, Sequence
from xml.etree import ElementTree as ET

from ..variables import Variable

# SI exponents of the symbols a unit string may use: (kg, m, s, A, K, mol, cd, rad)
BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_SYMBOLS: dict[str, tuple[int, ...]] = {
    "1": (0, 0, 0, 0, 0, 0, 0, 0), "kg": (1, 0, 0, 0, 0, 0, 0, 0), "m": (0, 1, 0, 0, 0, 0, 0, 0),
    "s": (0, 0, 1, 0, 0, 0, 0, 0), "A": (0, 0, 0, 1, 0, 0, 0, 0), "K": (0, 0, 0, 0, 1, 0, 0, 0),
    "mol": (0, 0, 0, 0, 0, 1, 0, 0), "cd": (0, 0, 0, 0, 0, 0, 1, 0), "rad": (0, 0, 0, 0, 0, 0, 0, 1),
    "N": (1, 1, -2, 0, 0, 0, 0, 0), "Hz": (0, 0, -1, 0, 0, 0, 0, 0), "J": (1, 2, -2, 0, 0, 0, 0, 0),
    "W": (1, 2, -3, 0, 0, 0, 0, 0), "Pa": (1, -1, -2, 0, 0, 0, 0, 0),
}
_FACTOR = re.compile(r"^([A-Za-z]+|1)(-?\d+)?$")

# fmiModelDescription children in the order of the FMI 2.0 schema
_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions", "LogCategories",
          "DefaultExperiment", "VendorAnnotations", "ModelVariables", "ModelStructure")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def base_units(unit: str) -> dict[str, int]:
    """SI base-unit exponents of a unit string such as 'N.s/m', 'kg.m2', 'm/s2', '1'.

    Grammar: numerator['/'denominator], each a '.'-separated product of symbol[exponent]."""
    parts = unit.split("/")
    if len(parts) > 2 or not all(parts):
        raise ValueError(f"unit {unit!r}: use numerator[/denominator] with '.' between factors")
    total = [0] * len(BASE)
    for sign, part in zip((1, -1), parts):
        for factor in part.split("."):
            m = _FACTOR.match(factor)
            if not m or m.group(1) not in _SYMBOLS:
                raise ValueError(f"unit {unit!r}: factor {factor!r} unknown "
                                 f"(known symbols: {', '.join(_SYMBOLS)}, each with an integer exponent)")
            exp = int(m.group(2) or 1)
            for i, e in enumerate(_SYMBOLS[m.group(1)]):
                total[i] += sign * exp * e
    return {b: e for b, e in zip(BASE, total) if e}


def unit_definitions(units: Iterable[str]) -> ET.Element:
    node = ET.Element("UnitDefinitions")
    for unit in sorted(set(units)):
        u = ET.SubElement(node, "Unit", name=unit)
        ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in base_units(unit).items()})
    return node


def _start_text(v: Variable) -> str:
    if v.type == "Boolean":
        return "true" if v.start else "false"
    if v.type == "Real":
        return repr(float(v.start))   # shortest exact round trip (pythonfmu writes %.16g)
    return str(v.start)


def fix_model_description(xml: bytes, variables: Sequence[Variable],
                          default_experiment: tuple[float, float, float] | None = (0.0, 1.0, 1e-3)
                          ) -> ET.Element:
    """The fixed modelDescription as an element tree (guid and date left to `fix_fmu`)."""
    root = ET.fromstring(xml)
    mv = root.find("ModelVariables")
    svs = mv.findall("ScalarVariable")
    names = [sv.get("name") for sv in svs]
    if names != [v.name for v in variables]:
        raise ValueError(f"modelDescription variables {names} differ from the variable table "
                         f"{[v.name for v in variables]}")
    index = {v.name: i + 1 for i, v in enumerate(variables)}   # FMI indices are 1-based
    for sv, v in zip(svs, variables):
        if not v.description:
            raise ValueError(f"variable {v.name} has no description")
        sv.set("description", v.description)
        typ = sv.find(v.type)
        if typ is None:
            raise ValueError(f"variable {v.name}: modelDescription type differs from table type {v.type}")
        if v.type == "Real":
            if not v.unit:
                raise ValueError(f"variable {v.name} has no unit")
            typ.set("unit", v.unit)
        if "start" in typ.attrib and v.start is not None:
            typ.set("start", _start_text(v))
        if v.causality == "output" and "initial" not in sv.attrib:
            sv.set("initial", "calculated")
        for dep in v.depends:
            if dep not in index or variables[index[dep] - 1].causality != "input":
                raise ValueError(f"output {v.name} depends on {dep!r}, which is not an input")

    children = {c.tag: c for c in root}
    children["UnitDefinitions"] = unit_definitions(v.unit for v in variables if v.type == "Real")
    if default_experiment is not None:
        start, stop, step = default_experiment
        children["DefaultExperiment"] = ET.Element(
            "DefaultExperiment", startTime=repr(float(start)), stopTime=repr(float(stop)),
            stepSize=repr(float(step)))
    structure = ET.Element("ModelStructure")
    outputs = [v for v in variables if v.causality == "output"]
    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for v in outputs:  # state outputs: dependencies="" (no direct dependency on an input)
            ET.SubElement(node, "Unknown", index=str(index[v.name]),
                          dependencies=" ".join(str(index[d]) for d in sorted(v.depends, key=index.get)))
    initial = [v for v in variables if v.causality in ("output", "calculatedParameter")]
    if initial:  # no dependencies attribute: may depend on every known (parameters, inputs)
        node = ET.SubElement(structure, "InitialUnknowns")
        for v in sorted(initial, key=lambda v: index[v.name]):
            ET.SubElement(node, "Unknown", index=str(index[v.name]))
    children["ModelStructure"] = structure
    unknown = set(children) - set(_ORDER)
    if unknown:
        raise ValueError(f"unexpected modelDescription elements {sorted(unknown)}")
    for c in list(root):
        root.remove(c)
    for tag in _ORDER:
        if tag in children:
            root.append(children[tag])
    return root


def _xml_bytes(root: ET.Element) -> bytes:
    for el in root.iter():   # drop pythonfmu's pretty-printing before indenting afresh
        if el.text is not None and not el.text.strip():
            el.text = None
        el.tail = None
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="UTF-8",
                                                                    xml_declaration=False) + b"\n"


def fix_fmu(fmu: Path, variables: Sequence[Variable],
            default_experiment: tuple[float, float, float] | None = (0.0, 1.0, 1e-3)) -> Path:
    """Rewrite the FMU in place: fixed modelDescription, content-derived guid, no build date,
    entries sorted with a fixed time stamp, so that the same sources give the same bytes."""
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as zf:
        files = {n: zf.read(n) for n in zf.namelist() if not n.endswith("/")}
    root = fix_model_description(files.pop("modelDescription.xml"), variables, default_experiment)
    root.attrib.pop("generationDateAndTime", None)
    root.set("guid", "")
    root.set("guid", content_guid(_xml_bytes(root), files))
    files["modelDescription.xml"] = _xml_bytes(root)
    return write_zip(fmu, files)


def content_guid(xml_without_guid: bytes, files: dict[str, bytes]) -> str:
    """A guid that is a hash of the modelDescription (guid empty) and every other file."""
    digest = hashlib.sha256(xml_without_guid)
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, digest.hexdigest())) + "}"


def write_zip(path: Path, files: dict[str, bytes]) -> Path:
    """Write an FMU (or any archive) deterministically: entries sorted, fixed time stamp,
    binaries executable; written to a temporary file first, then moved into place."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
            zf.writestr(info, files[name])
    tmp.replace(path)
    return path
