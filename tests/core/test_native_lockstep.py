"""The learning lockstep in C (co_sim.core.lockstep) against BatchSimulation's Python loop, bit for bit.

Each case runs the same runs of episodes twice on one BatchSimulation, with the learners on
the C path both times: once through the C lockstep, once through the Python loop (the
reference).  Every episode (states, valves, rewards, ends, success, crossing) and every
table must be equal to the bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from airjet_ctrl.randomness import episode_key
from co_sim import BatchSimulation, TrainConfig, get_task, make_learning_controller, make_local_controller
from co_sim.core.batch import ControllerGroup


def _episodes_equal(a, b) -> None:
    assert len(a) == len(b)
    for run_a, run_b in zip(a, b):
        assert len(run_a) == len(run_b)
        for ea, eb in zip(run_a, run_b):
            assert ea.state.tobytes() == eb.state.tobytes()
            assert ea.valves.tobytes() == eb.valves.tobytes()
            assert ea.reward.tobytes() == eb.reward.tobytes()
            assert (ea.terminated, ea.truncated, ea.success, ea.crossing_x, ea.start) == \
                   (eb.terminated, eb.truncated, eb.success, eb.crossing_x, eb.start)


def _tables(ctl) -> list[bytes]:
    parts = getattr(ctl, "controllers", [ctl])
    return [np.asarray(v).tobytes() for c in parts for v in c.learners.state_dict().values()]


def _twice(task_name, make, R, episodes, delay=0, duration=None):
    task = get_task(task_name)
    keys = [[episode_key(3, r, e) for e in range(episodes)] for r in range(R)]
    out = {}
    with BatchSimulation(task, R, command_delay=delay) as sim:
        for loop in ("c", "python"):
            sim.native_loop = loop == "c"
            ctl = make(sim)
            res = sim.run(ctl, keys, learn=True, keep="episode", duration=duration)
            assert sim.last_loop == loop
            out[loop] = (res, _tables(ctl))
    _episodes_equal(out["c"][0], out["python"][0])
    assert out["c"][1] == out["python"][1]
    return out["c"][0]


@pytest.mark.parametrize("delay, duration", [(0, 1.2), (1, 0.8)])
def test_the_table1_group_runs_the_same_in_c_as_in_python(delay, duration):
    def make(sim):
        return ControllerGroup([make_local_controller(a, sim.layout, n_runs=n, choices={"command_delay": delay})
                                for a, n in (("q", 2), ("hysteretic", 1), ("soan", 2))])

    res = _twice("conveying-local", make, 5, 4, delay=delay, duration=duration)
    ends = [(e.terminated, e.truncated) for run in res for e in run]
    assert (True, False) in ends and (False, True) in ends, ends  # both kinds of end were met


def test_broadcast_q_lambda_with_bias_runs_the_same_in_c_as_in_python():
    cfg = TrainConfig.paper("conveying", trials=3)
    _twice("conveying", lambda sim: make_learning_controller(cfg, sim, n_runs=3), 3, 3, duration=2.0)


def test_stabilization_q_learning_runs_the_same_in_c_as_in_python():
    cfg = TrainConfig.paper("stabilization", trials=4)
    res = _twice("stabilization", lambda sim: make_learning_controller(cfg, sim, n_runs=4), 4, 4, duration=1.5)
    assert any(float(e.reward.sum()) != 0 for run in res for e in run)


def test_a_controller_on_the_python_path_runs_the_python_loop():
    task = get_task("conveying-local")
    with BatchSimulation(task, 2) as sim:
        ctl = make_local_controller("q", sim.layout, n_runs=2, path="python")
        sim.run(ctl, [[episode_key(1, r)] for r in range(2)], learn=True, duration=0.2)
        assert sim.last_loop == "python"


SWEEP = """
[sweep]
task = "conveying-local"
episodes = 3
seed = 2

[[run]]
controller = "soan"
seed = 1
[[run]]
controller = "soan"
seed = 3
[[run]]
controller = "hysteretic"
[[run]]
controller = "qlambda"
task = "conveying"
episodes = 2
"""


def test_a_sweep_gives_the_same_rows_on_both_paths(tmp_path, monkeypatch):
    """The study's and sweep's rows do not depend on the learner path (the C one is the default)."""
    from co_sim.studies.sweep import read_results, sweep

    cfg = tmp_path / "s.toml"
    cfg.write_text(SWEEP)
    rows = {}
    for path in ("python", "c"):
        monkeypatch.setenv("AIRJET_LEARNER_PATH", path)
        sweep(cfg, tmp_path / path, jobs=1, formats=("csv",), progress=False)
        rows[path] = read_results(tmp_path / path / "results.csv")
    assert [r["learner_path"] for r in rows["python"]] == ["python"] * 4
    assert [r["learner_path"] for r in rows["c"]] == ["c"] * 4
    drop = {"wall_s", "steps_per_s", "attempts", "learner_path"}
    strip = [{k: v for k, v in r.items() if k not in drop} for r in rows["python"]]
    assert strip == [{k: v for k, v in r.items() if k not in drop} for r in rows["c"]]
    assert len(strip) == 4 and all(r["status"] == "ok" for r in strip)
