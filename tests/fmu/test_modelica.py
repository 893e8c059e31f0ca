"""The Modelica package: its structure, its generated layouts, and the cross-check against the FMU."""

from __future__ import annotations

import re

import numpy as np
import pytest
import rumoca
from conftest import ROOT, fmu_path
from fmpy import read_model_description

from co_sim.interop.modelica_check import MODELICA_ROOT, SCENARIOS, format_table, run_scenario

PACKAGE = MODELICA_ROOT / "AirJet"
GENERATE = ROOT / "fmu_build" / "generate.py"


@pytest.fixture(scope="module")
def session():
    return rumoca.Session(roots=[str(MODELICA_ROOT.resolve())])


@pytest.fixture(scope="module")
def results(session):
    """The surface's scenarios, run once for the module (the strip's, the longest rumoca run, has its own
    file, tests/fmu/test_modelica_strip.py, so that the two run on two cores)."""
    return {name: run_scenario(name, session=session) for name in SCENARIOS if SCENARIOS[name].fmu == "surface"}


def check_agreement(r) -> None:
    """The Modelica run and the FMU's of one scenario agree within the scenario table's limits."""
    print(f"\n{format_table([r])}")
    assert r.travel > 1e-3  # the scenario does move the object
    # the limits are the scenario table's (co_sim/interop/modelica_check.py, about 10x the measured differences)
    limits = SCENARIOS[r.name]
    assert r.max_position_difference <= limits.max_position_difference
    assert r.max_angle_difference <= limits.max_angle_difference
    assert r.within_limits


@pytest.mark.parametrize("name", [n for n, s in SCENARIOS.items() if s.fmu == "surface"])
def test_modelica_and_fmu_agree(results, name):
    check_agreement(results[name])


def test_counter_jet_bounce_really_bounces(results):
    r = results["CounterJetBounce"]
    vx = np.gradient(r.modelica[:, 0], r.time)
    assert vx[0] > 0 and vx[-1] < 0  # drifts east, comes back west
    assert r.modelica[:, 0].max() < 6.75e-3 - 1e-3  # never reaches over the nozzle


@pytest.mark.parametrize("top,fmu", [("Surface", "surface"), ("Strip", "strip")])
def test_top_level_model_is_causal_with_the_fmu_interface_and_defaults(tmp_path, session, top, fmu):
    # rumoca 0.10 mis-counts equations when a package class with inputs is the root model,
    # so it is compiled through a one-line wrapper (as an FMU export would instantiate it)
    wrapper = tmp_path / f"Export{top}.mo"
    wrapper.write_text(f"model Export{top}\n  extends AirJet.{top};\nend Export{top};\n")
    model = session.load(str(wrapper), model=f"Export{top}")
    info = model.structure()
    assert info.is_balanced and info.n_states == 6
    assert set(model.inputs.names) == {"valve", "disturbance_fx", "disturbance_fy"}
    md = read_model_description(str(fmu_path(fmu)))
    fmu_params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    shared = 0
    for name in model.parameters.names:
        if name in fmu_params:
            start = fmu_params[name].start
            expected = {"true": True, "false": False}.get(str(start).lower(), None)
            value = model.parameters[name].value
            if expected is None:
                assert float(value) == float(start), name
            else:
                assert bool(value) == expected, name
            shared += 1
    # every physical parameter, initial state and lock of the FMU exists in Modelica
    modelica_only_missing = set(fmu_params) - set(model.parameters.names)
    assert modelica_only_missing == {"failure_probability", "failure_period", "seed", "gain_dispersion",
                                     "numerics", "position_tolerance", "rtol", "atol", "max_steps"}
    assert shared == len(fmu_params) - 9


def test_generated_layout_files_are_up_to_date():
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location("airjet_generate", GENERATE)
    gen = importlib.util.module_from_spec(spec)
    sys.modules["airjet_generate"] = gen
    spec.loader.exec_module(gen)
    import json

    for layout_path in sorted((ROOT / "fmu_build" / "layouts").glob("*.json")):
        for rel, text in gen.modelica_files(json.loads(layout_path.read_text())).items():
            assert (PACKAGE / rel).read_text() == text, f"{rel} is stale: run python fmu_build/generate.py"


def _mo_files():
    return sorted(PACKAGE.rglob("*.mo"))


def test_package_follows_the_msl_layout():
    for folder in [PACKAGE, *[p for p in PACKAGE.rglob("*") if p.is_dir()]]:
        order = (folder / "package.order").read_text().split()
        entries = {p.stem for p in folder.glob("*.mo") if p.name != "package.mo"} | \
                  {p.name for p in folder.iterdir() if p.is_dir()}
        assert entries <= set(order), folder  # every class file and sub-package is ordered
        assert len(order) == len(set(order)), folder
    for path in _mo_files():
        text = path.read_text()
        within = path.parent.relative_to(MODELICA_ROOT).as_posix().replace("/", ".")
        expected = "within;" if path == PACKAGE / "package.mo" else \
            f"within {within if path.name != 'package.mo' else within.rsplit('.', 1)[0]};"
        assert text.startswith(expected), (path, expected)
        assert "Documentation(info=" in text, path


def test_every_parameter_and_variable_has_a_description():
    decl = re.compile(r'^\s*(?:parameter|input|output|constant)?\s*(?:Units\.\w+|Real|Integer|Boolean)\b'
                      r'(?:[^;"]|"[^"]*")*;', re.M)
    checked = 0
    for path in _mo_files():
        for match in decl.finditer(path.read_text()):
            line = match.group(0)
            if "constant Real pi" in line:
                continue
            assert re.search(r'"[^"]+"\s*;\s*$', line), f"{path.name}: {line.strip()}"
            checked += 1
    assert checked > 100  # the parameters, inputs, outputs, function arguments and locals


def test_examples_have_experiment_annotations():
    for path in (PACKAGE / "Examples").glob("*.mo"):
        if path.name != "package.mo":
            assert re.search(r"experiment\(StopTime=[\d.]+, Interval=[\d.]+\)", path.read_text()), path
