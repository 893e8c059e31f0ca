"""One layout's FMU folder (everything but the binaries), FMI 2.0 or FMI 3.0, from the emitters.

Also the facts about the hand-written C sources the folders ship: which files, and the
GUID that fingerprints them together with the layout and the variable table.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

from . import c_tables, docs, fmi2_xml, fmi3_xml
from .variables import VERSION, Variable, model_identifier, variables

__all__ = ["FMI3_SOURCES", "MODEL_CORE", "MODEL_HEADERS", "MODEL_SOURCES", "SRC", "fingerprint", "generate",
           "generate3"]

#: what only builds the plant: its C, its layouts, MODEL.md (the checkout's fmu_build/)
HERE = Path(__file__).resolve().parent.parent / "fmu_build"
SRC = HERE / "src"
#: the model core: the physics, no FMI (also built with test_api.c into the tests' library)
MODEL_CORE = ["model.c", "thrust.c", "failures.c", "dynamics.c"]
#: hand-written C of the FMI 2.0 FMU, in the order of <SourceFiles> (layout.c, generated, follows)
MODEL_SOURCES = [*MODEL_CORE, "registry.c", "instance.c", "fmi2_wrapper.c"]
MODEL_HEADERS = ["model.h", "instance.h", "registry.h"]
FMI2_HEADERS = ["fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"]
FMI3_HEADERS = ["fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"]
#: every C file of the FMI 3.0 FMU (hand-written and generated), in the order of buildDescription.xml
FMI3_SOURCES = [*MODEL_CORE, "layout.c", "variables3.c", "registry.c", "instance.c", "fmi3_wrapper.c", "fmi3_stubs.c"]
FMI3_GENERATED = ["layout.c", "variables3.c", "fmi3_stubs.c"]
FMI3_COPIED = [f for f in FMI3_SOURCES if f not in FMI3_GENERATED] + MODEL_HEADERS + ["fmi3_variables.h"]
#: FMI 3.0 functions that fmi3_wrapper.c implements; the others are generated stubs that log and fail
FMI3_IMPLEMENTED = {
    "fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateModelExchange", "fmi3InstantiateCoSimulation",
    "fmi3InstantiateScheduledExecution", "fmi3FreeInstance", "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset", "fmi3GetFloat64", "fmi3GetInt8", "fmi3GetInt32",
    "fmi3GetBoolean", "fmi3SetFloat64", "fmi3SetInt8", "fmi3SetInt32", "fmi3SetBoolean", "fmi3GetFMUState",
    "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState",
    "fmi3DeserializeFMUState", "fmi3DoStep",
}


def fingerprint(layout: dict, variable_list: list[Variable]) -> str:
    """A GUID that changes with the FMU's content and only with it."""
    h = hashlib.sha256()
    h.update(json.dumps(layout, sort_keys=True).encode())
    h.update(repr(variable_list).encode())
    h.update(VERSION.encode())
    for name in MODEL_SOURCES + MODEL_HEADERS:
        h.update((SRC / name).read_bytes())
    d = h.hexdigest()
    return "{" + f"{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}" + "}"


def token3(guid: str, scalar: bool = False) -> str:
    """The FMI 3.0 instantiation token: the FMI 2.0 GUID, the FMI 3.0 wrapper's source and the variant."""
    variant = "fmi3-scalar" if scalar else "fmi3"
    return "{" + hashlib.sha256((variant + guid + (SRC / "fmi3_wrapper.c").read_text()).encode()).hexdigest()[:32] + "}"


def _fresh(out_dir: Path) -> None:
    if out_dir.exists():
        shutil.rmtree(out_dir)
    for sub in ("sources", "resources", "documentation"):
        (out_dir / sub).mkdir(parents=True)


def _write_xml(tree, path: Path) -> None:
    tree.write(path, encoding="UTF-8", xml_declaration=True)


def _common_files(layout_path: Path, out_dir: Path, layout: dict, variable_list: list[Variable], guid: str,
                  fmi_version: str) -> None:
    """config.h, layout.c, resources and documentation: written alike for both versions."""
    (out_dir / "sources" / "config.h").write_text(c_tables.config_h(layout, variable_list, guid))
    (out_dir / "sources" / "layout.c").write_text(c_tables.layout_c(layout, variable_list))
    shutil.copyfile(layout_path, out_dir / "resources" / "layout.json")
    model_md = docs.model_md((HERE / "MODEL.md").read_text(encoding="utf-8"), fmi_version)
    (out_dir / "documentation" / "MODEL.md").write_text(model_md, encoding="utf-8")
    (out_dir / "documentation" / "index.html").write_text(docs.documentation_html(layout, guid, fmi_version))


def generate(layout_path: Path, out_dir: Path, fmi2_include: Path) -> str:
    """Write the FMI 2.0 FMU folder (everything but the binary) for one layout; return its model identifier."""
    layout = json.loads(layout_path.read_text())
    variable_list = variables(layout)
    guid = fingerprint(layout, variable_list)
    _fresh(out_dir)
    _write_xml(fmi2_xml.model_description(layout, variable_list, guid, MODEL_SOURCES + ["layout.c"]),
               out_dir / "modelDescription.xml")
    _common_files(layout_path, out_dir, layout, variable_list, guid, "2.0")
    for name in MODEL_SOURCES + MODEL_HEADERS:
        shutil.copyfile(SRC / name, out_dir / "sources" / name)
    for name in FMI2_HEADERS:
        shutil.copyfile(fmi2_include / name, out_dir / "sources" / name)
    return model_identifier(layout)


def generate3(layout_path: Path, out_dir: Path, include: Path, scalar: bool = False) -> str:
    """The FMI 3.0 FMU folder of one layout (everything but the binaries); returns the model identifier.

    ``scalar``: valves and detectors as scalars (``valve_1`` ...) for importers without arrays."""
    layout = json.loads(layout_path.read_text())
    variable_list = variables(layout)
    token = token3(fingerprint(layout, variable_list), scalar)
    _fresh(out_dir)
    _write_xml(fmi3_xml.model_description3(layout, token, scalar), out_dir / "modelDescription.xml")
    _write_xml(fmi3_xml.build_description3(layout, FMI3_SOURCES), out_dir / "sources" / "buildDescription.xml")
    _common_files(layout_path, out_dir, layout, variable_list, token, "3.0")
    (out_dir / "sources" / "variables3.c").write_text(c_tables.variables3_c(layout, scalar))
    (out_dir / "sources" / "fmi3_stubs.c").write_text(
        c_tables.fmi3_stubs_c(include / "fmi3FunctionTypes.h", FMI3_IMPLEMENTED))
    for name in FMI3_COPIED:
        shutil.copyfile(SRC / name, out_dir / "sources" / name)
    for name in FMI3_HEADERS:
        shutil.copyfile(include / name, out_dir / "sources" / name)
    return model_identifier(layout)
