"""The FMI Cross-Check tree of the plant FMUs (co_sim/interop/cross_check.py): fmpy's validator passes it, and fmpy
and libcosim reproduce each reference from its input table within the tolerance its _ref.opt states."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import run_libcosim
from fmpy import simulate_fmu
from fmpy.cross_check import validate_result
from fmpy.cross_check.validate_vendor_repo import read_csv
from fmpy.util import read_ref_opt_file

from co_sim.interop.cross_check import OUTPUTS, validate, write_cross_check


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    out = tmp_path_factory.mktemp("xc")
    return out, write_cross_check(out)


def test_the_tree_has_every_model_in_the_layout_and_passes_fmpys_validator(tree):
    out, written = tree
    rel = sorted(str(d.relative_to(out)) for d in written)
    assert len(rel) == 4 and all(r.startswith("fmus/") and "/cs/" in r and "/AirJet/" in r for r in rel)
    assert {r.split("/")[1] for r in rel} == {"2.0", "3.0"}
    for d in written:
        model = d.name
        for name in (f"{model}.fmu", f"{model}_in.csv", f"{model}_ref.csv", f"{model}_ref.opt", "ReadMe.md",
                     "LICENSE.txt"):
            assert (d / name).is_file(), (d, name)
    n_fmus, problems = validate(out)
    assert n_fmus >= 2 and problems == []


def _fmpy_result(d: Path):
    model = d.name
    inputs = read_csv(d / f"{model}_in.csv")
    opt = read_ref_opt_file(str(d / f"{model}_ref.opt"))
    return simulate_fmu(str(d / f"{model}.fmu"), start_time=opt["StartTime"], stop_time=opt["StopTime"],
                        step_size=opt["StepSize"], output_interval=opt["StepSize"], input=inputs,
                        output=list(OUTPUTS)), opt


def test_fmpy_reproduces_each_reference_from_its_inputs(tree):
    _, written = tree
    for d in written:
        result, opt = _fmpy_result(d)
        reference = read_csv(d / f"{d.name}_ref.csv")
        assert validate_result(result, reference, opt["StartTime"], opt["StopTime"]) is None, d
        moved = np.ptp(reference["y"])
        diff = max(np.abs(result[n] - reference[n]).max() for n in OUTPUTS)
        assert moved > 1e-3 and diff < 1e-9, (d, moved, diff)  # the same trajectory, not just within the band


def test_libcosim_reproduces_the_fmi2_references(tree):
    _, written = tree
    for d in (d for d in written if "/2.0/" in str(d)):
        model = d.name
        inputs = read_csv(d / f"{model}_in.csv")
        reference = read_csv(d / f"{model}_ref.csv")
        names = list(inputs.dtype.names[1:])
        valves = np.array([[int(inputs[n][k]) for n in names] for k in range(len(reference) - 1)])
        rows = run_libcosim(d / f"{model}.fmu", {}, valves, OUTPUTS)
        ref = np.array([[reference[n][k + 1] for n in OUTPUTS] for k in range(len(reference) - 1)])
        assert np.abs(rows - ref).max() < 1e-9, d
