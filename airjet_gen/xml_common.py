"""Model-description elements that FMI 2.0 and FMI 3.0 write the same way."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from .variables import BASE_UNITS, DEFAULT_STOP_TIME, LOG_CATEGORIES, SAMPLE_PERIOD, UNITS, VERSION, Variable, fmt

__all__ = ["common_elements", "description", "identity", "tree", "value_attributes"]


def description(layout: dict) -> str:
    """The model's one-line description, the same in both model descriptions."""
    return (f"Distributed-air-jet MEMS micromanipulator, layout '{layout['name']}' "
            f"({len(layout['nozzles'])} nozzles, {len(layout['detectors'])} detectors). " + layout["description"])


def identity(layout: dict) -> dict:
    """Attributes of ``<fmiModelDescription>`` after the version and token, in both versions."""
    return {"author": "AirJet project", "version": VERSION,
            "generationTool": f"AirJet fmu_build/generate.py {VERSION}", "variableNamingConvention": "structured"}


def value_attributes(var: Variable, count: int = 0) -> dict:
    """unit, displayUnit, min, max and start of a variable (an array of ``count`` equal starts in FMI 3.0)."""
    t = {}
    if var.type == "Real" and var.unit:
        t["unit"] = var.unit
        if UNITS[var.unit][0]:
            t["displayUnit"] = UNITS[var.unit][0]
    if var.min is not None and var.type != "Boolean":
        t["min"] = fmt(var.min, var.type)
    if var.max is not None and var.type != "Boolean":
        t["max"] = fmt(var.max, var.type)
    if var.start is not None:
        one = fmt(var.start, var.type)
        t["start"] = " ".join([one] * count) if count else one
    return t


def common_elements(root: ET.Element, unit_names: set[str], describe=lambda text: text) -> None:
    """UnitDefinitions, LogCategories (each description passed through ``describe``) and DefaultExperiment."""
    units = ET.SubElement(root, "UnitDefinitions")
    for name in sorted(unit_names):
        u = ET.SubElement(units, "Unit", {"name": name})
        ET.SubElement(u, "BaseUnit", {k: str(e) for k, e in BASE_UNITS[name].items()})
        display, factor = UNITS[name]
        if display:
            ET.SubElement(u, "DisplayUnit", {"name": display, "factor": repr(factor)})
    cats = ET.SubElement(root, "LogCategories")
    for name, desc in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", {"name": name, "description": describe(desc)})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": repr(DEFAULT_STOP_TIME),
                                            "stepSize": repr(SAMPLE_PERIOD)})


def tree(root: ET.Element) -> ET.ElementTree:
    """The document of ``root``, indented by two spaces."""
    t = ET.ElementTree(root)
    ET.indent(t, space="  ")
    return t
