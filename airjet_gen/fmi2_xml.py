"""The FMI 2.0 ``modelDescription.xml``."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from .variables import Variable, model_identifier
from .xml_common import common_elements, description, identity, tree, value_attributes

__all__ = ["model_description"]


def model_description(layout: dict, variable_list: list[Variable], guid: str,
                      source_files: list[str]) -> ET.ElementTree:
    """The FMI 2.0 model description; ``source_files`` are the C files of ``<SourceFiles>``."""
    ident = model_identifier(layout)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": ident, "guid": guid, "description": description(layout),
        **identity(layout), "numberOfEventIndicators": "0",
    })
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": ident,
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    files = ET.SubElement(cs, "SourceFiles")
    for name in source_files:
        ET.SubElement(files, "File", {"name": name})
    common_elements(root, {v.unit for v in variable_list if v.unit})
    mv = ET.SubElement(root, "ModelVariables")
    for vr, var in enumerate(variable_list):
        attrs = {"name": var.name, "valueReference": str(vr), "description": var.description,
                 "causality": var.causality, "variability": var.variability}
        if var.causality == "parameter":
            attrs["initial"] = "exact"
        elif var.causality == "output":
            attrs["initial"] = "calculated"
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        ET.SubElement(sv, var.type, value_attributes(var))
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    init = ET.SubElement(ms, "InitialUnknowns")
    for index, var in enumerate(variable_list, start=1):
        if var.causality == "output":
            ET.SubElement(outs, "Unknown", {"index": str(index)})
            ET.SubElement(init, "Unknown", {"index": str(index)})
    return tree(root)
