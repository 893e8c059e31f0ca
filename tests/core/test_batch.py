"""Many runs in lockstep: a run gives exactly the same result in any batch, slot or process.

Tiers: determinism (batch vs one at a time, bit for bit, for every learner; slot order; batch
size), conformance of the batched shim to separate plants, the counter-based randomness.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from airjet_ctrl.learners import HystereticQ, LearnerConfig, QLearners, SOaN, WatkinsQLambda
from airjet_ctrl.local import OptionsController, local_observations
from airjet_ctrl.randomness import CounterStream, episode_key, period_uniforms
from airjet_ctrl.tabular import TabularController
from airjet_ctrl.tiles import TileCoding
from co_sim.core.batch import BatchPlant, BatchSimulation, PerRunControllers
from co_sim.core.errors import InputError
from co_sim.core.master import Simulation
from co_sim.core.plant import Plant
from co_sim.core.tasks import get_task
from co_sim.studies.training import TrainConfig, make_learning_controller

CFG = LearnerConfig(alpha=0.1, gamma=0.9, epsilon=0.05)
LOCAL = {"q": lambda n, R: QLearners(n, 32, 3, CFG, n_runs=R),
         "hysteretic": lambda n, R: HystereticQ(n, 32, 3, CFG, beta=0.02, n_runs=R),
         "soan": lambda n, R: SOaN(n, 32, 3, CFG, n_runs=R)}


def _local(kind, layout, R):
    return OptionsController(LOCAL[kind](layout.n_nozzles, R), layout)


def _tabular(task_name, algo, sim, R):
    cfg = TrainConfig.paper(task_name, algo, trials=3)
    return make_learning_controller(cfg, sim, n_runs=R)


def _one_at_a_time(task, make, runs, episodes):
    """Each run alone, through Simulation.run (the single-run master), with its own keys."""
    out = []
    with Simulation(task) as sim:
        for run in runs:
            ctl = make(sim, 1)
            eps = [sim.run(ctl, rng=CounterStream(episode_key(7, run, k)), learn=True) for k in range(episodes)]
            out.append((eps, ctl.learners.state_dict()))
    return out


def _batched(task, make, runs, episodes):
    with BatchSimulation(task, len(runs)) as bsim:
        ctl = make(bsim, len(runs))
        res = bsim.run(ctl, [[episode_key(7, run, k) for k in range(episodes)] for run in runs], learn=True,
                       keep="episode")
    return res, ctl.learners


def _assert_same(single, batched, slots):
    res, learners = batched
    for slot, (eps, tables) in zip(slots, single):
        for a, b in zip(eps, res[slot]):
            assert np.array_equal(a.state, b.state) and np.array_equal(a.valves, b.valves)
            assert np.array_equal(a.reward, b.reward) and (a.success, a.terminated, a.truncated) == (
                b.success, b.terminated, b.truncated)
        mine = learners.state_dict(slot)
        for key, value in tables.items():
            assert np.array_equal(value, mine[key]), key


CASES = [("conveying-local", "q"), ("conveying-local", "hysteretic"), ("conveying-local", "soan"),
         ("stabilization", "q"), ("stabilization", "qlambda"), ("conveying", "qlambda"), ("conveying", "q")]


@pytest.mark.parametrize("task_name,algo", CASES)
def test_a_batch_gives_exactly_the_runs_one_at_a_time(task_name, algo):
    """R = 5 runs in one batch, in a shuffled slot order: tables, trajectories, valves, rewards bit for bit."""
    task = get_task(task_name)
    runs = [3, 0, 4, 1, 2]  # slot s holds run runs[s]

    def make(sim, R):
        return _local(algo, sim.layout, R) if task_name == "conveying-local" else _tabular(task_name, algo, sim, R)

    single = _one_at_a_time(task, make, runs, 3)
    _assert_same(single, _batched(task, make, runs, 3), range(len(runs)))


@pytest.mark.parametrize("task_name,algo", [("conveying-local", "soan"), ("stabilization", "qlambda")])
def test_batch_sizes_1_and_16_give_the_same_runs(task_name, algo):
    """Run r alone (a batch of 1) and in a batch of 16 give the same returns and tables."""
    task = get_task(task_name)

    def make(sim, R):
        return _local(algo, sim.layout, R) if task_name == "conveying-local" else _tabular(task_name, algo, sim, R)

    runs = list(range(16))
    res16, l16 = _batched(task, make, runs, 2)
    for slot in (0, 9, 15):
        res1, l1 = _batched(task, make, [runs[slot]], 2)
        assert [e.total_reward for e in res1[0]] == [e.total_reward for e in res16[slot]]
        for key, value in l1.state_dict(0).items():
            assert np.array_equal(value, l16.state_dict(slot)[key]), key


def test_runs_with_fewer_episodes_leave_the_batch_and_stay_as_they_were():
    """A run that has done its episodes stops: its tables do not move while the others go on."""
    task = get_task("conveying-local")
    with BatchSimulation(task, 3) as bsim:
        ctl = _local("soan", bsim.layout, 3)
        keys = [[episode_key(7, 0, k) for k in range(1)], [episode_key(7, 1, k) for k in range(4)],
                [episode_key(7, 2, k) for k in range(2)]]
        res = bsim.run(ctl, keys, learn=True)
    assert [len(r) for r in res] == [1, 4, 2]
    single = _one_at_a_time(task, lambda sim, R: _local("soan", sim.layout, R), [0], 1)
    for key, value in single[0][1].items():
        assert np.array_equal(value, ctl.learners.state_dict(0)[key]), key


def test_fixed_controllers_run_per_run_in_a_batch():
    """PerRunControllers: the static field in 3 slots gives Simulation.run's episodes."""
    from co_sim.core.controllers import make_controller

    task = get_task("conveying")
    with Simulation(task) as sim:
        alone = [sim.run(make_controller("pvf", sim), rng=CounterStream(episode_key(5, k)), duration=1.0)
                 for k in range(3)]
    with BatchSimulation(task, 3) as bsim:
        with Simulation(task) as sim:
            ctls = PerRunControllers([make_controller("pvf", sim) for _ in range(3)])
        res = bsim.run(ctls, [[episode_key(5, k)] for k in range(3)], duration=1.0, keep="episode")
    for a, b in zip(alone, res):
        assert np.array_equal(a.state, b[0].state) and a.start == b[0].start


def test_the_batched_shim_equals_separate_plants_bit_for_bit():
    """4 instances, failures on with different seeds, a random valve schedule, some periods on a subset."""
    params = {"failure_probability": 0.3}
    rng = np.random.default_rng(11)
    schedule = rng.integers(-1, 2, (60, 4, 96)).astype(np.int8)
    plants = [Plant("surface", params) for _ in range(4)]
    with BatchPlant("surface", 4, params) as batch:
        for r in range(4):
            start = {"x0": 0.004 + 0.002 * r, "y0": 0.006, "vx0": 0.01, "seed": 10 + r}
            plants[r].reset(**start)
            batch.reset(r, **start)
        for k, valves in enumerate(schedule):
            active = np.array([True, k % 3 != 0, True, k % 2 == 0])
            batch.step(valves, active, sensors=True)
            for r in np.flatnonzero(active):
                plants[r].step(valves[r])
                assert np.array_equal(plants[r].outputs, batch.outputs[r])
                assert np.array_equal(plants[r].sensors, batch.sensors[r])
                assert plants[r].time == batch.time[r]
    for p in plants:
        p.close()


def test_the_batched_shim_refuses_bad_valves_before_stepping():
    """`BatchPlant.step` with a command 2 in run 1, or an array of 3 runs for a batch of 2: InputError "valves[1, 3] = 2
    ..." / naming the expected shape, before any instance steps (outputs and times unchanged)."""
    with BatchPlant("strip", 2) as batch:
        for r in range(2):
            batch.reset(r, y0=0.006)
        before = batch.outputs.copy()
        bad = np.zeros((2, batch.layout.n_nozzles), dtype=np.int32)
        bad[1, 3] = 2
        with pytest.raises(InputError, match=r"valves\[1, 3\] = 2"):
            batch.step(bad)
        with pytest.raises(InputError, match="expected"):
            batch.step(np.zeros((3, batch.layout.n_nozzles), dtype=np.int8))
        assert np.array_equal(before, batch.outputs) and (batch.time == 0).all()


def test_a_batch_of_one_policy_saves_as_a_one_run_policy(tmp_path):
    """`save` of a batch controller without `run=`: InputError "... say which run's policy to write"; with run=2, that
    run's tables as a one-run policy."""
    task = get_task("stabilization")
    with BatchSimulation(task, 3) as bsim:
        ctl = _tabular("stabilization", "q", bsim, 3)
        bsim.run(ctl, [[episode_key(1, r, 0)] for r in range(3)], learn=True)
    with pytest.raises(InputError, match="which run"):
        ctl.save(tmp_path / "p.npz")
    ctl.save(tmp_path / "p.npz", run=2)
    loaded = TabularController.load(tmp_path / "p.npz")
    assert np.array_equal(loaded.learners.Q, ctl.learners.tables()[2])
    assert np.array_equal(ctl.run_controller(2).learners.Q, loaded.learners.Q)


# -- counter-based randomness --------------------------------------------------------------
def test_period_variates_depend_on_their_own_key_and_period_only():
    keys = np.array([episode_key(1, r, 0) for r in range(5)], dtype=np.uint64)
    periods = np.array([0, 3, 7, 7, 100])
    all_rows = period_uniforms(keys, periods, 40)
    for r in range(5):
        assert np.array_equal(all_rows[r], period_uniforms(keys[r:r + 1], periods[r:r + 1], 40)[0])
    assert np.array_equal(period_uniforms(keys, periods, 10), all_rows[:, :10])  # a prefix of more variates
    assert ((all_rows >= 0) & (all_rows < 1)).all()
    assert not np.array_equal(all_rows[2], all_rows[3])


def test_the_variates_are_uniform_enough():
    """10^6 variates: mean 1/2, variance 1/12, and decile counts within 5 sigma of a uniform's."""
    u = period_uniforms(np.arange(1000, dtype=np.uint64), np.zeros(1000, np.int64), 1000).ravel()
    assert abs(u.mean() - 0.5) < 5 * np.sqrt(1 / 12 / u.size)
    assert abs(u.var() - 1 / 12) < 1e-3
    counts = np.histogram(u, bins=10, range=(0, 1))[0]
    assert (np.abs(counts - 1e5) < 5 * np.sqrt(1e5 * 0.9)).all(), counts
    lag = np.corrcoef(u[:-1], u[1:])[0, 1]
    assert abs(lag) < 5 / np.sqrt(u.size)


def test_a_counter_stream_is_a_pure_function_of_key_and_index():
    a, b = CounterStream(123), CounterStream(123)
    assert np.array_equal(np.r_[a.random(3), a.random(2)], b.random(5))
    assert CounterStream(123).uniform(3.0, 15.0) == 3.0 + 12.0 * CounterStream(123).random()
    draws = CounterStream(9).integers(0, 3, 3000)
    assert set(np.unique(draws)) == {0, 1, 2} and abs(draws.mean() - 1) < 0.1
    assert CounterStream(1).random() != CounterStream(2).random()
    # one variate at a time (Python integers) is the same sequence as the array draw (numpy), at any key
    for key in (0, 123, 2**64 - 1):
        one, many = CounterStream(key), CounterStream(key)
        assert [one.random() for _ in range(50)] == many.random(50).tolist()


@pytest.mark.parametrize("bad", [-1, 1.5, "1", True, None])
def test_episode_keys_refuse_what_is_not_a_non_negative_integer(bad):
    """`episode_key(1, word)` with a word that is not a non-negative integer: InputError "episode_key: word ..."."""
    with pytest.raises(InputError, match="episode_key: word"):
        episode_key(1, bad)


def test_episode_keys_of_different_words_differ():
    keys = {episode_key(s, r, k) for s in range(3) for r in range(3) for k in range(3)}
    assert len(keys) == 27
    assert episode_key(1, 2) != episode_key(2, 1) != episode_key(1, 2, 0)


# -- the vectorized pieces equal the scalar ones ---------------------------------------------
@settings(max_examples=200, derandomize=True, deadline=None)
@given(st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True, width=64),
                          st.floats(-1.0, 1.0)), min_size=1, max_size=20))
def test_batched_tile_index_equals_the_scalar_index(rows):
    tiling = TileCoding(("y", "dy"), (0.0, -0.6), (19.0, 0.6), (41, 41))
    features = np.array(rows, dtype=float)
    batch = tiling.index_batch(features)
    for f, i in zip(features, batch):
        cells = []
        for v, lo, hi, n in zip(f, tiling.low, tiling.high, tiling.sizes):  # the definition, by hand
            if np.isnan(v) or v == np.inf:
                c = n - 1
            elif v == -np.inf:
                c = 0
            else:
                with np.errstate(over="ignore"):  # +-inf for a huge v: compared before int()
                    f = np.floor((v - lo) * (n / (hi - lo)))
                c = 0 if f < 0 else n - 1 if f >= n else int(f)
            cells.append(c)
        assert i == cells[0] * 41 + cells[1]


def test_local_observations_of_a_batch_equal_each_run_alone():
    rng = np.random.default_rng(3)
    view = rng.integers(-1, 30, (12, 5))
    det = rng.random((6, 30)) < 0.3
    batch = local_observations(det, view)
    for r in range(6):
        by_hand = [sum(int(det[r, j]) << k for k, j in enumerate(v) if j >= 0) for v in view]
        assert batch[r].tolist() == by_hand == local_observations(det[r], view).tolist()


def test_traces_of_one_run_do_not_see_another_runs_episode_end():
    """Watkins's traces are per agent: ending run 0's episode leaves run 1's traces as they were."""
    L = WatkinsQLambda(2, 4, 3, LearnerConfig(lam=0.9), n_runs=2)
    s, a = np.array([0, 1, 2, 3]), np.array([0, 1, 2, 0])
    L.update(s, a, 1.0, s, 0.9, False)
    before = L._e[2:].copy()
    mask = np.array([True, True, False, False])
    L.end_episode(mask)
    assert (L._e[:2] == 0).all() and np.array_equal(L._e[2:], before) and before.any()


# -- the commands' batching ---------------------------------------------------------------
def test_a_sweep_batch_gives_each_runs_own_row():
    """Runs that differ in their seed only: one batch gives exactly the rows of one run at a time."""
    from co_sim.studies.sweep import run_setting, run_settings

    for base in ({"task": "conveying-local", "controller": "soan", "episodes": 3, "alpha": 0.2},
                 {"task": "stabilization", "controller": "q", "episodes": 2}):
        settings = [{**base, "seed": s} for s in (4, 1, 9)]
        assert run_settings(settings) == [run_setting(s) for s in settings]
    with pytest.raises(InputError, match="differ in their seed only"):
        run_settings([{**base, "seed": 1}, {**base, "seed": 2, "episodes": 3}])


def test_sweep_work_items_group_seeds_and_fill_the_workers():
    from co_sim.studies.sweep import BATCH_MAX, sweep_batches

    runs = [{"task": "conveying-local", "controller": c, "episodes": 2, "seed": s} for c in ("q", "soan")
            for s in range(5)]
    items = sweep_batches(runs, workers=1)
    assert sorted(map(sorted, items)) == [[0, 1, 2, 3, 4], [5, 6, 7, 8, 9]]
    assert sorted(i for item in sweep_batches(runs, workers=4) for i in item) == list(range(10))
    assert len(sweep_batches(runs, workers=4)) == 4  # each group split in two to use the workers
    many = [{"task": "conveying-local", "controller": "q", "episodes": 1, "seed": s} for s in range(70)]
    assert max(map(len, sweep_batches(many, 1))) <= BATCH_MAX


def test_table1_batches_give_the_runs_one_at_a_time():
    from co_sim.studies.table1 import batches, run_batch, run_group, run_one

    together = run_batch("hysteretic", [2, 0, 1], 3, seed=5)
    for res in together:
        alone = run_one("hysteretic", res["run"], 3, seed=5)
        assert (alone["success"], alone["steps"]) == (res["success"], res["steps"])
    groups = batches(5, 2)
    assert [len(g) for g in groups] == [8, 7] and sorted(sum(groups, [])) == sorted(
        (a, r) for a in ("q", "hysteretic", "soan") for r in range(5))
    # a like mix of the algorithms in every batch (their runs cost differently)
    assert all({a for a, _ in g} == {"q", "hysteretic", "soan"} for g in groups)
    mixed = run_group([("soan", 1), ("q", 0), ("hysteretic", 2)], 3, seed=5)
    for res in mixed:
        alone = run_one(res["algo"], res["run"], 3, seed=5)
        assert (alone["success"], alone["steps"]) == (res["success"], res["steps"]), res["algo"]
