"""``airjet fmu-info FILE``: what an FMU holds, as a partner would want to see it.

``airjet fmu-info --where``: where the FMUs in use live, and which rule chose the folder.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

from fmpy import read_model_description

from co_sim.core.errors import FMUFileError

__all__ = ["fmu_info", "fmu_where"]


_RULES = {"AIRJET_FMU_DIR": "the AIRJET_FMU_DIR environment variable",
          "checkout": "the source checkout's build/ (co_sim runs from a checkout)",
          "checkout (not built)": "the source checkout's build/, not built yet: run `make fmus`",
          "package": "the FMUs installed with the airjet package"}


def fmu_where() -> str:
    """Plain text: the folder of the FMUs in use, the rule that chose it, and the files found there.

    The first line is ``fmus: <folder>``, the second ``rule: <rule> (<what it means>)``;
    then one line per file (``<name>: <path>`` or ``<name>: missing``).
    """
    from co_sim.core.plant import fmu_home

    folder, rule = fmu_home()
    lines = [f"fmus: {folder}", f"rule: {rule} ({_RULES.get(rule, rule)})"]
    for name in ("AirJetSurface.fmu", "AirJetStrip.fmu", "fmi3/AirJetSurface.fmu", "fmi3/AirJetStrip.fmu",
                 "libairjet_step.so"):
        path = folder / name
        lines.append(f"  {name}: {path if path.is_file() else 'missing'}")
    return "\n".join(lines)


def fmu_info(path: str | Path) -> str:
    """A plain-text summary: identity, platforms, parameters, inputs and outputs.

    ``path`` is an .fmu file, or ``"surface"`` / ``"strip"`` for the FMU in use (see ``fmu_where``).
    """
    if str(path) in ("surface", "strip") and not Path(path).is_file():
        from co_sim.core.plant import find_fmu

        path = find_fmu(str(path))
    path = Path(path)
    if not path.is_file():
        raise FMUFileError(f"{path}: no such FMU file")
    try:
        md = read_model_description(str(path), validate=False)
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
    except Exception as exc:
        raise FMUFileError(f"{path}: not a readable FMU ({exc.__class__.__name__}: {exc})") from exc
    platforms = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2
                        and not n.endswith("/")})
    token = getattr(md, "instantiationToken", None) or md.guid
    lines = [f"{md.modelName} (FMI {md.fmiVersion}, version {md.version})", f"  guid / instantiation token: {token}",
             f"  description: {md.description}",
             f"  platforms: {', '.join(platforms) or 'none (sources only)'}"
             + ("; sources included" if any(n.startswith("sources/") for n in names) else ""),
             f"  default experiment: {md.defaultExperiment.startTime} .. {md.defaultExperiment.stopTime} s, "
             f"step {md.defaultExperiment.stepSize} s" if md.defaultExperiment else "  no default experiment"]
    groups: dict[str, list] = {"parameter": [], "input": [], "output": []}
    for v in md.modelVariables:
        groups.setdefault(v.causality, []).append(v)
    for causality in ("parameter", "input", "output"):
        vs = groups.get(causality, [])
        lines.append(f"{causality}s ({len(vs)}):")
        arrays: dict[str, list] = {}
        for v in vs:
            m = re.fullmatch(r"(\w+)\[(\d+)\]", v.name)
            if m:
                arrays.setdefault(m[1], []).append(v)
                continue
            start = "" if v.start is None else f" = {v.start}"
            unit = f" {v.unit}" if getattr(v, "unit", None) else ""
            lines.append(f"  {v.name}: {v.type}{start}{unit}  ({v.description})")
        for name, elems in arrays.items():
            first = re.sub(r" \d+ ", " i ", elems[0].description or "", count=1)
            lines.append(f"  {name}[1..{len(elems)}]: {elems[0].type}  (e.g. {first})")
    return "\n".join(lines)
