"""The paper's open choices as named readings, and --param: applied to the FMU, recorded, refused when wrong."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import ROOT

from co_sim.core.errors import InputError
from co_sim.core.master import Simulation
from co_sim.core.tasks import get_task
from co_sim.studies.readings import DEFAULT_READING, READINGS, parse_params, record, resolve


@pytest.mark.parametrize("name", list(READINGS))
def test_each_reading_reaches_both_fmus(name):
    """The preset's values are the FMU's parameters in force, read back through fmi2GetReal."""
    reading = resolve(name)
    assert reading.parameters_in_force == {**READINGS[name].parameters, "numerics": 0}
    for task in ("stabilization", "conveying"):
        with Simulation(get_task(task), reading.parameters_in_force) as sim:
            sim.plant.reset()
            for k, v in reading.parameters.items():
                assert sim.plant.parameter(k) == pytest.approx(v, rel=0, abs=0)


def test_params_go_on_top_of_the_reading_and_reach_the_fmu():
    reading = resolve("strong-damping", ["K=0.275", "m=1e-5", "lock_y=true"])
    params = reading.parameters_in_force
    assert params == {"K": 0.275, "m": 1e-5, "lock_y": True, "numerics": 0}
    with Simulation(get_task("conveying"), params) as sim:
        sim.plant.reset()
        assert sim.plant.parameter("K") == 0.275 and sim.plant.parameter("m") == 1e-5
        assert sim.plant.parameter("lock_y") is True or sim.plant.parameter("lock_y") == 1
    rec = reading.record()
    assert rec == record(READINGS["strong-damping"], params)  # the preset's values, the parameters in force
    assert rec["reading"] == "strong-damping" and rec["reading_values"] == READINGS["strong-damping"].parameters
    assert rec["overrides"] == {"K": 0.275, "m": 1e-5, "lock_y": True}


def test_the_default_reading_is_the_fmus_own_start_value():
    """weak-damping is what the FMU does with no parameter given: nothing hidden in a second default."""
    with Simulation(get_task("stabilization")) as sim:
        sim.plant.reset()
        assert sim.plant.parameter("K") == READINGS[DEFAULT_READING].parameters["K"]


@pytest.mark.parametrize("items,message", [
    (["K"], "expected NAME=VALUE"),
    (["=3"], "expected NAME=VALUE"),
    (["K=abc"], "value 'abc' is not a number"),
    (["K=nan"], "expected a finite number"),
    (["K=1", "K=2"], "--param K: given twice"),
])
def test_malformed_params_are_refused(items, message):
    with pytest.raises(InputError, match=message):
        parse_params(items)


def test_an_unknown_reading_is_refused():
    with pytest.raises(InputError, match="--reading 'K-in-km': expected one of weak-damping, strong-damping"):
        resolve("K-in-km")


def test_simulate_records_the_reading_in_summary_json(tmp_path):
    out = tmp_path / "o"
    subprocess.run([sys.executable, "-m", "co_sim.cli", "simulate", "--task", "stabilization", "--controller", "pvf",
                    "--y0", "6", "--duration", "0.2", "--reading", "strong-damping", "--param", "m=7e-6",
                    "--out", str(out)], cwd=ROOT, check=True, capture_output=True)
    rec = json.loads((out / "summary.json").read_text())["reading"]
    assert rec == {"reading": "strong-damping", "reading_values": {"K": 2.75},
                   "fmu_parameters": {"K": 2.75, "m": 7e-6, "numerics": 0}, "overrides": {"m": 7e-6},
                   "choices": READINGS["strong-damping"].all_choices(), "choice_overrides": {}}


def test_a_checkpoint_of_other_fmu_parameters_is_refused_on_resume(tmp_path):
    from airjet_ctrl.tabular import PolicyFileError
    from co_sim.studies.training import TrainConfig, train

    task = get_task("stabilization")
    cfg = TrainConfig.paper("stabilization", trials=2, checkpoint_every=1)
    from co_sim.studies.readings import default_reading

    train(task, cfg, tmp_path, progress=False, reading=default_reading({"K": 2.75}))
    with pytest.raises(PolicyFileError, match="checkpoint of other FMU parameters"):
        train(task, cfg, tmp_path, resume=True, progress=False, reading=default_reading({"K": 2.75e-3}))


@pytest.mark.parametrize("params,choices,numerics", [
    (None, None, 0), (["numerics=1"], None, 1), (None, ["numerics=paper-ode45"], 1),
    (["numerics=0"], ["numerics=switch-located"], 0)])
def test_the_numerics_is_a_choice_that_reaches_the_fmu_and_the_record(params, choices, numerics):
    from co_sim.studies.readings import NUMERICS

    reading = resolve("strong-damping", params, choices)
    assert reading.parameters_in_force["numerics"] == numerics
    rec = reading.record()
    assert rec["choices"]["numerics"] == NUMERICS[numerics] and rec["fmu_parameters"]["numerics"] == numerics
    assert ("numerics" in rec["choice_overrides"]) == (numerics == 1) and "numerics" not in rec["overrides"]
    with Simulation(get_task("stabilization"), reading.parameters_in_force) as sim:
        sim.plant.reset()
        assert sim.plant.parameter("numerics") == numerics


@pytest.mark.parametrize("params,choices,message", [
    (["numerics=2"], None, r"--param numerics=2: expected 0 \(switch-located\) or 1 \(paper-ode45\)"),
    (["numerics=1"], ["numerics=switch-located"], "disagree: give one of them"),
    (None, ["numerics=ode45"], "--choice numerics='ode45': expected one of switch-located, paper-ode45")])
def test_a_wrong_numerics_is_refused_naming_it(params, choices, message):
    with pytest.raises(InputError, match=message):
        resolve(None, params, choices)


def test_a_checkpoint_of_other_numerics_is_refused_on_resume(tmp_path):
    """A checkpoint records its numerics (in its FMU parameters); a resume under the other is refused, naming
    both and the option that resumes it.  A checkpoint from before the choice (no numerics recorded) was
    trained under paper-ode45, the FMU's old default."""
    from airjet_ctrl.policies import load_policy
    from airjet_ctrl.tabular import PolicyFileError
    from co_sim.studies.readings import numerics_of
    from co_sim.studies.training import TrainConfig, read_checkpoint, train

    task = get_task("stabilization")
    cfg = TrainConfig.paper("stabilization", trials=2, checkpoint_every=1)
    train(task, cfg, tmp_path, progress=False, reading=resolve(None, None, ["numerics=paper-ode45"]))
    saved, _, _ = read_checkpoint(tmp_path / "checkpoint.npz")
    assert saved.meta["fmu_parameters"]["numerics"] == 1
    policy = load_policy(tmp_path / "policy.npz", learning=True)
    assert policy.meta["fmu_parameters"]["numerics"] == 1
    assert policy.meta["reading"]["choices"]["numerics"] == "paper-ode45"
    with pytest.raises(PolicyFileError, match="checkpoint trained under numerics paper-ode45, not switch-located; "
                                              "resume with --choice numerics=paper-ode45"):
        train(task, cfg, tmp_path, resume=True, progress=False, reading=resolve(None))
    assert numerics_of({"K": 2.75e-3}) == "paper-ode45"


def test_a_sweep_over_readings_and_fmu_parameters_records_them_and_applies_them(tmp_path):
    """Each row names its reading and fmu.* values, and equals the run with those FMU parameters."""
    import csv

    from co_sim.studies.sweep import load_sweep, run_parameters, run_setting, sweep

    cfg = tmp_path / "s.toml"
    cfg.write_text('[sweep]\ntask = "stabilization"\ncontroller = "q"\nepisodes = 2\n'
                   'reading = ["weak-damping", "strong-damping"]\nfmu.m = [6.6e-6, 9e-6]\n')
    runs, swept = load_sweep(cfg)
    assert swept == ["reading", "fmu.m"] and len(runs) == 4
    assert run_parameters(runs[1]) == {"K": 2.75e-3, "m": 9e-6}
    assert run_parameters(runs[2]) == {"K": 2.75, "m": 6.6e-6}
    rows = sweep(cfg, tmp_path / "o", jobs=1)
    table = list(csv.DictReader(open(tmp_path / "o" / "results.csv")))
    assert [(t["reading"], float(t["fmu.m"])) for t in table] == [(r["reading"], r["fmu.m"]) for r in runs]
    full = json.loads(table[2]["reading_values"])  # the row's reading in full: FMU parameters and choices
    assert full["parameters"] == {"K": 2.75, "m": 6.6e-6} and \
        full["choices"] == READINGS["strong-damping"].all_choices()
    assert [r["mean_return"] for r in rows] == [run_setting(r)["mean_return"] for r in runs]
    assert len({r["steps"] for r in rows}) > 1  # the readings and masses change the runs
