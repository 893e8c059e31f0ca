"""Semi-decentralized learning: tile coding, the learners' updates, bias, determinism, learnability, policies."""

from __future__ import annotations

import json

import numpy as np
import pytest

from airjet_ctrl.learners import LearnerConfig, QLearners, WatkinsQLambda, field_bias
from airjet_ctrl.randomness import CounterStream, episode_key
from airjet_ctrl.tabular import PolicyFileError, TabularController
from airjet_ctrl.tiles import TileCoding, conveying_tiling, stabilization_tiling
from co_sim.core.master import Simulation
from co_sim.core.tasks import get_task
from co_sim.studies.training import TrainConfig, make_learning_controller, train, train_batch

# --- tile coding -----------------------------------------------------------------------

def test_stabilization_tiles_pinned():
    t = stabilization_tiling()
    assert t.sizes == (41, 41) and t.n_states == 1681
    # y = 9.5 mm: cell floor(9.5 / 19 * 41) = 20; dy = 0.2 mm: floor((0.2 + 0.6) / 1.2 * 41) = 27
    assert t.cells([9.5, 0.2]) == (20, 27)
    assert t.index([9.5, 0.2]) == 20 * 41 + 27
    assert t.cells([-3.0, 5.0]) == (0, 40)  # clipped into the edge cells


def test_conveying_tiles_pinned():
    t = conveying_tiling()
    assert t.sizes == (13, 13, 9, 9) and t.n_states == 13689
    # (7.5, 1.5) mm, moving -0.3 mm per period along x: cells (6, 1, 2, 4)
    assert t.cells([7.5, 1.5, -0.3, 0.0]) == (6, 1, 2, 4)
    assert t.index([7.5, 1.5, -0.3, 0.0]) == ((6 * 13 + 1) * 9 + 2) * 9 + 4


def test_tiling_round_trip_and_checks():
    t = conveying_tiling()
    assert TileCoding.from_dict(json.loads(json.dumps(t.to_dict()))) == t
    with pytest.raises(ValueError, match="high > low"):
        TileCoding(("a",), (1.0,), (0.0,), (4,))


# --- the learners' updates -------------------------------------------------------------

def chain_mdp():
    """5 states in a row, actions left/right, reward 1 on reaching state 4 (terminal)."""
    def step(s, a):
        s2 = max(0, s - 1) if a == 0 else s + 1
        return s2, (1.0 if s2 == 4 else 0.0), s2 == 4
    return step


def test_q_learning_converges_to_value_iteration_on_a_chain():
    step, gamma = chain_mdp(), 0.9
    q_star = np.zeros((5, 2))
    for _ in range(200):
        for s in range(4):
            for a in range(2):
                s2, r, done = step(s, a)
                q_star[s, a] = r + (0 if done else gamma * q_star[s2].max())
    learners = QLearners(3, 5, 2, LearnerConfig(alpha=0.5, gamma=gamma, epsilon=1.0))
    rng = np.random.default_rng(0)
    for _ in range(3000):
        s = np.full(3, rng.integers(0, 4))
        a = rng.integers(0, 2, 3)
        for i in range(3):  # each agent has its own transition (independent tables)
            s2, r, done = step(int(s[i]), int(a[i]))
            one = QLearners(1, 5, 2, learners.config, learners.Q[i:i + 1])
            one.update(s[i:i + 1], a[i:i + 1], r, np.array([s2]), gamma, done)
            learners.Q[i] = one.Q[0]
    assert np.abs(learners.Q[:, :4] - q_star[:4]).max() < 1e-6


def dense_watkins(Q, transitions, cfg):
    """Textbook Watkins Q(lambda) with a full trace table per agent (Sutton and Barto, figure 7.14)."""
    Q = Q.copy()
    e = np.zeros_like(Q)
    agents = np.arange(Q.shape[0])
    for s, a, r, s2, explored, terminal in transitions:
        target = r + (0 if terminal else cfg.gamma * Q[agents, s2].max(axis=1))
        delta = target - Q[agents, s, a]
        e[agents, s, a] += 1
        Q += cfg.alpha * delta[:, None, None] * e
        if terminal:
            e[:] = 0
        else:
            e *= cfg.gamma * cfg.lam
            e[explored] = 0
            e[e < 0] = 0
    return Q


def random_transitions(n_agents, n_states, n_actions, n, rng, terminal_every=37):
    out = []
    for k in range(n):
        s, s2 = rng.integers(0, n_states, (2, n_agents))
        out.append((s, rng.integers(0, n_actions, n_agents), float(rng.normal()), s2,
                    rng.random(n_agents) < 0.1, (k + 1) % terminal_every == 0))
    return out


def test_sparse_watkins_equals_the_dense_reference():
    rng = np.random.default_rng(1)
    cfg = LearnerConfig(alpha=0.1, gamma=0.9, lam=0.7, trace_threshold=1e-12)
    q0 = rng.normal(size=(4, 6, 3))
    transitions = random_transitions(4, 6, 3, 400, rng)
    sparse = WatkinsQLambda(4, 6, 3, cfg, q0)
    for s, a, r, s2, explored, terminal in transitions:
        sparse.update(s, a, r, s2, cfg.gamma, terminal, explored)
    dense = dense_watkins(q0, transitions, cfg)
    assert np.abs(sparse.Q - dense).max() <= 1e-12
    assert sparse.live_traces <= 80  # pruned: (log 1e-12 / log 0.63) ~ 60 pairs at most


def test_default_threshold_keeps_few_traces_and_stays_close():
    rng = np.random.default_rng(2)
    cfg = LearnerConfig(alpha=0.1, gamma=0.9, lam=0.7)  # threshold 1e-3
    q0 = rng.normal(size=(2, 5, 3))
    transitions = random_transitions(2, 5, 3, 300, rng)
    sparse = WatkinsQLambda(2, 5, 3, cfg, q0)
    worst = 0
    for s, a, r, s2, explored, terminal in transitions:
        sparse.update(s, a, r, s2, cfg.gamma, terminal, explored)
        worst = max(worst, sparse.live_traces)
    assert worst <= 17
    assert np.abs(sparse.Q - dense_watkins(q0, transitions, cfg)).max() < 1e-2


def test_lambda_zero_equals_q_learning():
    rng = np.random.default_rng(3)
    q0 = rng.normal(size=(3, 8, 3))
    transitions = random_transitions(3, 8, 3, 300, rng)
    cfg = LearnerConfig(lam=0.0)
    q, w = QLearners(3, 8, 3, cfg, q0), WatkinsQLambda(3, 8, 3, cfg, q0)
    for s, a, r, s2, explored, terminal in transitions:
        q.update(s, a, r, s2, cfg.gamma, terminal, explored)
        w.update(s, a, r, s2, cfg.gamma, terminal, explored)
    assert np.array_equal(q.Q, w.Q)


def test_bias_makes_the_greedy_policy_the_field_and_learning_can_overturn_it():
    field_actions = np.array([2, 0, 1, 2])
    learners = QLearners(4, 10, 3, LearnerConfig(), field_bias(field_actions, 10, 3, bias=1.0))
    rng = np.random.default_rng(0)
    for s in range(10):
        a, explored = learners.choose(np.full(4, s), rng, epsilon=0.0)
        assert a.tolist() == field_actions.tolist() and not explored.any()
    # punish agent 0's field action in state 3 until another action wins there
    for _ in range(40):
        learners.update(np.full(4, 3), field_actions, -1.0, np.full(4, 3), 0.9, True,
                        mask=np.array([True, False, False, False]))
    a, _ = learners.choose(np.full(4, 3), rng, epsilon=0.0)
    assert a[0] != 2                         # learning overturned agent 0's bias in state 3
    assert a.tolist()[1:] == [0, 1, 2]       # the others still follow the field there
    a, _ = learners.choose(np.full(4, 4), rng, epsilon=0.0)
    assert a.tolist() == field_actions.tolist()  # and agent 0 still does in the other states


def test_config_checks():
    with pytest.raises(ValueError, match=r"gamma = 1.0: expected a value in \[0, 1\["):
        LearnerConfig(gamma=1.0)
    with pytest.raises(ValueError, match="alpha = 0"):
        LearnerConfig(alpha=0)


# --- through the plant -----------------------------------------------------------------

def short(task="stabilization", trials=8, seed=3, **kw):
    return TrainConfig.paper(task, trials=trials, seed=seed, checkpoint_every=4, **kw)


def test_same_seed_gives_bit_identical_tables(tmp_path):
    task = get_task("stabilization")
    a = train(task, short(), tmp_path / "a", progress=False)
    b = train(task, short(), tmp_path / "b", progress=False)
    c = train(task, short(seed=4), tmp_path / "c", progress=False)
    assert np.array_equal(a.controller.learners.Q, b.controller.learners.Q)
    assert not np.array_equal(a.controller.learners.Q, c.controller.learners.Q)
    assert np.count_nonzero(a.controller.learners.Q) > 50


def _greedy_returns(sim, ctl, starts):
    ctl.learning = False
    return [sim.run(ctl, rng=CounterStream(episode_key(9, k)), start={"y0": y0}, duration=3.0).total_reward
            for k, y0 in enumerate(starts)]


def test_short_training_beats_the_untrained_policy_on_stabilization(tmp_path):
    """80 trials of Q-learning, 8 seeds in one batch, against the untrained tables, greedy, on 10 starts of 3 s.

    A learning result is a distribution: measured here, the untrained tables score 4.8 and the
    8 seeds 41.9, 16.9, 13.5, 7.1, 36.2, 9.4, 35.7, 4.4 (median 15.2); the test asks for a
    median at least 8 above the untrained and 6 of 8 seeds above it.
    """
    task = get_task("stabilization")
    cfgs = [short(trials=80, seed=s) for s in range(1, 9)]
    results = train_batch(task, cfgs, [tmp_path / str(c.seed) for c in cfgs], progress=False)
    starts = np.linspace(4, 14, 10)
    with Simulation(task) as sim:
        before = np.mean(_greedy_returns(sim, make_learning_controller(cfgs[0], sim), starts))
        after = [np.mean(_greedy_returns(sim, r.controller, starts)) for r in results]
    print(f"\nstabilization return, greedy, 10 starts x 3 s: untrained {before:.1f}, after 80 trials (8 seeds) "
          f"{', '.join(f'{a:.1f}' for a in after)}")
    assert np.median(after) > before + 8
    assert sum(a > before for a in after) >= 6


def test_save_load_run_gives_the_same_trajectory(tmp_path):
    task = get_task("conveying")
    res = train(task, short("conveying", trials=3), tmp_path, progress=False)
    loaded = TabularController.load(tmp_path / "policy.npz")
    assert loaded.meta["task"] == "conveying" and loaded.learners.kind == "qlambda"
    assert np.array_equal(loaded.learners.Q, res.controller.learners.Q)
    with Simulation(task) as sim:
        res.controller.learning = False
        a = sim.run(res.controller, rng=np.random.default_rng(5), start={"vx0": -20})
        b = sim.run(loaded, rng=np.random.default_rng(5), start={"vx0": -20})
    assert np.array_equal(a.state, b.state) and len(a.t) > 5


def test_bias_reproduces_the_conveying_field_before_learning():
    from airjet_ctrl import conveying_field

    with Simulation(get_task("conveying")) as sim:
        ctl = make_learning_controller(short("conveying"), sim)
        ctl.learning = False
        ctl.reset(np.random.default_rng(0))
        valves = ctl.act(np.array([7.5, 1.5, 0, -30, 0, 0]))
        assert np.array_equal(valves, conveying_field(sim.layout))


def test_resume_after_a_kill_ends_with_the_same_tables(tmp_path, monkeypatch):
    task = get_task("stabilization")
    cfg = short(trials=12)
    whole = train(task, cfg, tmp_path / "whole", progress=False).controller.learners.Q

    # a training of one seed runs the C lockstep (episodes start in BatchSimulation._begin) or, on the Python
    # path, the single-run master (Simulation.start_episode): each episode starts in exactly one of them
    from co_sim.core.batch import BatchSimulation

    real = {"sim": Simulation.start_episode, "batch": BatchSimulation._begin}
    calls = {"n": 0}

    def dying(which):
        def start(self, *args, **kw):
            calls["n"] += 1
            if calls["n"] == 10:  # killed at the start of episode 10, after the checkpoint of episode 8
                raise KeyboardInterrupt
            return real[which](self, *args, **kw)
        return start

    monkeypatch.setattr(Simulation, "start_episode", dying("sim"))
    monkeypatch.setattr(BatchSimulation, "_begin", dying("batch"))
    with pytest.raises(KeyboardInterrupt):
        train(task, cfg, tmp_path / "cut", progress=False)
    monkeypatch.setattr(Simulation, "start_episode", real["sim"])
    monkeypatch.setattr(BatchSimulation, "_begin", real["batch"])
    saved = TabularController.load(tmp_path / "cut" / "checkpoint.npz")
    assert saved.meta["checkpoint_episode"] == 8
    resumed = train(task, cfg, tmp_path / "cut", resume=True, progress=False).controller.learners.Q
    assert np.array_equal(whole, resumed)
    # a checkpoint of other settings is refused
    with pytest.raises(PolicyFileError, match="checkpoint of other settings .*alpha"):
        train(task, short(trials=12, alpha=0.2), tmp_path / "cut", resume=True, progress=False)


def test_damaged_policy_files_are_refused(tmp_path):
    with Simulation(get_task("stabilization")) as sim:
        ctl = make_learning_controller(short(), sim)
    path = tmp_path / "p.npz"
    ctl.save(path)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    bad = tmp_path / "bad.npz"
    bad.write_bytes(bytes(data))
    with pytest.raises(PolicyFileError, match="(checksum mismatch|not a readable)"):
        TabularController.load(bad)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(PolicyFileError, match="not a readable .npz policy file"):
        TabularController.load(tmp_path / "junk.npz")
    with pytest.raises(PolicyFileError, match="does not exist"):
        TabularController.load(tmp_path / "none.npz")


def test_cli_train_then_simulate_learned(tmp_path):
    from co_sim.cli import main

    assert main(["train", "--task", "stabilization", "--trials", "5", "--no-progress",
                 "--out", str(tmp_path / "t")]) == 0
    summary = json.loads((tmp_path / "t" / "summary.json").read_text())
    assert summary["config"]["trials"] == 5 and summary["train_steps"] > 0
    assert (tmp_path / "t" / "figure11.png").exists() and (tmp_path / "t" / "history.csv").exists()
    assert main(["simulate", "--task", "stabilization", "--controller", "learned", "--policy",
                 str(tmp_path / "t" / "policy.npz"), "--duration", "1", "--out", str(tmp_path / "s")]) == 0
    # a stabilization policy on the conveying task is refused in one line
    assert main(["simulate", "--task", "conveying", "--controller", "learned", "--policy",
                 str(tmp_path / "t" / "policy.npz"), "--out", str(tmp_path / "s2")]) == 2


def test_a_checkpoint_from_before_trace_threshold_resumes(tmp_path):
    """Checkpoints written before TrainConfig had ``trace_threshold`` (its default was in force) resume."""
    from airjet_ctrl.policy_files import read_policy, write_policy

    task = get_task("stabilization")
    train(task, short(trials=4), tmp_path / "a", progress=False)  # a checkpoint at episode 4
    meta, arrays = read_policy(tmp_path / "a" / "checkpoint.npz")
    del meta["train_config"]["trace_threshold"]  # as an older AirJet wrote it
    write_policy(tmp_path / "a" / "checkpoint.npz", meta, arrays)
    # still compared, field by field
    with pytest.raises(PolicyFileError, match="checkpoint of other settings .*trials"):
        train(task, short(trials=8), tmp_path / "a", resume=True, progress=False)
    resumed = train(task, short(trials=4), tmp_path / "a", resume=True, progress=False)
    assert len(resumed.history["return"]) == 4
