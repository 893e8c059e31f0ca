"""The FMI 3.0 ``modelDescription.xml`` and ``sources/buildDescription.xml``."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from .docs import fmi3_names
from .variables import model_identifier, variables3
from .xml_common import common_elements, description, identity, tree, value_attributes

__all__ = ["build_description3", "model_description3"]


def fmi3_text(text: str) -> str:
    """A description written for FMI 2.0 (the shared variable list) with FMI 3.0's function names."""
    out = fmi3_names(text)
    left = sorted(set(re.findall(r"\bfmi2\w+", out)))
    if left:  # a description names an FMI 2.0 function with no entry in docs.FMI3_NAMES yet
        raise ValueError(f"FMI 3.0 model description: no FMI 3.0 name for {', '.join(left)} in {text!r}")
    return out


def model_description3(layout: dict, token: str, scalar: bool = False) -> ET.ElementTree:
    """The FMI 3.0 model description, with instantiation token ``token`` (``scalar``: no array variables)."""
    ident = model_identifier(layout)
    v3 = variables3(layout, scalar)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": ident, "instantiationToken": token, "description": description(layout),
        **identity(layout),
    })
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": ident, "canHandleVariableCommunicationStepSize": "true", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "hasEventMode": "false", "providesIntermediateUpdate": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
    })
    common_elements(root, {v.base.unit for v in v3 if v.base is not None and v.base.unit} | {"s"}, fmi3_text)
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(v3):
        attrs = {"name": v.name, "valueReference": str(vr), "description": fmi3_text(v.description),
                 "causality": v.causality}
        if v.causality == "independent":
            attrs["variability"] = "continuous"
            attrs["unit"] = "s"
        else:
            b = v.base
            attrs["variability"] = b.variability
            if v.causality == "parameter":
                attrs["initial"] = "exact"
            elif v.causality == "output":
                attrs["initial"] = "calculated"
            attrs.update(value_attributes(b, v.count))
        el = ET.SubElement(mv, v.type, attrs)
        if v.count:
            ET.SubElement(el, "Dimension", {"start": str(v.count)})
    ms = ET.SubElement(root, "ModelStructure")
    for tag in ("Output", "InitialUnknown"):
        for vr, v in enumerate(v3):
            if v.causality == "output":
                ET.SubElement(ms, tag, {"valueReference": str(vr)})
    return tree(root)


def build_description3(layout: dict, source_files: list[str]) -> ET.ElementTree:
    """The FMI 3.0 build description: one C99 source-file set of ``source_files``."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    cfg = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": model_identifier(layout)})
    files = ET.SubElement(cfg, "SourceFileSet", {"language": "C99"})
    for name in source_files:
        ET.SubElement(files, "SourceFile", {"name": name})
    return tree(root)
