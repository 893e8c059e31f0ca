"""The co-simulation master, the tasks, the metrics and the classical controllers on the paper's tasks."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, fmu_path
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from airjet_ctrl import Controller, scratch
from co_sim.core.controllers import make_controller
from co_sim.core.master import Episode, Simulation
from co_sim.core.metrics import conveying_metrics, stabilization_metrics
from co_sim.core.tasks import get_task

SPEEDS = (-10, -20, -30, -40, -50)


# --- tasks: rewards and ends worked out by hand --------------------------------------

@pytest.fixture(scope="module")
def surface_layout():
    with Simulation(get_task("conveying")) as sim:
        return sim.layout


@pytest.fixture(scope="module")
def strip_layout():
    with Simulation(get_task("stabilization")) as sim:
        return sim.layout


def test_stabilization_reward_eq12(strip_layout):
    task = get_task("stabilization")
    s = lambda y: np.array([1.0, y, 0, 0, 0, 0])  # noqa: E731
    assert task.reward(s(9.9), s(9.1), strip_layout) == 1.0     # both within rho = 0.5 mm
    assert task.reward(s(10.1), s(9.6), strip_layout) == 0.0    # y_k outside
    assert task.reward(s(9.6), s(8.9), strip_layout) == 0.0     # y_{k-1} outside
    assert task.reward(s(19.01), s(18.9), strip_layout) == -1.0  # left the strip
    assert task.terminated(s(-0.01), strip_layout) and not task.terminated(s(0.5), strip_layout)


def test_conveying_reward_eq13_and_success(surface_layout):
    task = get_task("conveying")
    s = lambda x, y: np.array([x, y, 0, 0, 0, 0])  # noqa: E731
    assert task.reward(s(8.5, 15.2), s(8.4, 14.8), surface_layout) == pytest.approx(10 * math.exp(-0.5))
    assert task.reward(s(-0.1, 7), s(0.1, 7), surface_layout) == -3.0
    assert task.reward(s(7, -0.1), s(7, 0.1), surface_layout) == -3.0
    assert task.reward(s(7, 7), s(7, 6.9), surface_layout) == 0.0
    # crossing point interpolated on the segment: from (9, 14.5) to (11, 15.5) it crosses at x = 10
    assert task.crossing_point(s(11, 15.5), s(9, 14.5), surface_layout) == pytest.approx(10.0)
    assert task.success(s(11, 15.5), s(9, 14.5), surface_layout)        # 10 is within 7.5 +/- 2.5
    assert not task.success(s(11.2, 15.5), s(9.2, 14.5), surface_layout)
    local = get_task("conveying-local")
    start = local.start(surface_layout, np.random.default_rng(0))
    assert start == {"x0": 7.5e-3, "y0": 7.5e-3, "vx0": -1e-3, "vy0": 0.0}


def test_task_start_draws_are_seeded_and_in_range(strip_layout, surface_layout):
    st, cv = get_task("stabilization"), get_task("conveying")
    y0 = [st.start(strip_layout, np.random.default_rng(s))["y0"] for s in range(50)]
    assert min(y0) >= 3e-3 and max(y0) <= 15e-3 and len(set(y0)) == 50
    assert st.start(strip_layout, np.random.default_rng(3)) == st.start(strip_layout, np.random.default_rng(3))
    vx = [cv.start(surface_layout, np.random.default_rng(s))["vx0"] for s in range(50)]
    assert min(vx) >= -50e-3 and max(vx) <= -10e-3
    with pytest.raises(ValueError, match="unknown start value"):
        st.start(strip_layout, np.random.default_rng(0), vx0=3)
    with pytest.raises(ValueError, match="unknown task 'nope'"):
        get_task("nope")


# --- metrics on a synthetic run --------------------------------------------------------

def test_stabilization_metrics_hand_made():
    t = np.arange(0, 4.001, 0.01)
    y = np.where(t < 0.5, 5.0, 9.5 + 0.05 * np.sin(20 * t))
    y = np.where((t >= 2.0) & (t < 2.3), 9.9, y)  # a perturbation at 2 s, back after 0.3 s
    ep = Episode(t, np.c_[np.ones_like(t), y, np.zeros((len(t), 4))], np.zeros((len(t) - 1, 1), np.int8),
                 np.zeros(len(t) - 1), False, True, None, None)
    m = stabilization_metrics(ep, 9.5, 0.1, [0, 2])
    assert m["settling_time"] == pytest.approx(0.5)
    assert m["recovery_times"] == [pytest.approx(0.3)]
    assert m["oscillation_range"] == pytest.approx(0.1, abs=2e-3)
    assert m["steady_error"] < 0.01


# --- the master against fmpy by hand ----------------------------------------------------

class Scripted(Controller):
    """Replays a fixed list of valve patterns."""

    def __init__(self, patterns):
        self.patterns, self.k, self.n_nozzles = patterns, 0, patterns.shape[1]

    def reset(self, rng=None):
        self.k = 0

    def act(self, obs):
        a = self.patterns[self.k % len(self.patterns)]
        self.k += 1
        return a


def test_master_reproduces_fmpy_by_hand():
    task = get_task("conveying")
    patterns = np.random.default_rng(4).integers(-1, 2, (60, 96)).astype(np.int8)
    with Simulation(task) as sim:
        ep = sim.run(Scripted(patterns), rng=np.random.default_rng(9), start={"vx0": -20}, duration=0.6)
        start = ep.start
    md = read_model_description(str(fmu_path("surface")))
    from fmpy import extract

    folder = extract(str(fmu_path("surface")), unzipdir=scratch.folder("master"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="by-hand")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([vr[k] for k in ("x0", "y0", "vx0", "vy0")], [start[k] for k in ("x0", "y0", "vx0", "vy0")])
    fmu.setInteger([vr["seed"]], [start["seed"]])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    valves = [vr[f"valve[{i + 1}]"] for i in range(96)]
    rows = []
    for k in range(len(ep.t) - 1):  # time kept on the period grid t_k = k T, as the master keeps it
        fmu.setInteger(valves, patterns[k].tolist())
        fmu.doStep(k * 0.01, (k + 1) * 0.01 - k * 0.01)
        rows.append(fmu.getReal([vr["x"], vr["y"], vr["vx"], vr["vy"]]))
    fmu.terminate()
    fmu.freeInstance()
    by_hand = np.array(rows) * 1e3
    assert len(rows) > 10
    assert np.array_equal(ep.state[1:, [0, 1, 3, 4]], by_hand)


def test_state_restore_gives_the_same_episode_twice():
    task = get_task("stabilization")
    with Simulation(task) as sim:
        ctl = make_controller("pvf", sim)
        a = sim.run(ctl, rng=np.random.default_rng(5), duration=2.0, perturbations=sim.perturbations([0.5]))
        assert len(sim._snapshots) == 1
        b = sim.run(ctl, rng=np.random.default_rng(5), duration=2.0, perturbations=sim.perturbations([0.5]))
        assert len(sim._snapshots) == 1  # the second run restored the saved state
        c = sim.run(ctl, rng=np.random.default_rng(6), duration=2.0)
    assert np.array_equal(a.state, b.state) and np.array_equal(a.reward, b.reward)
    assert not np.array_equal(a.state[:5], c.state[:5])


# --- the classical controllers on the paper's tasks -------------------------------------

@pytest.fixture(scope="module")
def stabilization_runs():
    task = get_task("stabilization")
    with Simulation(task) as sim:
        pvf = sim.run(make_controller("pvf", sim), rng=np.random.default_rng(1), start={"y0": 6.0}, duration=15.0,
                      perturbations=sim.perturbations([0, 5, 10]))
        dvf = sim.run(make_controller("dvf", sim), rng=np.random.default_rng(1), start={"y0": 6.0}, duration=6.0,
                      perturbations=sim.perturbations([0, 2, 4]))
    return {"pvf": stabilization_metrics(pvf, 9.5, 0.1, [0, 5, 10]),
            "dvf": stabilization_metrics(dvf, 9.5, 0.1, [0, 2, 4])}


def test_static_field_stabilization_is_oscillatory_like_figure_6(stabilization_runs):
    m = stabilization_runs["pvf"]
    print(f"\nstatic PVF on stabilization: {m}")
    assert not m["left_area"]
    assert m["oscillation_range"] > 0.5  # very oscillatory
    assert math.isinf(m["settling_time"])  # never stays within +/- 0.1 mm
    # after the push at 5 s it swings around another point than the target (figure 6's "another stable position")
    assert m["other_equilibrium"] and m["steady_error"] > 0.5


def test_dynamic_field_stabilization_settles_and_rejects_perturbations(stabilization_runs):
    m = stabilization_runs["dvf"]
    print(f"\ndynamic VF on stabilization: {m}")
    assert m["settling_time"] <= 0.5
    assert len(m["recovery_times"]) == 2 and max(m["recovery_times"]) <= 0.5
    assert m["oscillation_range"] < 0.1 and m["steady_error"] < 0.05
    assert not m["other_equilibrium"]


@pytest.fixture(scope="module")
def conveying_runs():
    task = get_task("conveying")
    out = {}
    with Simulation(task) as sim:
        for kind in ("pvf", "dvf"):
            ctl = make_controller(kind, sim)
            out[kind] = {v: conveying_metrics(sim.run(ctl, rng=np.random.default_rng([1, k]), start={"vx0": v}))
                         for k, v in enumerate(SPEEDS)}
    return out


def test_static_field_conveying_fails_for_some_speed_like_figure_8(conveying_runs):
    m = conveying_runs["pvf"]
    print("\nstatic PVF on conveying: " + ", ".join(f"{v}: {r['exit']} {r['crossing_x']}" for v, r in m.items()))
    assert sum(not r["success"] for r in m.values()) >= 1


def test_dynamic_field_conveying(conveying_runs):
    m = conveying_runs["dvf"]
    print("\ndynamic VF on conveying: " + ", ".join(f"{v}: {r['exit']} {r['crossing_x']}" for v, r in m.items()))
    ok = [v for v, r in m.items() if r["success"]]
    # four of the five speeds; -50 mm/s is beyond the braking the south rows can give (see the closing note)
    assert set(ok) >= {-10, -20, -30, -40}
    assert all(m[v]["crossing_error"] < 0.5 for v in ok)


# --- CLI and examples -------------------------------------------------------------------

def test_cli_simulate_writes_the_outputs(tmp_path):
    from co_sim.cli import main

    assert main(["simulate", "--task", "stabilization", "--controller", "dvf", "--y0", "6", "--duration", "1",
                 "--perturb", "0.5", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    (run,) = summary["runs"].values()
    assert run["metrics"]["settling_time"] < 0.5 and summary["seed"] == 1
    assert (tmp_path / "stabilization_dvf.png").stat().st_size > 10_000
    lines = (tmp_path / "trajectory.csv").read_text().splitlines()
    assert len(lines) == 1 + 101 and lines[1].split(",")[-1].count("0") + lines[1].count("+") > 0
    # nothing is overwritten without --force
    assert main(["simulate", "--task", "stabilization", "--controller", "pvf", "--duration", "1",
                 "--out", str(tmp_path)]) == 2


@pytest.mark.parametrize("argv,message", [
    (["--task", "juggling", "--controller", "pvf"], "invalid choice: 'juggling'"),
    (["--task", "conveying", "--controller", "pvf", "--vx0", "fast"], "expected comma-separated numbers"),
    (["--task", "conveying", "--controller", "pvf", "--duration", "-2"], "--duration -2.0: expected seconds"),
    (["--task", "stabilization", "--controller", "pvf", "--vx0", "-3"], "regulates y only"),
    (["--task", "stabilization", "--controller", "pvf", "--y0", "30"], "--y0 30.0: expected a position"),
])
def test_cli_simulate_bad_values_one_line_exit_2(tmp_path, argv, message):
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "simulate", *argv, "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and r.stderr.strip().count("\n") == 0
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("script", ["run_builtin.py", "custom_controller.py"])
def test_examples_run(tmp_path, script):
    r = subprocess.run([sys.executable, str(ROOT / "examples" / script), str(tmp_path)], capture_output=True,
                       text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "final y" in r.stdout
