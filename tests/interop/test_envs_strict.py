"""The Gymnasium and PettingZoo environments follow their APIs strictly.

Each test's docstring starts with one line, the case and the behaviour, for ``docs/BAD_INPUT.md``.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.error import ClosedEnvironmentError, ResetNeeded

from airjet_ctrl.errors import InputError
from co_sim.interop.envs import AirJetEnv, AirJetLocalParallelEnv

M = 96  # nozzles of the surface FMU (conveying and conveying-local)


@pytest.fixture(scope="module")
def genv():
    env = AirJetEnv("conveying")
    yield env
    env.close()


@pytest.fixture(scope="module")
def penv():
    env = AirJetLocalParallelEnv()
    yield env
    env.close()


def _closed():
    return np.ones(M, dtype=np.int64)


def _run_to_the_end(env, action, limit=5000):
    for _ in range(limit):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            return terminated, truncated
    raise AssertionError("the episode did not end")


def _run_parallel_to_the_end(env, limit=5000):
    for _ in range(limit):
        env.step(dict.fromkeys(env.agents, 1))
        if not env.agents:
            return
    raise AssertionError("the episode did not end")


# -- Gymnasium: actions -------------------------------------------------------------------
@pytest.mark.parametrize("case,action,match", [
    ("Gymnasium AirJetEnv.step, an entry -1 (was valve +1 by negative indexing)",
     np.r_[-1, np.ones(M - 1, dtype=np.int64)], r"action\[0\] = -1 is outside \{0, 1, 2\}"),
    ("Gymnasium AirJetEnv.step, an entry 3", np.r_[np.ones(M - 1, dtype=np.int64), 3],
     rf"action\[{M - 1}\] = 3 is outside \{{0, 1, 2\}}"),
    ("Gymnasium AirJetEnv.step, the scalar 2 (was broadcast: every valve +1)", 2,
     r"action = 2 \(a int\): shape \(\).*shape \(96,\)"),
    ("Gymnasium AirJetEnv.step, floats 1.7 (were truncated to 1)", np.full(M, 1.7), "dtype float64"),
    ("Gymnasium AirJetEnv.step, floats with integer values 1.0", np.ones(M), "dtype float64"),
    ("Gymnasium AirJetEnv.step, a bool array", np.ones(M, dtype=bool), "dtype bool"),
    ("Gymnasium AirJetEnv.step, M - 1 entries", np.ones(M - 1, dtype=np.int64), r"shape \(95,\)"),
    ("Gymnasium AirJetEnv.step, shape (1, M)", np.ones((1, M), dtype=np.int64), r"shape \(1, 96\)"),
    ("Gymnasium AirJetEnv.step, a list with a bool", [1] * (M - 1) + [True],
     r"action\[95\] = True \(bool\) is not an integer"),
    ("Gymnasium AirJetEnv.step, a list with 2**70", [1] * (M - 1) + [2**70], r"action\[95\] = 1180591620717411303424"),
    ("Gymnasium AirJetEnv.step, a str", "1" * M, r"\(a str\)"),
    ("Gymnasium AirJetEnv.step, None", None, r"\(a NoneType\)"),
])
def test_gym_action_outside_the_space_is_refused(genv, case, action, match):
    """Gymnasium AirJetEnv.step, an action outside MultiDiscrete([3] * M) (-1, 3, a scalar, floats, bools, a wrong
    shape): InputError naming the action, the entry and the expected form; the plant does not move."""
    genv.reset(seed=1)
    before = genv._ep.sim.plant.time
    with pytest.raises(InputError, match=match) as err:
        genv.step(action)
    assert "MultiDiscrete" in str(err.value) and "{0, 1, 2}" in str(err.value)
    assert genv._ep.sim.plant.time == before
    genv.step(_closed())  # the episode goes on


def test_gym_actions_in_the_space_are_taken_in_any_integer_form(genv):
    """Gymnasium AirJetEnv.step, an action in the space as a list, tuple or any integer dtype: accepted, the same
    step."""
    forms = [np.full(M, 2, dtype=np.int64), np.full(M, 2, dtype=np.uint8), np.full(M, 2, dtype=np.int8), [2] * M,
             (2,) * M, genv.action_space.sample() * 0 + 2]
    results = []
    for action in forms:
        genv.reset(seed=4)
        results.append(genv.step(action)[0])
    assert all(np.array_equal(r, results[0]) for r in results)


# -- Gymnasium: call order ----------------------------------------------------------------
def test_gym_step_before_reset_is_refused():
    """Gymnasium AirJetEnv.step before the first reset: gymnasium.error.ResetNeeded "call reset() first"."""
    env = AirJetEnv("conveying")
    try:
        with pytest.raises(ResetNeeded, match=r"AirJetEnv.step\(\) before reset\(\)"):
            env.step(_closed())
    finally:
        env.close()


@pytest.mark.parametrize("case,start,end", [
    ("Gymnasium AirJetEnv.step after terminated (the part left the area)", {"vx0": -200.0}, "terminated"),
    ("Gymnasium AirJetEnv.step after truncated (the 10 s limit)", {"vx0": 0.0, "vy0": 0.0}, "truncated"),
])
def test_gym_step_after_the_end_is_refused_until_reset(genv, case, start, end):
    """Gymnasium AirJetEnv.step after terminated or truncated: gymnasium.error.ResetNeeded until reset(); the plant does
    not move."""
    genv.reset(seed=2, options={"start": start})
    terminated, truncated = _run_to_the_end(genv, _closed())
    assert (terminated, truncated) == (end == "terminated", end == "truncated")
    t_end = genv._ep.sim.plant.time
    for _ in range(2):
        with pytest.raises(ResetNeeded, match="terminated" if terminated else "truncated"):
            genv.step(_closed())
    assert genv._ep.sim.plant.time == t_end
    genv.reset(seed=2)
    genv.step(_closed())


def test_gym_env_passes_gymnasiums_checker():
    """Gymnasium AirJetEnv: gymnasium.utils.env_checker.check_env passes."""
    from gymnasium.utils.env_checker import check_env

    env = AirJetEnv("conveying")
    check_env(env, skip_render_check=True)
    env.close()


# -- PettingZoo: agents and actions -------------------------------------------------------
def test_pz_missing_agents_are_refused(penv):
    """PettingZoo AirJetLocalParallelEnv.step without some live agents: InputError naming the missing agents; the plant
    does not move."""
    penv.reset(seed=1)
    before = penv._ep.sim.plant.time
    actions = dict.fromkeys(penv.agents, 1)
    del actions["nozzle_3"], actions["nozzle_40"]
    with pytest.raises(InputError, match=r"missing.*'nozzle_3', 'nozzle_40'"):
        penv.step(actions)
    with pytest.raises(InputError, match=r"missing 96 live agents: 'nozzle_1', "):
        penv.step({})
    assert penv._ep.sim.plant.time == before
    penv.step(dict.fromkeys(penv.agents, 1))


def test_pz_unknown_agents_are_refused(penv):
    """PettingZoo AirJetLocalParallelEnv.step with an unknown agent name: InputError naming it; the plant does not
    move."""
    penv.reset(seed=1)
    before = penv._ep.sim.plant.time
    actions = dict.fromkeys(penv.agents, 1)
    actions["nozzle_97"] = 1
    actions[0] = 2
    with pytest.raises(InputError, match=r"unknown.*0, 'nozzle_97'|unknown.*'nozzle_97', 0"):
        penv.step(actions)
    assert penv._ep.sim.plant.time == before


@pytest.mark.parametrize("case,value,match", [
    ("PettingZoo AirJetLocalParallelEnv.step, an agent's action True (was valve 0)", True,
     r"'nozzle_7' = True \(bool\).*Discrete\(3\)"),
    ("PettingZoo AirJetLocalParallelEnv.step, an agent's action numpy False", np.bool_(False),
     r"'nozzle_7' = False \(numpy.bool\).*Discrete\(3\)"),
    ("PettingZoo AirJetLocalParallelEnv.step, an agent's action 1.0", 1.0,
     r"'nozzle_7' = 1.0 \(float\).*Discrete\(3\)"),
    ("PettingZoo AirJetLocalParallelEnv.step, an agent's action 1.7 (was truncated to 1)", 1.7,
     r"'nozzle_7' = 1.7 \(float\).*Discrete\(3\)"),
    ("PettingZoo AirJetLocalParallelEnv.step, an agent's action -1 (was valve +1)", -1,
     r"'nozzle_7' = -1 \(int\).*Discrete\(3\)"),
    ("PettingZoo AirJetLocalParallelEnv.step, an agent's action 3", 3, r"'nozzle_7' = 3 \(int\).*Discrete\(3\)"),
    ("PettingZoo AirJetLocalParallelEnv.step, an agent's action '1'", "1", r"'nozzle_7' = '1' \(str\).*Discrete\(3\)"),
    ("PettingZoo AirJetLocalParallelEnv.step, an agent's action None", None,
     r"'nozzle_7' = None \(NoneType\).*Discrete\(3\)"),
    ("PettingZoo AirJetLocalParallelEnv.step, an agent's action array([1])", np.array([1]),
     r"'nozzle_7' = \[1\] \(numpy.ndarray\).*Discrete\(3\)"),
    ("PettingZoo AirJetLocalParallelEnv.step, an agent's action 2**70", 2**70,
     r"'nozzle_7' = 1180591620717411303424 \(int\).*Discrete\(3\)"),
])
def test_pz_action_outside_discrete3_is_refused(penv, case, value, match):
    """PettingZoo AirJetLocalParallelEnv.step, an agent's action outside Discrete(3) (bool, float, negative, 3, str):
    InputError naming the agent and the value; the plant does not move."""
    penv.reset(seed=1)
    before = penv._ep.sim.plant.time
    actions = dict.fromkeys(penv.agents, 1)
    actions["nozzle_7"] = value
    with pytest.raises(InputError, match=match):
        penv.step(actions)
    assert penv._ep.sim.plant.time == before


def test_pz_actions_in_discrete3_are_taken_in_any_integer_form(penv):
    """PettingZoo AirJetLocalParallelEnv.step, actions as Python ints, numpy integers or 0-d integer arrays: accepted,
    the same step."""
    forms = [lambda a: 2, lambda a: np.int64(2), lambda a: np.uint8(2), lambda a: np.array(2, dtype=np.int32),
             lambda a: penv.action_space(a).sample() * 0 + 2]
    results = []
    for form in forms:
        penv.reset(seed=5)
        results.append(penv.step({a: form(a) for a in penv.agents})[0])
    assert all(r == results[0] for r in results)


def test_pz_non_dict_actions_are_refused(penv):
    """PettingZoo AirJetLocalParallelEnv.step with a list instead of a dict: InputError "expected a dict keyed by
    agent"."""
    penv.reset(seed=1)
    with pytest.raises(InputError, match="dict keyed by agent"):
        penv.step([1] * M)


# -- PettingZoo: call order ---------------------------------------------------------------
def test_pz_step_before_reset_is_refused():
    """PettingZoo AirJetLocalParallelEnv.step before the first reset: gymnasium.error.ResetNeeded "call reset()
    first"."""
    env = AirJetLocalParallelEnv()
    try:
        with pytest.raises(ResetNeeded, match=r"step\(\) before reset\(\)"):
            env.step({})
        with pytest.raises(ResetNeeded, match=r"step\(\) before reset\(\)"):
            env.step(dict.fromkeys(env.possible_agents, 1))
    finally:
        env.close()


def test_pz_step_after_the_end_is_refused_until_reset(penv):
    """PettingZoo AirJetLocalParallelEnv.step after the episode ended (agents empty), step({}) included:
    gymnasium.error.ResetNeeded until reset(); the plant does not move."""
    penv.reset(seed=3)
    _run_parallel_to_the_end(penv)
    t_end = penv._ep.sim.plant.time
    for actions in ({}, dict.fromkeys(penv.possible_agents, 1)):
        with pytest.raises(ResetNeeded, match=r"the episode ended.*reset\(\)"):
            penv.step(actions)
    assert penv._ep.sim.plant.time == t_end
    penv.reset(seed=3)
    penv.step(dict.fromkeys(penv.agents, 1))


def test_pz_env_passes_the_parallel_api_test():
    """PettingZoo AirJetLocalParallelEnv: pettingzoo.test.parallel_api_test passes (20 cycles)."""
    from pettingzoo.test import parallel_api_test

    env = AirJetLocalParallelEnv()
    parallel_api_test(env, num_cycles=20)
    env.close()


# -- both: seeding, close -----------------------------------------------------------------
def test_gym_reset_with_a_seed_is_deterministic():
    """Gymnasium AirJetEnv.reset(seed=s): the same first observation and the same trajectory for the same actions, in
    one instance and in another."""
    a, b = AirJetEnv("stabilization"), AirJetEnv("stabilization")
    actions = np.random.default_rng(0).integers(0, 3, size=(200, a.action_space.shape[0]))

    def trajectory(env, seed):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for a in actions:
            obs, r, term, trunc, _ = env.step(a)
            out.append(np.r_[obs, r, term, trunc])
            if term or trunc:
                break
        return np.array([np.resize(o, 9) for o in out])

    try:
        first = trajectory(a, 7)
        assert np.array_equal(trajectory(a, 7), first)  # again, in the same instance
        assert np.array_equal(trajectory(b, 7), first)  # in another
        assert not np.array_equal(trajectory(a, 8)[0], first[0])  # another seed, another start
    finally:
        a.close()
        b.close()


def test_pz_reset_with_a_seed_is_deterministic():
    """PettingZoo AirJetLocalParallelEnv.reset(seed=s): the same first observations and the same trajectory for the same
    actions, in one instance and in another."""
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 3, size=(150, M))

    def trajectory(env, seed):
        obs, _ = env.reset(seed=seed)
        out = [(obs, env._ep.state.copy())]
        for a in actions:
            if not env.agents:
                break
            obs, rew, term, trunc, _ = env.step(dict(zip(env.agents, a.tolist())))
            out.append((obs, rew, term, trunc, env._ep.state.copy()))
        return out

    def same(x, y):
        return len(x) == len(y) and all(
            all(np.array_equal(u, v) if isinstance(u, np.ndarray) else u == v for u, v in zip(p, q))
            for p, q in zip(x, y))

    a, b = AirJetLocalParallelEnv(), AirJetLocalParallelEnv()
    try:
        first = trajectory(a, 7)
        assert same(trajectory(a, 7), first)
        assert same(trajectory(b, 7), first)
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize("case,make", [
    ("Gymnasium AirJetEnv, close() twice, then step() or reset()", lambda: AirJetEnv("conveying")),
    ("PettingZoo AirJetLocalParallelEnv, close() twice, then step() or reset()", AirJetLocalParallelEnv),
])
def test_close_twice_is_fine_and_use_after_close_is_refused(case, make):
    """Both environments, close() twice: no error; step() or reset() after close:
    gymnasium.error.ClosedEnvironmentError."""
    env = make()
    env.reset(seed=0)
    env.close()
    env.close()
    action = _closed() if isinstance(env, AirJetEnv) else dict.fromkeys(env.possible_agents, 1)
    with pytest.raises(ClosedEnvironmentError, match=r"step\(\) after close\(\)"):
        env.step(action)
    with pytest.raises(ClosedEnvironmentError, match=r"reset\(\) after close\(\)"):
        env.reset(seed=0)


def test_gym_step_after_a_failed_step_is_refused_until_reset(monkeypatch):
    """Gymnasium AirJetEnv.step after a step that raised (an FMI error, Ctrl-C): gymnasium.error.ResetNeeded until
    reset()."""
    env = AirJetEnv("conveying")
    try:
        env.reset(seed=0)

        def broken(valves):
            raise KeyboardInterrupt

        monkeypatch.setattr(env._ep.sim.plant, "step", broken)
        with pytest.raises(KeyboardInterrupt):
            env.step(_closed())
        monkeypatch.undo()
        with pytest.raises(ResetNeeded, match=r"step 1 raised an error; call reset\(\)"):
            env.step(_closed())
        env.reset(seed=0)
        env.step(_closed())
    finally:
        env.close()


@pytest.mark.parametrize("env_id,task", [("AirJet/Stabilization-v0", "stabilization"),
                                         ("AirJet/Conveying-v0", "conveying")])
def test_the_registered_ids_make_the_same_environment(env_id, task):
    """``gym.make(id)`` gives the task's AirJetEnv: the same first steps as one made by hand, same seed."""
    import gymnasium

    from co_sim.interop.envs import AirJetEnv

    made = gymnasium.make(env_id)
    direct = AirJetEnv(task)
    try:
        assert made.unwrapped.spec.id == env_id
        a = made.reset(seed=7)[0]
        b = direct.reset(seed=7)[0]
        assert np.array_equal(a, b)
        action = np.ones(direct.action_space.shape, dtype=np.int64)
        for _ in range(3):
            assert np.array_equal(made.step(action)[0], direct.step(action)[0])
    finally:
        made.close()
        direct.close()


def test_the_registered_id_makes_a_vector_env_in_one_batch():
    import gymnasium

    from co_sim.interop.envs import AirJetVectorEnv

    envs = gymnasium.make_vec("AirJet/Conveying-v0", num_envs=2)
    try:
        assert isinstance(envs, AirJetVectorEnv) and envs.num_envs == 2
        assert envs.reset(seed=1)[0].shape == (2, 6)
    finally:
        envs.close()
