"""Generate, from one layout file, everything that must agree with it.

For a layout (``layouts/<name>.json``) this writes into an FMU folder:

* ``modelDescription.xml`` with every variable, unit and value reference;
* ``sources/config.h`` and ``sources/layout.c``: the same variables as a C table
  (storage, default, bounds) and the nozzle and detector tables;
* ``resources/layout.json``: the layout itself, so a user holding only the FMU
  has it;
* ``documentation/``: the variable table and the model's readings.

The variable list below is the single source of the FMU's interface: the XML
and the C table are both written from it, so they cannot drift.  Only the
standard library is used, so a partner can run it anywhere.
"""

from __future__ import annotations

import hashlib
import html
import json
import math
import re
import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE / "src"
VERSION = "0.1.0"
MODEL_SOURCES = ["model.c", "thrust.c", "failures.c", "dynamics.c", "fmi2_wrapper.c"]
MODEL_HEADERS = ["model.h"]
FMI2_HEADERS = ["fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"]
LOG_CATEGORIES = [
    ("logEvents", "Instantiation and initialization"),
    ("logStatusWarning", "Warnings"),
    ("logStatusError", "Errors: bad arguments, bad values, calls in the wrong state, integrator failures"),
    ("logIntegrator", "Accepted and rejected integrator steps of each fmi2DoStep"),
    ("logAll", "Everything"),
]
#: name -> (display unit, factor): value_display = factor * value (SI)
UNITS = {
    "m": ("mm", 1e3),
    "m/s": ("mm/s", 1e3),
    "m2": ("mm2", 1e6),
    "rad": ("deg", 180.0 / math.pi),
    "rad/s": ("deg/s", 180.0 / math.pi),
    "kg": ("g", 1e3),
    "kg.m2": ("g.mm2", 1e9),
    "kg/m3": (None, None),
    "Pa.s": (None, None),
    "N": ("uN", 1e6),
    "N.m": ("uN.mm", 1e9),
    "s": (None, None),
}
#: SI base-unit exponents of each unit (for <BaseUnit>)
BASE_UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m2": {"m": 2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "kg/m3": {"kg": 1, "m": -3},
    "Pa.s": {"kg": 1, "m": -1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "s": {"s": 1},
}
TYPE_C = {"Real": "AIRJET_REAL", "Integer": "AIRJET_INTEGER", "Boolean": "AIRJET_BOOLEAN"}
CAUSALITY_C = {"parameter": "AIRJET_PARAMETER", "input": "AIRJET_INPUT", "output": "AIRJET_OUTPUT"}


@dataclass(frozen=True)
class Variable:
    """One scalar variable of the FMU, as the XML and the C table both see it."""

    name: str
    type: str  # Real, Integer, Boolean
    causality: str  # parameter, input, output
    description: str
    field: str  # C member designator inside ModelData
    start: float | None = None
    unit: str | None = None
    min: float | None = None
    max: float | None = None
    positive: bool = False  # strictly > 0 (checked in C; XML has no strict bound)

    @property
    def variability(self) -> str:
        if self.causality == "parameter":
            return "fixed"
        if self.type == "Real":
            return "continuous"
        return "discrete"


def _mm(value_m: float) -> str:
    return f"{value_m * 1e3:g}"


def variables(layout: dict) -> list[Variable]:
    """The FMU's variables in value-reference order (vr = position in the list)."""
    area = layout["area"]
    x_mid = 0.5 * (area["x_min"] + area["x_max"]) * 1e-3
    y_mid = 0.5 * (area["y_min"] + area["y_max"]) * 1e-3
    P = "parameter"
    v = [
        Variable("m", "Real", P, "Object's mass m (appendix A: 6.6e-3 g)", "m", 6.6e-6, "kg", positive=True),
        Variable("J", "Real", P, "Object's moment of inertia J about z (appendix A: 0.05 g.mm2)", "J", 5e-11, "kg.m2", positive=True),
        Variable("Cx", "Real", P, "Drag coefficient C_x of eq. (1)", "Cx", 1.11, None, min=0.0),
        Variable("rho", "Real", P, "Air density rho of eq. (1)", "rho", 1.3, "kg/m3", min=0.0),
        Variable("eta", "Real", P, "Air viscosity eta of eq. (6)", "eta", 1.81e-5, "Pa.s", min=0.0),
        Variable("K", "Real", P, "Geometric viscosity coefficient K of eq. (6), read as a length (appendix A: 2.75, unit not given; read as mm)", "K", 2.75e-3, "m", min=0.0),
        Variable("l", "Real", P, "Object's thickness l (height of each face)", "l", 0.25e-3, "m", positive=True),
        Variable("R", "Real", P, "Object's circumradius (the cylinder of 2 mm diameter)", "R", 1e-3, "m", positive=True),
        Variable("N", "Integer", P, "Number of faces of the polygon that models the object", "N", 21, None, min=3, max=64),
        Variable("v_jet", "Real", P, "Eq. (3): speed of the main jet at the nozzle (5500 mm/s)", "v_jet", 5.5, "m/s", min=0.0),
        Variable("c_jet", "Real", P, "Eq. (3): the main jet decays as exp(-d^2/c_jet) (3.38 mm2)", "c_jet", 3.38e-6, "m2", positive=True),
        Variable("v_counter", "Real", P, "Eq. (3): speed of the counter-jet at the nozzle (1000 mm/s)", "v_counter", 1.0, "m/s", min=0.0),
        Variable("c_counter", "Real", P, "Eq. (3): the counter-jet decays as exp(-d^2/c_counter) (0.08 mm2)", "c_counter", 0.08e-6, "m2", positive=True),
        Variable("reach", "Real", P, "Faces farther than this from a nozzle along its jet get no thrust from it", "reach", 5e-3, "m", min=0.0),
        Variable("nozzle_opening", "Real", P, "Lateral span of a nozzle's opening (the wet area's width)", "nozzle_opening", 1e-3, "m", positive=True),
        Variable("failure_probability", "Real", P, "Probability that an elementary force f_{i,n} is zeroed (actuator failure)", "failure_probability", 0.05, None, min=0.0, max=1.0),
        Variable("failure_period", "Real", P, "Failures are redrawn on a fixed time grid of this period", "failure_period", 0.01, "s", positive=True),
        Variable("seed", "Integer", P, "Seed of the failure draws and of the nozzle gains", "seed", 0, None),
        Variable("gain_dispersion", "Real", P, "Standard deviation of each nozzle's relative jet-speed gain (0: identical nozzles)", "gain_dispersion", 0.0, None, min=0.0, max=1.0),
        Variable("x0", "Real", P, "Initial x of the object's centre G", "x0", x_mid, "m"),
        Variable("y0", "Real", P, "Initial y of the object's centre G", "y0", y_mid, "m"),
        Variable("theta0", "Real", P, "Initial orientation of the object", "theta0", 0.0, "rad"),
        Variable("vx0", "Real", P, "Initial x-speed of the object (ignored when lock_x)", "vx0", 0.0, "m/s"),
        Variable("vy0", "Real", P, "Initial y-speed of the object (ignored when lock_y)", "vy0", 0.0, "m/s"),
        Variable("omega0", "Real", P, "Initial angular speed of the object (ignored when lock_theta)", "omega0", 0.0, "rad/s"),
        Variable("lock_x", "Boolean", P, "Lock the x degree of freedom (x stays x0, vx = 0)", "lock_x", 0),
        Variable("lock_y", "Boolean", P, "Lock the y degree of freedom (y stays y0, vy = 0)", "lock_y", 0),
        Variable("lock_theta", "Boolean", P, "Lock the rotation (theta stays theta0, omega = 0)", "lock_theta", 0),
        Variable("rtol", "Real", P, "Relative tolerance of the integrator (fmi2SetupExperiment's tolerance overrides it)", "rtol", 1e-3, None, min=1e-14, max=0.5),
        Variable("atol", "Real", P, "Absolute tolerance of the integrator, on every state in SI units", "atol", 1e-6, None, min=1e-16, max=1.0),
        Variable("max_steps", "Integer", P, "Most integrator steps one fmi2DoStep may take before it fails", "max_steps", 100000, None, min=1, max=100000000),
    ]
    for i, nz in enumerate(layout["nozzles"]):
        axis = nz["axis"]
        v.append(Variable(
            f"valve[{i + 1}]", "Integer", "input",
            f"Valve a of nozzle {i + 1} at (x, y) = ({nz['x']:g}, {nz['y']:g}) mm, jet axis {axis}: "
            f"+1 blows towards +{axis}, -1 towards -{axis}, 0 closed",
            f"valve[{i}]", 0, None, min=-1, max=1))
    v += [
        Variable("disturbance_fx", "Real", "input", "External disturbance force along x (perturbations)", "disturbance_fx", 0.0, "N"),
        Variable("disturbance_fy", "Real", "input", "External disturbance force along y (perturbations)", "disturbance_fy", 0.0, "N"),
        Variable("x", "Real", "output", "x of the object's centre G", "s[0]", unit="m"),
        Variable("y", "Real", "output", "y of the object's centre G", "s[1]", unit="m"),
        Variable("theta", "Real", "output", "Orientation of the object", "s[2]", unit="rad"),
        Variable("vx", "Real", "output", "x-speed of the object", "s[3]", unit="m/s"),
        Variable("vy", "Real", "output", "y-speed of the object", "s[4]", unit="m/s"),
        Variable("omega", "Real", "output", "Angular speed of the object", "s[5]", unit="rad/s"),
    ]
    for j, det in enumerate(layout["detectors"]):
        v.append(Variable(
            f"sensor[{j + 1}]", "Boolean", "output",
            f"Detector {j + 1} at (x, y) = ({det['x']:g}, {det['y']:g}) mm: true when the object covers it",
            f"sensor[{j}]"))
    v += [
        Variable("F_Tx", "Real", "output", "Thrust force F_T of eq. (4) along x, at the current state and valves (diagnostics)", "F_Tx", unit="N"),
        Variable("F_Ty", "Real", "output", "Thrust force F_T of eq. (4) along y, at the current state and valves (diagnostics)", "F_Ty", unit="N"),
        Variable("M_T", "Real", "output", "Thrust torque M_FT of eq. (5) about z, at the current state and valves (diagnostics)", "M_T", unit="N.m"),
    ]
    return v


def model_identifier(layout: dict) -> str:
    return "AirJet" + layout["name"].capitalize()


def _c_double(value: float | None, default: str) -> str:
    if value is None:
        return default
    return repr(float(value))


def _fingerprint(layout: dict, variable_list: list[Variable]) -> str:
    """A GUID that changes with the FMU's content and only with it."""
    h = hashlib.sha256()
    h.update(json.dumps(layout, sort_keys=True).encode())
    h.update(repr(variable_list).encode())
    h.update(VERSION.encode())
    for name in MODEL_SOURCES + MODEL_HEADERS:
        h.update((SRC / name).read_bytes())
    d = h.hexdigest()
    return "{" + f"{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}" + "}"


def config_h(layout: dict, variable_list: list[Variable], guid: str) -> str:
    return f"""/* Generated by fmu_build/generate.py from layouts/{layout['name']}.json: do not edit. */
#ifndef AIRJET_CONFIG_H
#define AIRJET_CONFIG_H

#define AIRJET_MODEL_IDENTIFIER "{model_identifier(layout)}"
#define AIRJET_GUID "{guid}"
#define AIRJET_N_NOZZLES {len(layout['nozzles'])}
#define AIRJET_N_DETECTORS {len(layout['detectors'])}
#define AIRJET_N_VARIABLES {len(variable_list)}

#endif
"""


def layout_c(layout: dict, variable_list: list[Variable]) -> str:
    lines = [
        f"/* Generated by fmu_build/generate.py from layouts/{layout['name']}.json: do not edit. */",
        "#include <math.h>",
        "#include <stddef.h>",
        "",
        '#include "model.h"',
        "",
        "/* nozzle centres (m) and jet axes (0: x, 1: y) */",
        "const Nozzle AIRJET_NOZZLES[AIRJET_N_NOZZLES] = {",
    ]
    for nz in layout["nozzles"]:
        lines.append(f"    {{{nz['x'] * 1e-3!r}, {nz['y'] * 1e-3!r}, {0 if nz['axis'] == 'x' else 1}}},")
    lines += ["};", "", "/* detector positions (m) */", "const Detector AIRJET_DETECTORS[AIRJET_N_DETECTORS] = {"]
    for det in layout["detectors"]:
        lines.append(f"    {{{det['x'] * 1e-3!r}, {det['y'] * 1e-3!r}}},")
    lines += ["};", "", "/* value reference = index: name, type, causality, storage, start, min, max, > 0 */",
              "const VariableInfo AIRJET_VARIABLES[AIRJET_N_VARIABLES] = {"]
    for var in variable_list:
        lo, hi = var.min, var.max
        if var.type == "Integer":
            lo = -2147483648 if lo is None else lo
            hi = 2147483647 if hi is None else hi
        lines.append(
            f'    {{"{var.name}", {TYPE_C[var.type]}, {CAUSALITY_C[var.causality]}, '
            f"offsetof(ModelData, {var.field}), {_c_double(var.start, '0.0')}, "
            f"{_c_double(lo, '-INFINITY')}, {_c_double(hi, 'INFINITY')}, {int(var.positive)}}},")
    lines += ["};", ""]
    return "\n".join(lines)


def _fmt(value: float, type_: str) -> str:
    if type_ == "Boolean":
        return "true" if value else "false"
    if type_ == "Integer":
        return str(int(value))
    return repr(float(value))


def _value_attributes(var: Variable, count: int = 0) -> dict:
    """unit, displayUnit, min, max and start of a variable (an array of ``count`` equal starts in FMI 3.0)."""
    t = {}
    if var.type == "Real" and var.unit:
        t["unit"] = var.unit
        if UNITS[var.unit][0]:
            t["displayUnit"] = UNITS[var.unit][0]
    if var.min is not None and var.type != "Boolean":
        t["min"] = _fmt(var.min, var.type)
    if var.max is not None and var.type != "Boolean":
        t["max"] = _fmt(var.max, var.type)
    if var.start is not None:
        one = _fmt(var.start, var.type)
        t["start"] = " ".join([one] * count) if count else one
    return t


def _common_elements(root: ET.Element, unit_names: set[str]) -> None:
    """UnitDefinitions, LogCategories and DefaultExperiment: the same in FMI 2.0 and 3.0."""
    units = ET.SubElement(root, "UnitDefinitions")
    for name in sorted(unit_names):
        u = ET.SubElement(units, "Unit", {"name": name})
        ET.SubElement(u, "BaseUnit", {k: str(e) for k, e in BASE_UNITS[name].items()})
        display, factor = UNITS[name]
        if display:
            ET.SubElement(u, "DisplayUnit", {"name": display, "factor": repr(factor)})
    cats = ET.SubElement(root, "LogCategories")
    for name, desc in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", {"name": name, "description": desc})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": "1.0", "stepSize": "0.01"})


def model_description(layout: dict, variable_list: list[Variable], guid: str) -> ET.ElementTree:
    ident = model_identifier(layout)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": ident,
        "guid": guid,
        "description": f"Distributed-air-jet MEMS micromanipulator, layout '{layout['name']}' "
                       f"({len(layout['nozzles'])} nozzles, {len(layout['detectors'])} detectors). "
                       + layout["description"],
        "author": "AirJet project",
        "version": VERSION,
        "generationTool": f"AirJet fmu_build/generate.py {VERSION}",
        "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0",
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
    for name in MODEL_SOURCES + ["layout.c"]:
        ET.SubElement(files, "File", {"name": name})
    _common_elements(root, {v.unit for v in variable_list if v.unit})
    mv = ET.SubElement(root, "ModelVariables")
    for vr, var in enumerate(variable_list):
        attrs = {"name": var.name, "valueReference": str(vr), "description": var.description,
                 "causality": var.causality, "variability": var.variability}
        if var.causality == "parameter":
            attrs["initial"] = "exact"
        elif var.causality == "output":
            attrs["initial"] = "calculated"
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        ET.SubElement(sv, var.type, _value_attributes(var))
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    init = ET.SubElement(ms, "InitialUnknowns")
    for index, var in enumerate(variable_list, start=1):
        if var.causality == "output":
            ET.SubElement(outs, "Unknown", {"index": str(index)})
            ET.SubElement(init, "Unknown", {"index": str(index)})
    tree = ET.ElementTree(root)
    ET.indent(tree, space="  ")
    return tree


def layout_svg(layout: dict, scale: float = 30.0) -> str:
    """The layout as an SVG picture: nozzles with their jet axes, detectors, the area (mm)."""
    a = layout["area"]
    w, h = (a["x_max"] - a["x_min"]) * scale, (a["y_max"] - a["y_min"]) * scale
    pad = 20

    def px(x, y):  # y north is up
        return pad + (x - a["x_min"]) * scale, pad + h - (y - a["y_min"]) * scale

    items = [f'<rect x="{pad}" y="{pad}" width="{w:.1f}" height="{h:.1f}" fill="none" stroke="#444"/>']
    for j, d in enumerate(layout["detectors"]):
        cx, cy = px(d["x"], d["y"])
        items.append(f'<circle cx="{cx:.1f}" cy="{cy:.1f}" r="2.5" fill="#2a7"><title>sensor[{j + 1}]</title></circle>')
    half = 0.35 * layout.get("pitch", 1.0) * scale
    for i, n in enumerate(layout["nozzles"]):
        cx, cy = px(n["x"], n["y"])
        dx, dy = (half, 0) if n["axis"] == "x" else (0, half)
        items.append(f'<line x1="{cx - dx:.1f}" y1="{cy - dy:.1f}" x2="{cx + dx:.1f}" y2="{cy + dy:.1f}" '
                     f'stroke="#c33" stroke-width="2"><title>valve[{i + 1}], axis {n["axis"]}</title></line>')
        items.append(f'<rect x="{cx - 4:.1f}" y="{cy - 4:.1f}" width="8" height="8" fill="none" stroke="#333"/>')
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{w + 2 * pad:.0f}" height="{h + 2 * pad:.0f}">'
            + "".join(items) + "</svg>")


def documentation_html(layout: dict, variable_list: list[Variable], guid: str) -> str:
    rows = []
    for vr, v in enumerate(variable_list):
        start = "" if v.start is None else _fmt(v.start, v.type)
        rows.append(
            f"<tr><td>{html.escape(v.name)}</td><td>{vr}</td><td>{v.type}</td><td>{v.causality}</td>"
            f"<td>{start}</td><td>{v.unit or ''}</td><td>{html.escape(v.description)}</td></tr>")
    ident = model_identifier(layout)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{ident}</title></head>
<body>
<h1>{ident}</h1>
<p>{html.escape(layout['description'])}</p>
<p>FMI 2.0 co-simulation, GUID {guid}, version {VERSION}. Default experiment: 0 to 1 s, step 0.01 s.
The equations and the readings this implementation takes are in <a href="MODEL.md">MODEL.md</a>;
the layout (nozzles, jet axes, detectors and each nozzle's five-detector view) is in
<code>resources/layout.json</code>.</p>
<h2>Layout</h2>
<p>Squares: nozzles (1 mm openings); red bars: their jet axes (valve +1 blows towards +x or +y, east or
north); green dots: detectors (true when the object covers them). Origin at the south-west corner, x east,
y north; hover for the variable names.</p>
{layout_svg(layout)}
<h2>Equations</h2>
<p>Thrust of each open nozzle on each wet face, eq. (1): f = 1/2 rho C<sub>x</sub> s v<sup>2</sup> u, with
the relative speed of eq. (2) and the jet profile of eq. (3) (main jet 5500 exp(-d<sup>2</sup>/3.38) mm/s ahead
of the nozzle, counter-jet -1000 exp(-d<sup>2</sup>/0.08) mm/s behind it), summed into the force and torque of
eqs. (4)-(5); motion by eq. (7) with the viscous force -K eta v of eq. (6); elementary forces fail with
probability failure_probability, redrawn every failure_period. Every reading is in
<a href="MODEL.md">MODEL.md</a>.</p>
<h2>Variables</h2>
<table border="1" cellspacing="0" cellpadding="3">
<tr><th>name</th><th>value reference</th><th>type</th><th>causality</th><th>start</th><th>unit</th><th>description</th></tr>
{chr(10).join(rows)}
</table>
</body></html>
"""


def generate(layout_path: Path, out_dir: Path, fmi2_include: Path) -> str:
    """Write the FMU folder (everything but the binary) for one layout; return its model identifier."""
    layout = json.loads(layout_path.read_text())
    variable_list = variables(layout)
    guid = _fingerprint(layout, variable_list)
    if out_dir.exists():
        shutil.rmtree(out_dir)
    for sub in ("sources", "resources", "documentation"):
        (out_dir / sub).mkdir(parents=True)
    model_description(layout, variable_list, guid).write(
        out_dir / "modelDescription.xml", encoding="UTF-8", xml_declaration=True)
    (out_dir / "sources" / "config.h").write_text(config_h(layout, variable_list, guid))
    (out_dir / "sources" / "layout.c").write_text(layout_c(layout, variable_list))
    for name in MODEL_SOURCES + MODEL_HEADERS:
        shutil.copyfile(SRC / name, out_dir / "sources" / name)
    for name in FMI2_HEADERS:
        shutil.copyfile(fmi2_include / name, out_dir / "sources" / name)
    shutil.copyfile(layout_path, out_dir / "resources" / "layout.json")
    shutil.copyfile(HERE / "MODEL.md", out_dir / "documentation" / "MODEL.md")
    (out_dir / "documentation" / "index.html").write_text(documentation_html(layout, variable_list, guid))
    return model_identifier(layout)


# --- Modelica ------------------------------------------------------------------

def _mo_array(values, fmt) -> str:
    items = [fmt(v) for v in values]
    lines = [", ".join(items[k:k + 8]) for k in range(0, len(items), 8)]
    return "{" + ",\n      ".join(lines) + "}"


def modelica_files(layout: dict) -> dict[str, str]:
    """The Modelica files generated from one layout, by path relative to ``modelica/AirJet``."""
    name = layout["name"].capitalize()
    src = f"fmu_build/layouts/{layout['name']}.json"
    nz = layout["nozzles"]
    m = len(nz)
    area = layout["area"]
    x_mid = 0.5 * (area["x_min"] + area["x_max"]) * 1e-3
    y_mid = 0.5 * (area["y_min"] + area["y_max"]) * 1e-3
    desc = layout["description"].replace('"', "'")
    layout_mo = f"""within AirJet.Layouts;
package {name} "Layout '{layout['name']}': {m} nozzles (generated from {src}: do not edit)"
  constant Integer M = {m} "Number of nozzles";
  constant Real x[M](each final unit="m") = {_mo_array([n['x'] * 1e-3 for n in nz], repr)} "x of the nozzle centres";
  constant Real y[M](each final unit="m") = {_mo_array([n['y'] * 1e-3 for n in nz], repr)} "y of the nozzle centres";
  constant Integer axis[M] = {_mo_array([0 if n['axis'] == 'x' else 1 for n in nz], str)} "Jet axis of each nozzle: 0 x, 1 y";
  constant Real x_min(final unit="m") = {area['x_min'] * 1e-3!r} "West border of the active surface";
  constant Real x_max(final unit="m") = {area['x_max'] * 1e-3!r} "East border of the active surface";
  constant Real y_min(final unit="m") = {area['y_min'] * 1e-3!r} "South border of the active surface";
  constant Real y_max(final unit="m") = {area['y_max'] * 1e-3!r} "North border of the active surface";
  annotation(Documentation(info="<html>
<p>{html.escape(desc)}</p>
<p>Generated by <code>fmu_build/generate.py</code> from <code>{src}</code>, the same file the
FMU {model_identifier(layout)} is built from. Nozzle i here is the FMU's <code>valve[i]</code>.</p>
</html>"));
end {name};
"""
    top_mo = f"""within AirJet;
model {name} "Causal plant on the '{layout['name']}' layout: {m} valve inputs, state outputs (generated from {src}: do not edit)"
  extends Interfaces.PartialPlant(
    final M={m},
    final nozzle_x=Layouts.{name}.x,
    final nozzle_y=Layouts.{name}.y,
    final nozzle_axis=Layouts.{name}.axis,
    x0={x_mid!r},
    y0={y_mid!r});
  annotation(Documentation(info="<html>
<p>The plant on the nozzles of <a href=\\"modelica://AirJet.Layouts.{name}\\">Layouts.{name}</a>,
with the same interface as the FMU {model_identifier(layout)}: inputs <code>valve[1..{m}]</code>
and the disturbance force, outputs x, y, theta, vx, vy, omega and the thrust. A causal
wrapper in the manner of the Modelica Standard Library's <code>DirectMass</code> examples,
so that a Modelica tool can export it as an FMU.</p>
</html>"));
end {name};
"""
    return {f"Layouts/{name}.mo": layout_mo, f"{name}.mo": top_mo}


def write_modelica(root: Path) -> list[Path]:
    """Write the generated Modelica files of every layout under ``root`` (modelica/AirJet)."""
    written = []
    names = []
    for layout_path in sorted((HERE / "layouts").glob("*.json")):
        layout = json.loads(layout_path.read_text())
        names.append(layout["name"].capitalize())
        for rel, text in modelica_files(layout).items():
            path = root / rel
            path.write_text(text)
            written.append(path)
    order = root / "Layouts" / "package.order"
    order.write_text("".join(f"{n}\n" for n in names))
    written.append(order)
    return written


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="Generate the Modelica layout files from fmu_build/layouts/.")
    parser.add_argument("--modelica", type=Path, default=HERE.parent / "modelica" / "AirJet",
                        help="the AirJet Modelica package folder (default: modelica/AirJet)")
    for path in write_modelica(parser.parse_args().modelica):
        print(f"wrote {path}")


# --- FMI 3.0 -------------------------------------------------------------------------

FMI3_HEADERS = ["fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"]
#: FMI 3.0 functions that fmi3_wrapper.c implements; the others are generated stubs that log and fail
FMI3_IMPLEMENTED = {
    "fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateModelExchange", "fmi3InstantiateCoSimulation",
    "fmi3InstantiateScheduledExecution", "fmi3FreeInstance", "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset", "fmi3GetFloat64", "fmi3GetInt8", "fmi3GetInt32",
    "fmi3GetBoolean", "fmi3SetFloat64", "fmi3SetInt8", "fmi3SetInt32", "fmi3SetBoolean", "fmi3GetFMUState",
    "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState",
    "fmi3DeserializeFMUState", "fmi3DoStep",
}
_TYPE3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
_TYPE3_C = {"Float64": "AIRJET3_FLOAT64", "Int32": "AIRJET3_INT32", "Int8": "AIRJET3_INT8", "Boolean": "AIRJET3_BOOLEAN"}


@dataclass(frozen=True)
class Variable3:
    """One FMI 3.0 variable: a scalar, or an array over consecutive FMI 2.0 scalars."""

    name: str
    type: str
    causality: str
    description: str
    first: int  # FMI 2.0 value reference of the (first) element; -1 for time
    count: int  # 0: scalar
    base: Variable | None


def variables3(layout: dict) -> list[Variable3]:
    """FMI 3.0 variables in value-reference order: time, the scalars, ``valve`` (Int8[M]), ``sensor`` (Boolean[D])."""
    v2 = variables(layout)
    out = [Variable3("time", "Float64", "independent", "Simulation time", -1, 0, None)]
    seen_arrays = set()
    for vr, v in enumerate(v2):
        if "[" in v.name:
            name = v.name.split("[")[0]
            if name in seen_arrays:
                continue
            seen_arrays.add(name)
            n = sum(1 for w in v2 if w.name.startswith(name + "["))
            typ = "Int8" if name == "valve" else "Boolean"
            desc = ("Valve a of each nozzle (layout order; resources/layout.json gives positions and jet axes): "
                    "+1 blows towards +axis, -1 towards -axis, 0 closed") if name == "valve" else \
                   "Detector readings (layout order): true when the object covers the detector"
            out.append(Variable3(name, typ, v.causality, desc, vr, n, v))
        else:
            out.append(Variable3(v.name, _TYPE3[v.type], v.causality, v.description, vr, 0, v))
    return out


def model_description3(layout: dict, guid: str) -> ET.ElementTree:
    ident = model_identifier(layout)
    v3 = variables3(layout)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": ident, "instantiationToken": guid,
        "description": f"Distributed-air-jet MEMS micromanipulator, layout '{layout['name']}' "
                       f"({len(layout['nozzles'])} nozzles, {len(layout['detectors'])} detectors). " + layout["description"],
        "author": "AirJet project", "version": VERSION, "generationTool": f"AirJet fmu_build/generate.py {VERSION}",
        "variableNamingConvention": "structured",
    })
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": ident, "canHandleVariableCommunicationStepSize": "true", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "hasEventMode": "false", "providesIntermediateUpdate": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
    })
    _common_elements(root, {v.base.unit for v in v3 if v.base is not None and v.base.unit} | {"s"})
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(v3):
        attrs = {"name": v.name, "valueReference": str(vr), "description": v.description, "causality": v.causality}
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
            attrs.update(_value_attributes(b, v.count))
        el = ET.SubElement(mv, v.type, attrs)
        if v.count:
            ET.SubElement(el, "Dimension", {"start": str(v.count)})
    ms = ET.SubElement(root, "ModelStructure")
    for tag in ("Output", "InitialUnknown"):
        for vr, v in enumerate(v3):
            if v.causality == "output":
                ET.SubElement(ms, tag, {"valueReference": str(vr)})
    tree = ET.ElementTree(root)
    ET.indent(tree, space="  ")
    return tree


def build_description3(layout: dict) -> ET.ElementTree:
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    cfg = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": model_identifier(layout)})
    files = ET.SubElement(cfg, "SourceFileSet", {"language": "C99"})
    for name in FMI3_SOURCES:
        ET.SubElement(files, "SourceFile", {"name": name})
    tree = ET.ElementTree(root)
    ET.indent(tree, space="  ")
    return tree


FMI3_SOURCES = ["model.c", "thrust.c", "failures.c", "dynamics.c", "layout.c", "variables3.c", "fmi3_wrapper.c",
                "fmi3_stubs.c"]


def variables3_c(layout: dict) -> str:
    v3 = variables3(layout)
    lines = [f"/* Generated by fmu_build/generate.py from layouts/{layout['name']}.json: do not edit. */",
             '#include "fmi3_variables.h"', "",
             "/* FMI 3.0 value reference = index: name, type, causality, first FMI 2.0 scalar, array length (0: scalar) */",
             f"const Variable3Info AIRJET_VARIABLES3[{len(v3)}] = {{"]
    caus = {"independent": "AIRJET_INDEPENDENT", **CAUSALITY_C}
    for v in v3:
        lines.append(f'    {{"{v.name}", {_TYPE3_C[v.type]}, {caus[v.causality]}, {v.first}, {v.count}}},')
    lines += ["};", f"const unsigned AIRJET_N_VARIABLES3 = {len(v3)};", ""]
    return "\n".join(lines)


def fmi3_stubs_c(header: Path) -> str:
    """Definitions of the FMI 3.0 functions the wrapper does not implement: each logs and returns an error."""
    text = re.sub(r"/\*.*?\*/", "", header.read_text(), flags=re.S)
    lines = ["/* Generated by fmu_build/generate.py from fmi3FunctionTypes.h: do not edit.",
             " * The FMI 3.0 functions this co-simulation FMU does not support: each logs why and fails. */",
             '#include "fmi3Functions.h"', "",
             "fmi3Status airjet3_unsupported(fmi3Instance instance, const char *function);", ""]
    for ret, name, params in re.findall(r"typedef\s+([\w*\s]+?)\s*\b(fmi3\w+)TYPE\s*\(([^;]*?)\)\s*;", text):
        if name in FMI3_IMPLEMENTED or ret.strip() != "fmi3Status":
            continue
        names = [re.sub(r"\[\s*\]", "", p).replace("*", " ").split()[-1] for p in params.split(",") if p.strip()]
        body = " ".join(f"(void){n};" for n in names[1:])
        lines.append(f"fmi3Status {name}({' '.join(params.split())}) {{\n    {body}\n"
                     f'    return airjet3_unsupported({names[0]}, "{name}");\n}}\n')
    return "\n".join(lines)


def generate3(layout_path: Path, out_dir: Path, include: Path) -> str:
    """The FMI 3.0 FMU folder of one layout (everything but the binaries); returns the model identifier."""
    layout = json.loads(layout_path.read_text())
    guid = _fingerprint(layout, variables(layout))
    guid3 = "{" + hashlib.sha256(("fmi3" + guid + (SRC / "fmi3_wrapper.c").read_text()).encode()).hexdigest()[:32] + "}"
    if out_dir.exists():
        shutil.rmtree(out_dir)
    for sub in ("sources", "resources", "documentation"):
        (out_dir / sub).mkdir(parents=True)
    model_description3(layout, guid3).write(out_dir / "modelDescription.xml", encoding="UTF-8", xml_declaration=True)
    build_description3(layout).write(out_dir / "sources" / "buildDescription.xml", encoding="UTF-8",
                                     xml_declaration=True)
    (out_dir / "sources" / "config.h").write_text(config_h(layout, variables(layout), guid3))
    (out_dir / "sources" / "layout.c").write_text(layout_c(layout, variables(layout)))
    (out_dir / "sources" / "variables3.c").write_text(variables3_c(layout))
    (out_dir / "sources" / "fmi3_stubs.c").write_text(fmi3_stubs_c(include / "fmi3FunctionTypes.h"))
    for name in ["model.c", "thrust.c", "failures.c", "dynamics.c", "fmi3_wrapper.c", "model.h", "fmi3_variables.h"]:
        shutil.copyfile(SRC / name, out_dir / "sources" / name)
    for name in FMI3_HEADERS:
        shutil.copyfile(include / name, out_dir / "sources" / name)
    shutil.copyfile(layout_path, out_dir / "resources" / "layout.json")
    shutil.copyfile(HERE / "MODEL.md", out_dir / "documentation" / "MODEL.md")
    (out_dir / "documentation" / "index.html").write_text(documentation_html(layout, variables(layout), guid3))
    return model_identifier(layout)
