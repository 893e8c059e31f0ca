"""Policy files of the wrong form are refused whole, with a message naming the field (no FMU needed)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from airjet_ctrl.learners import LearnerConfig, QLearners
from airjet_ctrl.tabular import PolicyFileError, TabularController, _checksum
from airjet_ctrl.tiles import stabilization_tiling


def _policy(tmp_path):
    tiling = stabilization_tiling()
    ctl = TabularController(QLearners(2, tiling.n_states, 3, LearnerConfig()), tiling, [0, 1, -1, 0], "y",
                            meta={"task": "stabilization"})
    path = tmp_path / "good.npz"
    ctl.save(path)
    return path


def _rewrite(path, out, meta_change=None, array_change=None):
    """A copy of a policy with its record or tables changed, and a matching checksum (so only the change is wrong)."""
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(str(data.pop("meta")))
    if array_change:
        array_change(data)
    if meta_change:
        meta = meta_change(meta)
    if isinstance(meta, dict):
        meta["checksum"] = _checksum(data)
    with open(out, "wb") as f:
        np.savez(f, meta=np.array(json.dumps(meta)), **data)
    return out


def _set(key, value):
    def change(meta):
        meta[key] = value
        return meta
    return change


def _drop_tiling_sizes(meta):
    del meta["tiling"]["sizes"]
    return meta


def _extra_config_field(meta):
    meta["config"]["kappa"] = 0.5
    return meta


def _nan_q(data):
    data["Q"] = np.full_like(data["Q"], np.nan)


def _two_d_agents(data):
    data["agent_of_nozzle"] = data["agent_of_nozzle"].reshape(2, 2)


CASES = [
    ("a record that is not a JSON object", lambda m: [1, 2], None,
     "the policy record is a list, expected a JSON object"),
    ("a config field of a newer version", _extra_config_field, None,
     "config field\\(s\\) kappa unknown to this AirJet"),
    ("a tiling without sizes", _drop_tiling_sizes, None, "the policy record has no field 'sizes'"),
    ("n_agents of the wrong type", _set("n_agents", "two"), None, "n_agents 'two', n_actions 3: expected a positive"),
    ("another action coding", _set("actions", [0, 1, 2]), None, r"action coding \[0, 1, 2\], expected \[-1, 0, 1\]"),
    ("features out of the known ones", _set("features", "z"), None, "features 'z', expected one of"),
    ("tables of NaN", None, _nan_q, "table Q holds 10086 non-finite value"),  # 2 agents x 1681 states x 3
    ("a 2-D agent map", None, _two_d_agents, "agent_of_nozzle: expected a 1-D integer array"),
    # sizes read from the file are held against the tables it holds before anything is allocated (10^12 agents
    # once asked numpy for 35.8 PiB)
    ("a record claiming 10^12 agents", _set("n_agents", 10**12), None,
     r"Q has shape \(2, 1681, 3\); the record's sizes \(n_agents 1000000000000"),
]


@pytest.mark.parametrize("case,meta_change,array_change,message", CASES, ids=[c[0] for c in CASES])
def test_a_policy_file_of_the_wrong_form_is_refused_with_the_field_named(tmp_path, case, meta_change, array_change,
                                                                         message):
    """A policy file whose record or tables have the wrong form: PolicyFileError naming the field, nothing loaded."""
    bad = _rewrite(_policy(tmp_path), tmp_path / "bad.npz", meta_change, array_change)
    with pytest.raises(PolicyFileError, match=message):
        TabularController.load(bad)


def test_the_good_policy_loads(tmp_path):
    ctl = TabularController.load(_policy(tmp_path))
    assert ctl.learners.Q.shape == (2, stabilization_tiling().n_states, 3) and ctl.meta["task"] == "stabilization"


def test_the_cli_refuses_a_nan_policy_in_one_line_before_making_its_folder(tmp_path):
    """`simulate --controller learned --policy` with NaN tables: one line, exit 2, no output folder."""
    bad = _rewrite(_policy(tmp_path), tmp_path / "nan.npz", None, _nan_q)
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "simulate", "--task", "stabilization", "--controller",
                        "learned", "--policy", str(bad), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2 and "non-finite" in r.stderr and r.stderr.strip().count("\n") == 0, r.stderr
    assert not (tmp_path / "o").exists()


def test_a_policy_file_given_as_a_checkpoint_is_refused_in_one_line(tmp_path):
    """`airjet train --resume` on a policy file copied in as DIR/checkpoint.npz: one line naming the file, exit 2."""
    out = tmp_path / "t"
    args = [sys.executable, "-m", "co_sim.cli", "train", "--task", "stabilization", "--trials", "2", "--seed", "1",
            "--no-progress", "--out", str(out)]
    assert subprocess.run(args, capture_output=True, text=True).returncode == 0
    (out / "checkpoint.npz").write_bytes((out / "policy.npz").read_bytes())
    r = subprocess.run([*args, "--resume"], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip().splitlines() == [f"airjet train: error: {out / 'checkpoint.npz'}: a policy file, not a "
                                             "checkpoint (it records no checkpoint_episode); train writes its "
                                             "checkpoint as DIR/checkpoint.npz: run without --resume"]


def test_every_task_s_reward_bound_holds_and_is_reached():
    """Task.reward_bound is the largest |reward| of the task's reward: over states drawn across its area (and
    beyond it), no reward exceeds it, and one reaches it."""
    from co_sim.core.plant import fmu_layout
    from co_sim.core.tasks import TASKS

    rng = np.random.default_rng(7)
    for task in TASKS.values():
        layout = fmu_layout(task.fmu)
        x0, x1, y0, y1 = layout.area
        s = np.zeros((20000, 6))
        s[:, 0] = rng.uniform(x0 - 2, x1 + 2, len(s))
        s[:, 1] = rng.uniform(y0 - 2, y1 + 2, len(s))
        s[:5000, 0] = task.x_target(layout) if hasattr(task, "x_target") else s[:5000, 0]
        prev = s.copy()
        prev[:, 1] -= rng.uniform(-0.5, 0.5, len(s))
        r = np.abs(task.reward(s, prev, layout))
        assert r.max() <= task.reward_bound and np.isclose(r.max(), task.reward_bound), (task.name, r.max())


@pytest.mark.parametrize("value", [1e30, -1e308, 1e4])
def test_a_q_table_beyond_what_the_rewards_can_produce_is_refused_with_the_bound(tmp_path, value):
    """A policy whose Q holds a finite value far beyond R / (1 - gamma) (forged, or a corrupted table with its checksum
    remade): refused by the command and by airjet check, with the value, the bound and why."""
    from co_sim.studies.files import why_refused

    ctl = TabularController(QLearners(10, stabilization_tiling().n_states, 3, LearnerConfig()), stabilization_tiling(),
                            np.arange(38) % 10, "y", meta={"task": "stabilization"})
    ctl.learners.Q.flat[3] = value
    ctl.save(tmp_path / "p.npz")
    why = why_refused(tmp_path / "p.npz")
    assert why is not None and f"table Q holds a value of {abs(value):.6g}" in why, why
    assert "rewards within +/- 1 with gamma = 0.9 and a start bias of 0 produce at most 10" in why, why
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "simulate", "--task", "stabilization", "--controller",
                        "learned", "--policy", str(tmp_path / "p.npz"), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "table Q holds a value" in r.stderr and not (tmp_path / "o").exists(), r.stderr


def test_trained_q_tables_stay_within_the_rewards_bound(tmp_path):
    """The values training produces (stabilization's Q-learning, conveying's biased Q(0.7)) lie within
    R / (1 - gamma) + bias itself, not only within the refusal's slack."""
    from airjet_ctrl.policies import load_policy
    from co_sim.core.tasks import TASKS

    for task, trials in (("stabilization", 40), ("conveying", 6)):
        out = tmp_path / task
        r = subprocess.run([sys.executable, "-m", "co_sim.cli", "train", "--task", task, "--trials", str(trials),
                            "--no-progress", "--out", str(out)], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        ctl = load_policy(out / "policy.npz", task=task, reward_bound=TASKS[task].reward_bound)
        gamma, bias = ctl.learners.config.gamma, ctl.meta["train_config"]["bias"]
        assert np.abs(ctl.learners.Q).max() <= TASKS[task].reward_bound / (1 - gamma) + bias
