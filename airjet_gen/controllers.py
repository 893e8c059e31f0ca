"""Export AirJet controllers: freestanding C, FMI 2.0 controller FMUs, and SSP closed loops.

The controller's logic is C written once (``controller_src/airjet_controller.c``,
``controller_src/airjet_cell.c``, package data of :mod:`airjet_gen`); what changes from one
controller to the next is its tables, written here into ``airjet_policy.c`` /
``airjet_policy.h`` from the very objects ``airjet_ctrl`` runs (the frozen policy's command
tables, its tile coding, the layout's local views, the dynamic field's gains and thrust map),
so no fact of the Python side is typed a second time.

The sample period is the plant FMU's (its DefaultExperiment stepSize): every function that
writes it (the header's comment, the controller FMU's default experiment, the SSP's step)
takes it as ``period``, s, from the caller, who reads it from the plant it exports for.

This module needs numpy and ``airjet_ctrl`` only; ``co_sim.interop.export`` calls it from the
command line (``airjet export``, ``airjet bundle``).
"""

from __future__ import annotations

import hashlib
import platform as _platform
import re
import shutil
import subprocess
import uuid
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from airjet_ctrl.errors import AirJetError

from .archive import zip_entries, zip_folder
from .c_tables import fmi3_stubs_c
from .toolchain import run_tool

HERE = Path(__file__).resolve().parent
#: the controller's hand-written C (package data of airjet_gen)
SRC = HERE / "controller_src"
#: the plant FMU's C (``fmu_build/src``), of which the controller FMUs compile the registry of live handles; an
#: installed wheel carries it inside the package (``airjet_gen/plant_src``, written by setup.py)
PLANT_SRC = HERE / "plant_src" if (HERE / "plant_src").is_dir() else HERE.parent / "fmu_build" / "src"
#: the controller's logic, the same for every policy
LOGIC = ["airjet_controller.h", "airjet_controller.c", "airjet_cell.h", "airjet_cell.c"]
#: what the FMI 2.0 and 3.0 wrappers share (the instance's state machine and the sampling rule)
#: the instance layer of every exported FMU and the controller's kind on it (the FMI shell of each version apart)
WRAPPER_COMMON = ["fmu_shell.h", "fmi2_shell_state.h", "controller_kind.h"]
REGISTRY = ["registry.h", "registry.c"]
#: the flags every target is compiled with (the exported C is also checked with them)
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off"]
MODEL_IDENTIFIER = "AirJetController"
#: the plant outputs a broadcast controller reads, in order (SI units), and their units
STATE_INPUTS = (("x", "m"), ("y", "m"), ("theta", "rad"), ("vx", "m/s"), ("vy", "m/s"), ("omega", "rad/s"))
#: what the generated files name as their generator
GENERATOR = "airjet_gen.controllers"

__all__ = ["ExportError", "Tables", "tables_of", "c_sources", "write_c", "compile_c", "build_fmu", "build_fmu3",
           "write_ssp", "cell_firmware", "LOGIC", "CFLAGS", "MODEL_IDENTIFIER", "STATE_INPUTS", "OMS_NAMESPACE",
           "oms_system_annotation", "ssd_component", "ssd_connector", "ssd_default_experiment", "ssd_parameter"]


class ExportError(AirJetError, ValueError):
    """A controller cannot be exported (a kind this exporter does not know, tables out of range, a period that is
    not a positive number) or its export does not compile; the message says why."""


def _period(period) -> float:
    """The sample period, s, as a positive finite float (ExportError otherwise)."""
    try:
        value = float(period)
    except (TypeError, ValueError):
        value = float("nan")
    if not (np.isfinite(value) and value > 0):
        raise ExportError(f"period = {period!r}: expected the plant FMU's sample period, a number of seconds > 0")
    return value


@dataclass
class Tables:
    """A controller as the C sees it: its kind, sizes, what it reads, and the C text of its tables."""

    kind: str                 # static, local, tabular, dynamic
    n_nozzles: int
    n_detectors: int
    reads: str                # "state", "detectors" or "nothing"
    definitions: str          # C definitions (static const arrays) before the spec
    spec: str                 # the initializer of the airjet_controller struct
    table_bytes: int          # bytes of the const tables
    cells: np.ndarray | None = None  # local: the (M, 32) per-cell command tables


def _c_double(v: float) -> str:
    v = float(v)
    if not np.isfinite(v):
        raise ExportError(f"a table value is {v}: only finite numbers can be exported")
    return v.hex()


def _array(ctype: str, name: str, values, per_line: int = 24) -> str:
    flat = np.asarray(values).ravel()
    if ctype == "double":
        items = [_c_double(v) for v in flat]
    else:
        items = [str(int(v)) for v in flat]
    if not items:
        items = ["0"]
    lines = [", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
    return f"static const {ctype} {name}[{len(items)}] = {{\n    " + ",\n    ".join(lines) + "\n};\n"


def _check_commands(name: str, values: np.ndarray) -> None:
    if not np.isin(values, (-1, 0, 1)).all():
        raise ExportError(f"{name}: commands must be -1, 0 or +1")


def tables_of(controller) -> Tables:
    """The C tables of a frozen learned policy, a static vector field or a dynamic vector field."""
    from airjet_ctrl.dynamic_vf import DynamicVectorField
    from airjet_ctrl.frozen import FEATURE_COLUMNS, FrozenLocalPolicy, FrozenTabularPolicy
    from airjet_ctrl.vector_fields import StaticVectorField

    M = int(controller.n_nozzles)
    if isinstance(controller, StaticVectorField):
        _check_commands("valves", controller.valves)
        return Tables("static", M, 0, "nothing", _array("int8_t", "valves", controller.valves),
                      "AIRJET_CTRL_STATIC, %d, 0, valves, NULL, NULL, NULL, 0, 0, NULL, NULL, NULL" % M, M)
    if isinstance(controller, FrozenLocalPolicy):
        lay = controller.layout
        cells = np.asarray(controller.commands, dtype=np.int8)
        _check_commands("commands", cells)
        view = np.asarray(lay.view, dtype=np.int64)
        defs = _array("int8_t", "cell_commands", cells, 32) + _array("int16_t", "view", view, 20)
        return Tables("local", M, int(lay.n_detectors), "detectors", defs,
                      f"AIRJET_CTRL_LOCAL, {M}, {lay.n_detectors}, NULL, cell_commands, view, NULL, 0, 0, NULL, NULL, "
                      "NULL", cells.size + 2 * view.size, cells)
    if isinstance(controller, FrozenTabularPolicy):
        t = controller.tiling
        pos = list(FEATURE_COLUMNS[controller.features])
        n_axes = len(t.sizes)
        pad = lambda xs, fill: list(xs) + [fill] * (4 - len(xs))  # noqa: E731
        tiling = ("static const airjet_tiling tiling = {%d, %d, {%s}, {%s}, {%s}, {%s}, {%s}};\n" % (
            n_axes, len(pos), ", ".join(map(str, pad(pos, 0)[:2])),
            ", ".join(_c_double(v) for v in pad(t.low, 0.0)), ", ".join(_c_double(v) for v in pad(t._scale, 0.0)),
            ", ".join(str(s - 1) for s in pad(t.sizes, 1)), ", ".join(str(s) for s in pad(t._stride, 0))))
        commands = np.asarray(controller.commands, dtype=np.int8)
        _check_commands("commands", commands)
        A, S = commands.shape
        defs = tiling + _array("int8_t", "agent_commands", commands, 40) + _array(
            "int16_t", "agent_of_nozzle", controller.agent_of_nozzle)
        return Tables("tabular", M, 0, "state", defs,
                      f"AIRJET_CTRL_TABULAR, {M}, 0, NULL, NULL, NULL, &tiling, {A}, {S}, agent_commands, "
                      "agent_of_nozzle, NULL", commands.size + 2 * M + 96)
    if isinstance(controller, DynamicVectorField):
        if len(controller._idx) > 256:
            raise ExportError(f"dynamic vector field: {len(controller._idx)} controllable nozzles, the C allows 256")
        laws = [controller.law_x, controller.law_y]
        has = [int(law is not None) for law in laws]
        get = lambda attr: ", ".join(_c_double(getattr(law, attr) if law is not None else 0.0)  # noqa: E731
                                     for law in laws)
        tm = controller.thrust_map
        defs = (_array("int16_t", "dvf_nozzle", controller._idx) + _array("double", "dvf_e", controller._e, 8)
                + _array("double", "dvf_t", controller._t, 8) + _array("double", "dvf_xy", controller._xy, 8)
                + _array("double", "dvf_along", tm.along, 8) + _array("double", "dvf_lateral", tm.lateral, 8)
                + _array("double", "dvf_force", tm.force, 8))
        defs += ("static const airjet_dvf dvf = {{%d, %d}, {%s}, {%s}, {%s}, {%s}, %s, {%s}, %d, %d, dvf_nozzle, "
                 "dvf_e, dvf_t, dvf_xy, %d, %d, dvf_along, dvf_lateral, dvf_force};\n" % (
                     has[0], has[1], get("k_p"), get("k_v"), get("p_ref"), get("v_ref"), _c_double(controller.c),
                     ", ".join(_c_double(w) for w in controller._weight), controller.sweeps, len(controller._idx),
                     len(tm.along), len(tm.lateral)))
        n_bytes = 2 * len(controller._idx) + 8 * (6 * len(controller._idx) + tm.along.size + tm.lateral.size
                                                  + tm.force.size)
        return Tables("dynamic", M, 0, "state", defs,
                      f"AIRJET_CTRL_DYNAMIC, {M}, 0, NULL, NULL, NULL, NULL, 0, 0, NULL, NULL, &dvf", n_bytes)
    raise ExportError(f"cannot export a {type(controller).__name__}: expected a frozen learned policy "
                      "(airjet_ctrl.frozen), a StaticVectorField or a DynamicVectorField")


def _comment(provenance: dict) -> str:
    lines = []
    for key, value in provenance.items():
        text = str(value).replace("*/", "* /")
        lines.append(f" *   {key}: {text}")
    return "\n".join(lines)


def _policy_c(tb: Tables) -> str:
    """``airjet_policy.c``: the tables (what the controller's GUID and FMI 3.0 token fingerprint)."""
    return ('#include "airjet_controller.h"\n#include "airjet_policy.h"\n\n#include <stddef.h>\n\n'
            + tb.definitions + f"\nconst airjet_controller AIRJET_POLICY = {{{tb.spec}}};\n")


def c_sources(controller, provenance: dict, *, period: float) -> dict[str, str]:
    """``airjet_policy.h`` and ``airjet_policy.c`` of a controller (its tables and provenance).

    ``period``: the plant FMU's sample period, s (the header says it)."""
    tb = tables_of(controller)
    period = _period(period)
    body = _policy_c(tb)
    digest = hashlib.sha256(body.encode()).hexdigest()
    guid = "{" + str(uuid.UUID(digest[:32])) + "}"
    n_real = len(STATE_INPUTS) if tb.reads == "state" else 0
    n_bool = tb.n_detectors if tb.reads == "detectors" else 0
    header = f"""/*
 * An exported AirJet controller: its tables (airjet_policy.c) and where they come from.
 * Generated by {GENERATOR} (airjet export); do not edit.
 *
 *   kind: {tb.kind} (reads {tb.reads}); {tb.n_nozzles} nozzles, {tb.n_detectors} detectors
 *   const tables: {tb.table_bytes} bytes
{_comment(provenance)}
 *
 * One period (T = {period:g} s, the plant FMU's step):
 * airjet_controller_step(&AIRJET_POLICY, &state, obs, detectors, valves), units in airjet_controller.h.
 */
#ifndef AIRJET_POLICY_H
#define AIRJET_POLICY_H

#include "airjet_controller.h"

#define AIRJET_POLICY_KIND "{tb.kind}"
#define AIRJET_POLICY_N_NOZZLES {tb.n_nozzles}
#define AIRJET_POLICY_N_DETECTORS {tb.n_detectors}
#define AIRJET_POLICY_N_REAL_INPUTS {n_real}
#define AIRJET_POLICY_N_BOOLEAN_INPUTS {n_bool}
#define AIRJET_POLICY_TABLES_SHA256 "{digest}"
#define AIRJET_POLICY_GUID "{guid}"
#define AIRJET_POLICY_SOURCE_SHA256 "{provenance.get('source_sha256', '')}"
/* the sample period T, s (the plant FMU's step): the controller FMUs sample at t0 + k T */
#define AIRJET_POLICY_PERIOD {_c_double(period)}

extern const airjet_controller AIRJET_POLICY;

#endif
"""
    return {"airjet_policy.h": header, "airjet_policy.c": body}


def cell_source(controller, cell: int) -> str:
    """The C of one cell's table (a fully decentralized controller): what a cell's firmware compiles."""
    tables = tables_of(controller)
    lay = controller.layout
    x, y = lay.nozzle_xy[cell]
    axis = "xy"[int(lay.nozzle_axis[cell])]
    view = ", ".join(str(int(v) + 1) if v >= 0 else "none" for v in lay.view[cell])
    row = ", ".join(str(int(v)) for v in tables.cells[cell])
    return ('#include "airjet_cell.h"\n\n'
            f"/* cell {cell + 1} of {lay.n_nozzles} (the FMU's valve[{cell + 1}]): nozzle at "
            f"({x:g}, {y:g}) mm, jet axis {axis}; detectors of its view along +{axis}: {view}.\n"
            f" * Command by local observation omega = 0 .. 31 (airjet_cell_command). */\n"
            f"const int8_t airjet_cell_table[32] = {{{row}}};\n")


def write_c(controller, out: Path, provenance: dict, *, period: float) -> list[Path]:
    """The freestanding C of a controller in ``out``: the logic, its tables, the replay tool, and for a fully
    decentralized controller one table file per cell (``cells/cell_NNN.c``); ``period``: the plant's, s."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in LOGIC + ["replay.c"]:
        shutil.copy2(SRC / name, out / name)
        written.append(out / name)
    for name, text in c_sources(controller, provenance, period=period).items():
        (out / name).write_text(text)
        written.append(out / name)
    if tables_of(controller).cells is not None:
        (out / "cells").mkdir(exist_ok=True)
        for i in range(controller.n_nozzles):
            path = out / "cells" / f"cell_{i + 1:03d}.c"
            path.write_text(cell_source(controller, i))
            written.append(path)
    return written


def compile_c(folder: Path, output: Path, cc: str = "gcc", *, extra: list[str] = (), sources=None,
              link: bool = True) -> subprocess.CompletedProcess:
    """Compile exported C (the replay tool by default) with :data:`CFLAGS`; raises ExportError on failure."""
    names = sources or ["airjet_controller.c", "airjet_cell.c", "airjet_policy.c", "replay.c"]
    cmd = [cc, *CFLAGS, *extra, *(str(folder / n) for n in names), "-o", str(output)]
    if link:
        cmd.append("-lm")
    else:
        cmd.insert(1, "-c")
    result = run_tool(cmd)
    if result.returncode != 0:
        raise ExportError(f"compilation failed:\n{' '.join(cmd)}\n{result.stderr}")
    return result


def _middle(unit_defs: str, rows: list[str], period: float) -> str:
    """UnitDefinitions (when any), LogCategories, DefaultExperiment (step: the plant's ``period``) and ModelVariables:
    alike in FMI 2.0 and 3.0."""
    units = f"  <UnitDefinitions>\n{unit_defs}  </UnitDefinitions>\n" if unit_defs else ""
    return (f'{units}  <LogCategories>\n    <Category name="logStatusError" description="Errors: bad arguments, '
            f'calls in the wrong state"/>\n  </LogCategories>\n  <DefaultExperiment startTime="0.0" '
            f'stepSize="{_period(period)!r}"/>\n  <ModelVariables>\n' + "\n".join(rows) + "\n  </ModelVariables>")


def fmi2_head(identifier: str, guid: str, description: str, generator: str, sources) -> str:
    """The head of an exported FMU's FMI 2.0 ``modelDescription.xml``, up to ``</CoSimulation>``: the instance layer's
    capabilities (fmu_shell.h: co-simulation, variable steps, FMU states) and the C ``sources`` to compile;
    ``description``: the attribute's quoted value."""
    files = "\n".join(f'      <File name="{n}"/>' for n in sources)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{identifier}" guid="{guid}" description={description}
  author="AirJet project" generationTool="AirJet {generator}" variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{identifier}" needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false">
    <SourceFiles>
{files}
    </SourceFiles>
  </CoSimulation>"""  # noqa: E501 (the generated model description: one element per line)


def model_description(controller, guid: str, provenance: dict, *, period: float) -> str:
    """The controller FMU's FMI 2.0 ``modelDescription.xml`` (its default step: the plant's ``period``, s)."""
    tb = tables_of(controller)
    rows = []
    vr = 0
    if tb.reads == "state":
        for name, unit in STATE_INPUTS:
            rows.append(f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="input" '
                        f'variability="continuous" description="The plant output {name}, {unit}">\n'
                        f'      <Real unit="{unit}" start="0.0"/>\n    </ScalarVariable>')
            vr += 1
    elif tb.reads == "detectors":
        for j in range(tb.n_detectors):
            rows.append(f'    <ScalarVariable name="sensor[{j + 1}]" valueReference="{vr}" causality="input" '
                        f'variability="discrete" description="The plant output sensor[{j + 1}]: detector {j + 1} '
                        f'covered">\n      <Boolean start="false"/>\n    </ScalarVariable>')
            vr += 1
    first_out = vr
    for i in range(tb.n_nozzles):
        rows.append(f'    <ScalarVariable name="valve[{i + 1}]" valueReference="{vr}" causality="output" '
                    f'variability="discrete" initial="exact" description="Command of the plant input valve[{i + 1}]: '
                    f'-1, 0 (closed), +1">\n      <Integer min="-1" max="1" start="0"/>\n    </ScalarVariable>')
        vr += 1
    outputs = "\n".join(f'      <Unknown index="{first_out + i + 1}" dependencies=""/>' for i in range(tb.n_nozzles))
    desc = quoteattr(f"AirJet {tb.kind} controller ({tb.n_nozzles} nozzles): "
                     + "; ".join(f"{k} {v}" for k, v in provenance.items()))
    units = {u for _, u in STATE_INPUTS} if tb.reads == "state" else set()
    base = {"m": 'm="1"', "rad": 'rad="1"', "m/s": 'm="1" s="-1"', "rad/s": 'rad="1" s="-1"'}
    unit_defs = "".join(f'    <Unit name="{u}"><BaseUnit {base[u]}/></Unit>\n' for u in sorted(units))
    sources = ("airjet_controller.c", "airjet_cell.c", "airjet_policy.c", "registry.c", "fmi2_controller.c")
    return f"""{fmi2_head(MODEL_IDENTIFIER, guid, desc, GENERATOR, sources)}
{_middle(unit_defs, rows, period)}
  <ModelStructure>
    <Outputs>
{outputs}
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def _shared_library(cc: str, includes: list[str], sources: list[Path], binary: Path) -> None:
    """An FMU's binary from its sources, with :data:`CFLAGS`; ExportError with the compiler's message on failure."""
    cmd = [cc, *CFLAGS, "-fPIC", "-shared", *includes, *map(str, sources), "-o", str(binary), "-lm"]
    result = run_tool(cmd)
    if result.returncode != 0:
        raise ExportError(f"compilation of {binary.name} failed:\n{' '.join(cmd)}\n{result.stderr}")


def build_fmu(controller, out: Path, provenance: dict, include: Path, *, period: float, work: Path,
              cc: str = "gcc") -> Path:
    """The controller FMU (FMI 2.0 co-simulation, linux64 binary and sources) at ``out`` (a ``.fmu`` path).

    ``include``: the FMI 2.0 headers; ``period``: the plant FMU's sample period, s (the controller FMU's
    default step); ``work``: an empty folder to stage the FMU in.
    """
    srcs = work / "sources"
    write_c(controller, srcs, provenance, period=period)
    (srcs / "replay.c").unlink()
    for name in WRAPPER_COMMON + ["fmi2_shell.h", "fmi2_controller.c"]:
        shutil.copy2(SRC / name, srcs / name)
    (srcs / "fmi2_controller_vars.h").write_text(vars2_h(controller))
    for name in REGISTRY:
        shutil.copy2(PLANT_SRC / name, srcs / name)
    header = c_sources(controller, provenance, period=period)["airjet_policy.h"]
    guid = header.split('AIRJET_POLICY_GUID "')[1].split('"')[0]
    (work / "modelDescription.xml").write_text(model_description(controller, guid, provenance, period=period))
    binary = work / "binaries" / "linux64" / f"{MODEL_IDENTIFIER}.so"
    binary.parent.mkdir(parents=True, exist_ok=True)
    _shared_library(cc, [f"-I{include}", f"-I{srcs}"], [srcs / n for n in (
        "airjet_controller.c", "airjet_cell.c", "airjet_policy.c", "registry.c", "fmi2_controller.c")], binary)
    zip_folder(work, out)
    return out


def ssd_connector(name: str, kind: str, type_: str) -> str:
    """An SSD component's connector (``kind``: input or output; ``type_``: Real, Integer, Boolean)."""
    return f'          <ssd:Connector name="{name}" kind="{kind}"><ssc:{type_}/></ssd:Connector>'


_SSD_BINDING = """        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="{name}">
                <ssv:Parameters>
{parameters}
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
"""


def ssd_component(name: str, fmu: str, connectors: list[str], parameters: dict | None = None,
                  set_name: str = "") -> str:
    """An SSD component: its FMU in resources/, its connectors, and (``parameters``) a parameter set bound to it."""
    binding = "" if not parameters else _SSD_BINDING.format(
        name=set_name, parameters="\n".join(ssd_parameter(k, v) for k, v in sorted(parameters.items())))
    return (f'      <ssd:Component name="{name}" source="resources/{fmu}" type="application/x-fmu-sharedlibrary">\n'
            f'        <ssd:Connectors>\n' + "\n".join(connectors) + "\n        </ssd:Connectors>\n" + binding
            + "      </ssd:Component>")


def ssd_default_experiment(stop_time: float, period: float) -> str:
    """An SSD's DefaultExperiment: from 0 to ``stop_time``, the fixed step ``period`` (libcosim's annotation)."""
    return f"""  <ssd:DefaultExperiment startTime="0.0" stopTime="{float(stop_time)!r}">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm>
          <osp:FixedStepAlgorithm baseStepSize="{period!r}"/>
        </osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
"""


def ssd_parameter(name: str, value) -> str:
    """An SSV parameter of a parameter set (Boolean, Integer or Real by the value's type)."""
    if isinstance(value, bool):
        typed = f'<ssv:Boolean value="{str(value).lower()}"/>'
    elif isinstance(value, (int, np.integer)):
        typed = f'<ssv:Integer value="{int(value)}"/>'
    else:
        typed = f'<ssv:Real value="{float(value)!r}"/>'
    return f'                <ssv:Parameter name="{name}">{typed}</ssv:Parameter>'


#: OMSimulator's namespace for its vendor annotations (its schema's address, as OMSimulator writes it)
OMS_NAMESPACE = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"


def oms_system_annotation(period: float, indent: str = "    ") -> str:
    """The ``ssd:Annotations`` of an ``ssd:System`` that OMSimulator needs besides the standard's content.

    OMSimulator (3.0, its command line) reads a system's type from its own vendor annotation, ``org.openmodelica``:
    without one it stops with ``[NewSystem] internal error`` (its Python API guesses).  This one declares a
    weakly coupled system stepped by its fixed-step master every ``period`` s, the loop's own period.  The
    relativeTolerance is OMSimulator's default, 1e-4; the plant FMUs take an importer's tolerance only to tighten
    their own, which 1e-4 does not (fmu_build/MODEL.md).  Other tools skip the annotation (SSP 1.0, 2.2.6).
    """
    period = _period(period)
    i = indent
    return (f'{i}<ssd:Annotations>\n'
            f'{i}  <ssc:Annotation type="org.openmodelica">\n'
            f'{i}    <oms:Annotations>\n'
            f'{i}      <oms:SimulationInformation>\n'
            f'{i}        <oms:FixedStepMaster description="oms-ma" stepSize="{period!r}" relativeTolerance="0.0001"/>\n'
            f'{i}      </oms:SimulationInformation>\n'
            f'{i}    </oms:Annotations>\n'
            f'{i}  </ssc:Annotation>\n'
            f'{i}</ssd:Annotations>')


def system_structure(plant_fmu: str, controller_fmu: str, *, n_nozzles: int, reads: str, n_detectors: int,
                     plant_parameters: dict, stop_time: float, period: float, name: str = "AirJetClosedLoop",
                     also_reads: tuple = ()) -> str:
    """The ``SystemStructure.ssd`` of the closed loop: the plant and the controller, connected name to name, stepped
    every ``period`` (the plant FMU's, s).  ``also_reads``: plant outputs (Real) a controller of detectors reads
    besides them (the learning cells' x and y)."""
    period = _period(period)
    watched = [("x", "Real"), ("y", "Real"), ("theta", "Real"), ("vx", "Real"), ("vy", "Real"), ("omega", "Real")]
    plant = [ssd_connector(f"valve[{i + 1}]", "input", "Integer") for i in range(n_nozzles)]
    plant += [ssd_connector(n, "output", t) for n, t in watched]
    ctrl = [ssd_connector(f"valve[{i + 1}]", "output", "Integer") for i in range(n_nozzles)]
    links = [("controller", f"valve[{i + 1}]", "plant", f"valve[{i + 1}]") for i in range(n_nozzles)]
    if reads == "state":
        ctrl += [ssd_connector(n, "input", t) for n, t in watched]
        links += [("plant", n, "controller", n) for n, _ in watched]
    elif reads == "detectors":
        plant += [ssd_connector(f"sensor[{j + 1}]", "output", "Boolean") for j in range(n_detectors)]
        ctrl += [ssd_connector(f"sensor[{j + 1}]", "input", "Boolean") for j in range(n_detectors)]
        links += [("plant", f"sensor[{j + 1}]", "controller", f"sensor[{j + 1}]") for j in range(n_detectors)]
        ctrl += [ssd_connector(n, "input", "Real") for n in also_reads]
        links += [("plant", n, "controller", n) for n in also_reads]
    params = "\n".join(ssd_parameter(k, v) for k, v in sorted(plant_parameters.items()))
    connections = "\n".join(f'      <ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" '
                            f'endConnector="{d}"/>' for a, b, c, d in links)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
  xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"
  xmlns:oms="{OMS_NAMESPACE}" version="1.0" name="{name}"
  generationTool="AirJet {GENERATOR}">
  <ssd:System name="{name}" description="An AirJet plant and its controller, stepped every {period:g} s">
    <ssd:Elements>
      <ssd:Component name="plant" source="resources/{plant_fmu}" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
{chr(10).join(plant)}
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="start">
                <ssv:Parameters>
{params}
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="controller" source="resources/{controller_fmu}" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
{chr(10).join(ctrl)}
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
{connections}
    </ssd:Connections>
{oms_system_annotation(period)}
  </ssd:System>
{ssd_default_experiment(stop_time, period)}</ssd:SystemStructureDescription>
"""


def write_ssp(out: Path, plant_fmu: Path, controller_fmu: Path, *, n_nozzles: int, reads: str, n_detectors: int,
              plant_parameters: dict, stop_time: float, period: float, also_reads: tuple = ()) -> Path:
    """The closed loop as an SSP 1.0 archive at ``out``: SystemStructure.ssd and the two FMUs in resources/, stepped
    every ``period`` (the plant FMU's, s)."""
    ssd = system_structure(plant_fmu.name, controller_fmu.name, n_nozzles=n_nozzles, reads=reads,
                           n_detectors=n_detectors, plant_parameters=plant_parameters, stop_time=stop_time,
                           period=period, also_reads=also_reads)
    zip_entries(out, [("SystemStructure.ssd", ssd.encode()), (f"resources/{plant_fmu.name}", plant_fmu.read_bytes()),
                      (f"resources/{controller_fmu.name}", controller_fmu.read_bytes())])
    return out


def object_sizes(objects: list[Path], cc: str) -> dict[str, dict[str, int]]:
    """``size`` (text, data, bss bytes) of compiled objects, with the binutils of the compiler ``cc``."""
    tool = cc[: -len("gcc")] + "size" if cc.endswith("gcc") else "size"
    result = run_tool([tool, *map(str, objects)], check=True)
    out = {}
    for line in result.stdout.splitlines()[1:]:
        text, data, bss, _dec, _hex, name = line.split(maxsplit=5)
        out[Path(name).name] = {"text": int(text), "data": int(data), "bss": int(bss)}
    return out


#: the per-cell firmware's target: the smallest Cortex-M (Thumb), freestanding, optimized for size
CORTEX_M = ("arm-none-eabi-gcc", ["-Os", "-mcpu=cortex-m0plus", "-mthumb", "-ffreestanding"])


def cell_firmware(controller, out: Path, cell: int = 0, cc: str = CORTEX_M[0], flags=CORTEX_M[1]) -> dict:
    """Compile one cell's controller (``airjet_cell.c`` and that cell's 32-entry table) for a microcontroller.

    Returns the code and table sizes (bytes) ``size`` reports for the two objects.
    """
    tables = tables_of(controller)
    if tables.cells is None:
        raise ExportError(f"a {tables.kind} controller has no per-cell table (only fully decentralized ones do)")
    out.mkdir(parents=True, exist_ok=True)
    for name in ("airjet_cell.h", "airjet_cell.c"):
        shutil.copy2(SRC / name, out / name)
    (out / "cell_table.c").write_text(cell_source(controller, cell))
    objects = []
    for name in ("airjet_cell.c", "cell_table.c"):
        obj = out / name.replace(".c", ".o")
        cmd = [cc, *[f for f in CFLAGS if f != "-O2"], *flags, f"-I{out}", "-c", str(out / name), "-o", str(obj)]
        result = run_tool(cmd)
        if result.returncode != 0:
            raise ExportError(f"compilation failed:\n{' '.join(cmd)}\n{result.stderr}")
        objects.append(obj)
    sizes = object_sizes(objects, cc)
    return {"code_bytes": sizes["airjet_cell.o"]["text"], "table_bytes": sizes["cell_table.o"]["text"]
            + sizes["cell_table.o"]["data"], "target": " ".join([cc, *flags])}


# ---- FMI 3.0 -------------------------------------------------------------------------------------
#: the FMI 3.0 functions fmi3_shell.h implements for every exported FMU (the values through the kind's table of
#: variables); the others are stubs generated from the FMI 3.0 header that log and fail
FMI3_IMPLEMENTED = {
    "fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateModelExchange", "fmi3InstantiateCoSimulation",
    "fmi3InstantiateScheduledExecution", "fmi3FreeInstance", "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset", "fmi3DoStep", "fmi3GetFMUState", "fmi3SetFMUState",
    "fmi3FreeFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState", "fmi3DeserializeFMUState",
    *(f"fmi3{verb}{t}" for verb in ("Get", "Set") for t in ("Float64", "Int32", "Int8", "Boolean", "String")),
}
FMI3_HEADERS = ["fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"]


def variables3(controller, scalar: bool = False) -> list[tuple]:
    """The controller FMU's FMI 3.0 variables in value-reference order: (name, type, causality, kind, first, count).

    ``scalar``: the detectors and valves as scalars (``sensor_1`` ..., ``valve_1`` ...) instead of arrays,
    for importers without array variables (the plant's ``fmi3-scalar`` build has the same names)."""
    tb = tables_of(controller)
    out = [("time", "Float64", "independent", "V_TIME", 0, 1)]
    if tb.reads == "state":
        out += [(name, "Float64", "input", "V_REAL_IN", i, 1) for i, (name, _) in enumerate(STATE_INPUTS)]
    elif tb.reads == "detectors":
        out += ([(f"sensor_{j + 1}", "Boolean", "input", "V_BOOL_IN", j, 1) for j in range(tb.n_detectors)] if scalar
                else [("sensor", "Boolean", "input", "V_BOOL_IN", 0, tb.n_detectors)])
    out += ([(f"valve_{i + 1}", "Int8", "output", "V_VALVE_OUT", i, 1) for i in range(tb.n_nozzles)] if scalar
            else [("valve", "Int8", "output", "V_VALVE_OUT", 0, tb.n_nozzles)])
    return out


def _token3(controller, provenance: dict, scalar: bool) -> str:
    body = _policy_c(tables_of(controller))
    digest = hashlib.sha256((("fmi3-scalar" if scalar else "fmi3") + body).encode()).hexdigest()
    return "{" + str(uuid.UUID(digest[:32])) + "}"


def model_description3(controller, token: str, provenance: dict, scalar: bool = False, *, period: float) -> str:
    """The controller FMU's FMI 3.0 ``modelDescription.xml`` (its default step: the plant's ``period``, s)."""
    tb = tables_of(controller)
    units = dict(STATE_INPUTS)
    rows = []
    for vr, (name, type_, causality, _kind, _first, count) in enumerate(variables3(controller, scalar)):
        attrs = f'name="{name}" valueReference="{vr}" causality="{causality}"'
        if causality == "independent":
            rows.append(f'    <Float64 {attrs} variability="continuous" unit="s" description="Simulation time"/>')
            continue
        dims = f'<Dimension start="{count}"/>' if name in ("sensor", "valve") else ""
        if type_ == "Float64":
            rows.append(f'    <Float64 {attrs} variability="continuous" unit="{units[name]}" start="0.0" '
                        f'description="The plant output {name}, {units[name]}"/>')
        elif type_ == "Boolean":
            start = " ".join(["false"] * (count if dims else 1))
            rows.append(f'    <Boolean {attrs} variability="discrete" start="{start}" description="The plant output '
                        f'{name}: detector covered">{dims}</Boolean>')
        else:
            start = " ".join(["0"] * (count if dims else 1))
            rows.append(f'    <Int8 {attrs} variability="discrete" initial="exact" min="-1" max="1" start="{start}" '
                        f'description="Command of the plant input {name}: -1, 0 (closed), +1">{dims}</Int8>')
    outputs = "\n".join(f'    <Output valueReference="{vr}" dependencies=""/>'
                        for vr, v in enumerate(variables3(controller, scalar)) if v[2] == "output")
    desc = quoteattr(f"AirJet {tb.kind} controller ({tb.n_nozzles} nozzles"
                     + (", scalar valves and sensors" if scalar else "") + "): "
                     + "; ".join(f"{k} {v}" for k, v in provenance.items()))
    used = {"s"} | ({u for _, u in STATE_INPUTS} if tb.reads == "state" else set())
    base = {"s": 's="1"', "m": 'm="1"', "rad": 'rad="1"', "m/s": 'm="1" s="-1"', "rad/s": 'rad="1" s="-1"'}
    unit_defs = "".join(f'    <Unit name="{u}"><BaseUnit {base[u]}/></Unit>\n' for u in sorted(used))
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{MODEL_IDENTIFIER}" instantiationToken="{token}" description={desc}
  author="AirJet project" generationTool="AirJet {GENERATOR}" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false"
    providesAdjointDerivatives="false" hasEventMode="false" providesIntermediateUpdate="false"
    canReturnEarlyAfterIntermediateUpdate="false" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false"/>
{_middle(unit_defs, rows, period)}
  <ModelStructure>
{outputs}
  </ModelStructure>
</fmiModelDescription>
"""  # noqa: E501 (the generated model description: one element per line)


_C_MEMBER = {"V_REAL_IN": ("V_FLOAT64", "SETTABLE", "in.real_in"), "V_BOOL_IN": ("V_BOOLEAN", "SETTABLE", "in.bool_in"),
             "V_VALVE_OUT": ("V_INT8", "0", "d.valves")}


def _c_variables(rows) -> str:
    """``CONTROLLER_VARS``: the rows of :func:`variables3` as the instance layer's table (fmu_shell.h: VAR, VAR_ARRAY),
    one macro of the table's initializers, in value-reference order."""
    out = []
    for vr, (name, _t, _c, kind, first, count) in enumerate(rows):
        if kind == "V_TIME":
            out.append(f"SHELL_TIME /* {vr}: {name} */")
            continue
        type_, settable, member = _C_MEMBER[kind]
        out.append(f'VAR_ARRAY("{name}", {type_}, {settable}, {member}, {count}) /* {vr} */' if count > 1 else
                   f'VAR("{name}", {type_}, {settable}, {member}[{first}], 0, 0) /* {vr} */')
    return "#define CONTROLLER_VARS \\\n" + ", \\\n".join(f"    {r}" for r in out) + "\n"


def vars2_h(controller) -> str:
    """``fmi2_controller_vars.h``: the FMI 2.0 variables (the FMI 3.0 scalars' list without the time, named as the
    FMI 2.0 model description names them: ``sensor[j]``, ``valve[i]``), consecutive references."""
    rows = [(re.sub(r"^(sensor|valve)_(\d+)$", r"\1[\2]", r[0]), *r[1:]) for r in variables3(controller, scalar=True)
            if r[3] != "V_TIME"]
    return f"/* Generated by {GENERATOR}: the FMI 2.0 variables, value reference = element. */\n" + _c_variables(rows)


def vars3_h(controller, token: str, scalar: bool = False) -> str:
    """``fmi3_controller_vars.h``: the FMI 3.0 variable table the instance layer reads, and the instantiation
    token."""
    return (f"/* Generated by {GENERATOR}: the FMI 3.0 variables, value reference = index. */\n"
            f'#define KIND_GUID "{token}"\n' + _c_variables(variables3(controller, scalar)))


def _fmi3_stubs(include: Path) -> str:
    return fmi3_stubs_c(include / "fmi3FunctionTypes.h", FMI3_IMPLEMENTED)


#: FMI 3.0 platform tuple -> compiler of the controller FMU's binaries
PLATFORMS3 = {"x86_64-linux": "gcc", "aarch64-linux": "aarch64-linux-gnu-gcc"}


def host_platform3() -> str:
    """The FMI 3.0 platform tuple of this machine (``x86_64-linux``, ``aarch64-linux``): what its ``gcc`` builds."""
    machine = _platform.machine().lower()
    return f"{ {'amd64': 'x86_64', 'arm64': 'aarch64'}.get(machine, machine) }-linux"


def build_fmu3(controller, out: Path, provenance: dict, include: Path, *, period: float, work: Path,
               scalar: bool = False, platforms=None) -> Path:
    """The controller FMU for FMI 3.0 co-simulation (``scalar``: no array variables) at ``out``; ``period``: the
    plant FMU's sample period, s (the controller FMU's default step); ``platforms``: FMI 3.0 platform tuples
    (default: this machine's, compiled with ``gcc``; others with :data:`PLATFORMS3`'s cross compilers)."""
    srcs = work / "sources"
    write_c(controller, srcs, provenance, period=period)
    (srcs / "replay.c").unlink()
    token = _token3(controller, provenance, scalar)
    for name in WRAPPER_COMMON + ["fmi3_shell.h", "fmi3_controller.c"]:
        shutil.copy2(SRC / name, srcs / name)
    for name in REGISTRY:
        shutil.copy2(PLANT_SRC / name, srcs / name)
    (srcs / "fmi3_controller_vars.h").write_text(vars3_h(controller, token, scalar))
    (srcs / "fmi3_controller_stubs.c").write_text(_fmi3_stubs(include))
    for name in FMI3_HEADERS:
        shutil.copy2(include / name, srcs / name)
    (work / "modelDescription.xml").write_text(model_description3(controller, token, provenance, scalar,
                                                                        period=period))
    names = ("airjet_controller.c", "airjet_cell.c", "airjet_policy.c", "registry.c", "fmi3_controller.c",
             "fmi3_controller_stubs.c")
    host = host_platform3()
    for platform in platforms or (host,):
        binary = work / "binaries" / platform / f"{MODEL_IDENTIFIER}.so"
        binary.parent.mkdir(parents=True, exist_ok=True)
        _shared_library("gcc" if platform == host else PLATFORMS3[platform], [f"-I{srcs}"], [srcs / n for n in names],
                        binary)
    zip_folder(work, out)
    return out
