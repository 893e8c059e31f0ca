"""Conformance: the FMUs validate and simulate in fmpy, and their interface agrees with the layouts."""

from __future__ import annotations

import ctypes
import json
import re
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import BUILD, ROOT, Core, fmu_path
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

FMI2_CS_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus",
}


def test_validate_fmu_reports_no_problem(layout_name):
    assert validate_fmu(str(fmu_path(layout_name))) == []


def test_fmpy_simulates_default_experiment(layout_name):
    result = simulate_fmu(str(fmu_path(layout_name)), output=["x", "y", "vx"])
    # the default experiment: 0 .. 1 s, 0.01 s steps, closed valves, object at rest
    assert len(result) == 101
    assert result["time"][-1] == pytest.approx(1.0)
    assert np.all(result["vx"] == 0.0)


def test_fmu_archive_layout(layout_name):
    ident = f"AirJet{layout_name.capitalize()}"
    with zipfile.ZipFile(fmu_path(layout_name)) as z:
        names = set(z.namelist())
    for required in ("modelDescription.xml", f"binaries/linux64/{ident}.so", "resources/layout.json",
                     "documentation/index.html", "documentation/MODEL.md", "sources/model.c",
                     "sources/fmi2_wrapper.c", "sources/layout.c", "sources/config.h",
                     "sources/fmi2Functions.h"):
        assert required in names


def test_binary_exports_exactly_the_fmi2_functions(layout_name):
    ident = f"AirJet{layout_name.capitalize()}"
    so = BUILD / "fmu" / layout_name / "binaries" / "linux64" / f"{ident}.so"
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True)
    exported = {line.split()[-1] for line in out.stdout.splitlines() if " T " in line}
    assert exported == FMI2_CS_FUNCTIONS


def test_model_description_capabilities(layout_name):
    md = read_model_description(str(fmu_path(layout_name)))
    cs = md.coSimulation
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert float(md.defaultExperiment.stepSize) == 0.01
    assert {c.name for c in md.logCategories} >= {"logEvents", "logStatusError"}
    units = {u.name: u for u in md.unitDefinitions}
    assert [d.name for d in units["m"].displayUnits] == ["mm"]
    assert units["m"].displayUnits[0].factor == 1000.0


def test_variables_agree_with_layout_file(layout_name):
    """modelDescription.xml, the layout file and the C tables describe the same nozzles and detectors."""
    layout = json.loads((ROOT / "fmu_build" / "layouts" / f"{layout_name}.json").read_text())
    md = read_model_description(str(fmu_path(layout_name)))
    by_name = {v.name: v for v in md.modelVariables}
    core = Core(layout_name)
    lib = core.lib
    assert lib.airjet_test_n_nozzles() == len(layout["nozzles"])
    assert lib.airjet_test_n_detectors() == len(layout["detectors"])
    x, y, axis = ctypes.c_double(), ctypes.c_double(), ctypes.c_int()
    for i, nz in enumerate(layout["nozzles"]):
        v = by_name[f"valve[{i + 1}]"]
        assert v.causality == "input" and v.type == "Integer" and int(v.min) == -1 and int(v.max) == 1
        m = re.search(r"at \(x, y\) = \(([\d.]+), ([\d.]+)\) mm, jet axis (\w)", v.description)
        assert (float(m[1]), float(m[2]), m[3]) == (nz["x"], nz["y"], nz["axis"])
        lib.airjet_test_nozzle(i, ctypes.byref(x), ctypes.byref(y), ctypes.byref(axis))
        assert (x.value, y.value) == pytest.approx((nz["x"] * 1e-3, nz["y"] * 1e-3), rel=1e-15)
        assert axis.value == (0 if nz["axis"] == "x" else 1)
    assert f"valve[{len(layout['nozzles']) + 1}]" not in by_name
    for j, det in enumerate(layout["detectors"]):
        v = by_name[f"sensor[{j + 1}]"]
        assert v.causality == "output" and v.type == "Boolean"
        lib.airjet_test_detector(j, ctypes.byref(x), ctypes.byref(y))
        assert (x.value, y.value) == pytest.approx((det["x"] * 1e-3, det["y"] * 1e-3), rel=1e-15)
    # the C variable table and the XML give each value reference the same name
    assert lib.airjet_test_n_variables() == len(md.modelVariables)
    for v in md.modelVariables:
        assert lib.airjet_test_variable_name(v.valueReference).decode() == v.name
    # the layout inside the FMU is the layout file
    with zipfile.ZipFile(fmu_path(layout_name)) as z:
        assert json.loads(z.read("resources/layout.json")) == layout


def test_parameter_defaults_reach_the_c_core(layout_name):
    """Every parameter's start value in the XML is the C default."""
    core = Core(layout_name)
    handle = core.lib.airjet_test_new()
    try:
        for v in core.md.modelVariables:
            if v.causality in ("parameter", "input"):
                expected = {"true": 1.0, "false": 0.0}.get(str(v.start).lower(), None)
                expected = float(v.start) if expected is None else expected
                assert core.lib.airjet_test_get(handle, v.valueReference) == expected, v.name
    finally:
        core.lib.airjet_test_free(handle)


def test_appendix_a_values_in_si(layout_name):
    md = read_model_description(str(fmu_path(layout_name)))
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter" and v.type == "Real"}
    assert start["m"] == 6.6e-6          # 6.6e-3 g
    assert start["J"] == 5e-11           # 0.05 g.mm2
    assert start["K"] * start["eta"] == pytest.approx(4.9775e-8)
    assert start["m"] / (start["K"] * start["eta"]) == pytest.approx(132.6, abs=0.1)  # "very weak" damping, s
    assert (start["Cx"], start["rho"], start["l"], start["R"]) == (1.11, 1.3, 0.25e-3, 1e-3)
    assert (start["v_jet"], start["c_jet"], start["v_counter"], start["c_counter"]) == (5.5, 3.38e-6, 1.0, 0.08e-6)
    assert (start["reach"], start["nozzle_opening"], start["failure_probability"]) == (5e-3, 1e-3, 0.05)


def test_shipped_sources_compile_with_plain_gcc_and_give_the_same_trajectory(tmp_path, layout_name):
    """A partner recompiles the FMU from its sources/ alone, with plain gcc and no flags of ours."""
    from fmpy import extract

    ident = f"AirJet{layout_name.capitalize()}"
    folder = tmp_path / "fmu"
    extract(str(fmu_path(layout_name)), str(folder))
    so = folder / "binaries" / "linux64" / f"{ident}.so"
    so.unlink()
    sources = sorted(str(p) for p in (folder / "sources").glob("*.c"))
    subprocess.run(["gcc", "-shared", "-fPIC", *sources, "-o", str(so), "-lm"], check=True,
                   capture_output=True)
    start = {"valve[1]": 1, "valve[2]": -1, "valve[5]": 1, "x0": 1.0e-3, "y0": 2.5e-3, "vy0": 0.01}
    shipped = simulate_fmu(str(fmu_path(layout_name)), start_values=start, output=["x", "y"])
    rebuilt = simulate_fmu(str(folder), start_values=start, output=["x", "y"])
    assert np.abs(rebuilt["y"] - rebuilt["y"][0]).max() > 1e-4  # the object moves
    assert np.allclose(rebuilt["x"], shipped["x"], rtol=1e-12, atol=0)
    assert np.allclose(rebuilt["y"], shipped["y"], rtol=1e-12, atol=0)


def test_guid_follows_the_content(tmp_path):
    """Rebuilding gives the same GUID and bytes of modelDescription.xml; changing the layout changes the GUID."""
    import importlib.util
    import sys

    sys.path.insert(0, str(ROOT / "fmu_build"))
    spec = importlib.util.spec_from_file_location("airjet_generate_v", ROOT / "fmu_build" / "generate.py")
    gen = importlib.util.module_from_spec(spec)
    sys.modules["airjet_generate_v"] = gen
    spec.loader.exec_module(gen)
    include = Path(__import__("fmpy").__file__).parent / "c-code"
    layout_path = ROOT / "fmu_build" / "layouts" / "strip.json"
    gen.generate(layout_path, tmp_path / "a", include)
    assert (tmp_path / "a" / "modelDescription.xml").read_bytes() == \
        (BUILD / "fmu" / "strip" / "modelDescription.xml").read_bytes()
    md = read_model_description(str(fmu_path("strip")))
    layout = json.loads(layout_path.read_text())
    assert gen._fingerprint(layout, gen.variables(layout)) == md.guid
    layout["nozzles"][0]["x"] = 0.6
    assert gen._fingerprint(layout, gen.variables(layout)) != md.guid
    assert md.version == gen.VERSION


def test_documentation_has_the_layout_picture_and_the_variables(layout_name):
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(fmu_path(layout_name)) as z:
        html = z.read("documentation/index.html").decode()
    svg = html[html.index("<svg"): html.index("</svg>") + 6]
    root = ET.fromstring(svg)
    ns = "{http://www.w3.org/2000/svg}"
    lay = json.loads((ROOT / "fmu_build" / "layouts" / f"{layout_name}.json").read_text())
    assert len(root.findall(f"{ns}line")) == len(lay["nozzles"])      # one jet axis per nozzle
    assert len(root.findall(f"{ns}circle")) == len(lay["detectors"])  # one dot per detector
    for text in ("MODEL.md", "eq. (1)", "valve[1]", "sensor[1]", "failure_probability"):
        assert text in html


def test_fmu_info_lists_identity_platforms_and_variables(capsys):
    from co_sim.cli import main

    assert main(["fmu-info", str(fmu_path("surface"))]) == 0
    out = capsys.readouterr().out
    md = read_model_description(str(fmu_path("surface")))
    assert md.guid in out and "platforms: linux64; sources included" in out
    assert "valve[1..96]: Integer" in out and "sensor[1..100]: Boolean" in out and "m: Real = 6.6e-06 kg" in out
    assert main(["fmu-info", "no-such.fmu"]) == 2


@pytest.mark.parametrize("layout", ["strip", "surface"])
def test_fmi3_model_description_names_only_fmi3_functions(layout):
    """The variable and log-category descriptions are shared with FMI 2.0; the FMI 3.0 XML names FMI 3.0's functions."""
    path = BUILD / "fmi3" / f"AirJet{layout.capitalize()}.fmu"
    with zipfile.ZipFile(path) as z:
        xml = z.read("modelDescription.xml").decode()
    assert "fmi2" not in xml
    assert 'description="Accepted and rejected integrator steps of each fmi3DoStep"' in xml
    assert "fmi3EnterInitializationMode's tolerance t tightens it" in xml
    assert "Most integrator steps one fmi3DoStep may take before it fails" in xml
    with zipfile.ZipFile(fmu_path(layout)) as z:  # the FMI 2.0 XML keeps FMI 2.0's names
        xml2 = z.read("modelDescription.xml").decode()
    assert "fmi2SetupExperiment's tolerance t tightens it" in xml2 and "fmi3" not in xml2
