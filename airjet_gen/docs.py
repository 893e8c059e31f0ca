"""The FMU's documentation: ``documentation/index.html`` and ``documentation/MODEL.md``.

Each FMI version's page names its own version and functions: the FMI 2.0 page lists the
scalar variables, the FMI 3.0 page the FMI 3.0 variables (value references included), and
the FMI 3.0 copy of MODEL.md speaks of FMI 3.0 functions.
"""

from __future__ import annotations

import html
import re

from .variables import DEFAULT_STOP_TIME, SAMPLE_PERIOD, VERSION, fmt, model_identifier, variables, variables3

__all__ = ["documentation_html", "layout_svg", "model_md"]

#: FMI 2.0 names in MODEL.md -> their FMI 3.0 counterparts (MODEL.md is written for FMI 2.0)
FMI3_NAMES = {
    "fmi2SetupExperiment": "fmi3EnterInitializationMode",
    "fmi2ExitInitializationMode": "fmi3ExitInitializationMode",
    "fmi2DoStep": "fmi3DoStep",
    "fmi2OK": "fmi3OK",
    "fmi2Error": "fmi3Error",
    "fmi2Reset": "fmi3Reset",
    "fmi2SetFMUstate": "fmi3SetFMUState",
    "fmi2DeSerializeFMUstate": "fmi3DeserializeFMUState",
    "fmi2FreeInstance": "fmi3FreeInstance",
    "fmi2SetDebugLogging": "fmi3SetDebugLogging",
    "fmi2Instantiate": "fmi3InstantiateCoSimulation",
    "fmi2GetFMUstate": "fmi3GetFMUState",
}
FMI3_MODEL_MD_NOTE = """
This copy describes the FMI 3.0 co-simulation FMU: its valves are the `Int8` array `valve`,
its detectors the `Boolean` array `sensor` (element i is nozzle or detector i of the layout),
and the FMI functions named below are FMI 3.0's.
"""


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


def _rows(layout: dict, fmi_version: str) -> list[str]:
    rows = []
    if fmi_version == "2.0":
        for vr, v in enumerate(variables(layout)):
            start = "" if v.start is None else fmt(v.start, v.type)
            rows.append(
                f"<tr><td>{html.escape(v.name)}</td><td>{vr}</td><td>{v.type}</td><td>{v.causality}</td>"
                f"<td>{start}</td><td>{v.unit or ''}</td><td>{html.escape(v.description)}</td></tr>")
        return rows
    for vr, v in enumerate(variables3(layout)):
        b = v.base
        typ = f"{v.type}[{v.count}]" if v.count else v.type
        start = "" if b is None or b.start is None else fmt(b.start, b.type) + (" (each)" if v.count else "")
        unit = "s" if b is None else (b.unit or "")
        rows.append(
            f"<tr><td>{html.escape(v.name)}</td><td>{vr}</td><td>{typ}</td><td>{v.causality}</td>"
            f"<td>{start}</td><td>{unit}</td><td>{html.escape(fmi3_names(v.description))}</td></tr>")
    return rows


def fmi3_names(text: str) -> str:
    """``text`` with the FMI 2.0 function names of :data:`FMI3_NAMES` replaced by their FMI 3.0 counterparts."""
    return re.sub(r"\bfmi2\w+", lambda m: FMI3_NAMES.get(m.group(0), m.group(0)), text)


def documentation_html(layout: dict, guid: str, fmi_version: str = "2.0") -> str:
    """The page of the FMI ``fmi_version`` ("2.0" or "3.0") FMU with GUID or instantiation token ``guid``."""
    ident = model_identifier(layout)
    if fmi_version == "2.0":
        identity = f"FMI 2.0 co-simulation, GUID {guid}"
        interface = ""
    elif fmi_version == "3.0":
        identity = f"FMI 3.0 co-simulation, instantiation token {guid}"
        interface = ("\n<p>The valves are the <code>Int8</code> array <code>valve</code> (set with fmi3SetInt8), the "
                     "detectors the <code>Boolean</code> array <code>sensor</code> (read with fmi3GetBoolean); "
                     "element i is nozzle or detector i of the layout. The other variables are scalars, Float64 "
                     "(fmi3GetFloat64, fmi3SetFloat64), Int32 or Boolean.</p>")
    else:
        raise ValueError(f"unknown FMI version {fmi_version!r}")
    rows = _rows(layout, fmi_version)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{ident}</title></head>
<body>
<h1>{ident}</h1>
<p>{html.escape(layout['description'])}</p>
<p>{identity}, version {VERSION}. Default experiment: 0 to {DEFAULT_STOP_TIME:g} s, step {SAMPLE_PERIOD:g} s.
The equations and the readings this implementation takes are in <a href="MODEL.md">MODEL.md</a>;
the layout (nozzles, jet axes, detectors and each nozzle's five-detector view) is in
<code>resources/layout.json</code>.</p>{interface}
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
"""  # noqa: E501 (the generated HTML: one table row per line)


def model_md(text: str, fmi_version: str = "2.0") -> str:
    """MODEL.md as the FMI ``fmi_version`` FMU ships it (``text``: fmu_build/MODEL.md, written for FMI 2.0)."""
    if fmi_version == "2.0":
        return text
    out = fmi3_names(text)
    out = out.replace("(format, model identifier,\n  GUID)", "(format, model identifier,\n  instantiation token)")
    left = sorted(set(re.findall(r"\bfmi2\w+", out)))
    if left:  # MODEL.md names an FMI 2.0 function that has no entry in FMI3_NAMES yet
        raise ValueError(f"MODEL.md: no FMI 3.0 name for {', '.join(left)}")
    title_end = out.index("\n") + 1
    return out[:title_end] + FMI3_MODEL_MD_NOTE + out[title_end:]
