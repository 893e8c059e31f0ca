"""AirJetVectorEnv (one batched plant step per step) and the observation option of the Gymnasium environments.

The vector environment must be, bit for bit, Gymnasium's SyncVectorEnv over AirJetEnv with
next-step autoreset: the same observations, rewards, terminations, truncations and infos
for the same seeds and actions, autoresets included.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError, ResetNeeded
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import batch_space

from airjet_ctrl.errors import InputError
from co_sim.interop.envs import OBSERVATIONS, AirJetEnv, AirJetVectorEnv

N = 3
M = 96  # nozzles of the surface FMU (conveying)


def _same(a, b) -> bool:
    """Bit-for-bit equality of observations, arrays and info dicts (dtypes and keys included)."""
    if isinstance(a, dict) or isinstance(b, dict):
        return isinstance(a, dict) and isinstance(b, dict) and a.keys() == b.keys() and all(
            _same(a[k], b[k]) for k in a)
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)


def _sync(task, observation="state", n=N):
    return SyncVectorEnv([lambda: AirJetEnv(task, observation=observation) for _ in range(n)],
                         autoreset_mode=AutoresetMode.NEXT_STEP)


@pytest.fixture(scope="module")
def venv():
    env = AirJetVectorEnv(N, "conveying")
    yield env
    env.close()


# -- (a) bit for bit against SyncVectorEnv(AirJetEnv) ----------------------------------------
@pytest.mark.parametrize("task,observation,steps,seed", [
    ("conveying", "state", 400, 3),
    ("stabilization", "state", 400, 10),
    ("conveying", "state+detectors", 300, [5, 6, 17]),
    ("stabilization", "detectors", 300, 21),
])
def test_vector_env_equals_sync_vector_env_bit_for_bit(task, observation, steps, seed):
    """AirJetVectorEnv vs SyncVectorEnv of AirJetEnv (next-step autoreset), random actions: the same observations,
    rewards, flags and infos at every step, those right after the autoresets included."""
    vec, sync = AirJetVectorEnv(N, task, observation=observation), _sync(task, observation)
    try:
        if isinstance(seed, list):  # a seed per sub-environment
            got, want = vec.reset(seed=seed), sync.reset(seed=seed)
        else:
            options = {"start": {"vx0": -40.0}} if task == "conveying" else {"start": {"y0": 6.0}}
            got, want = vec.reset(seed=seed, options=options), sync.reset(seed=seed, options=options)
        assert _same(got[0], want[0]) and got[1] == want[1] == {}
        rng = np.random.default_rng(1)
        m = vec.single_action_space.shape[0]
        ended = np.zeros(N, dtype=bool)
        after_autoreset = terminations = truncations = 0
        for t in range(steps):
            actions = rng.integers(0, 3, size=(N, m))
            got, want = vec.step(actions), sync.step(actions)
            for name, g, w in zip(("observations", "rewards", "terminations", "truncations", "infos"), got, want):
                assert _same(g, w), f"step {t}: {name} differ:\n{g}\n{w}"
            after_autoreset += int(ended.sum())
            terminations += int(got[2].sum())
            truncations += int(got[3].sum())
            ended = got[2] | got[3]
        assert after_autoreset >= 3, "too few autoresets to compare"
        assert terminations >= 3
    finally:
        vec.close()
        sync.close()


# -- (b) the documented autoreset ------------------------------------------------------------
def test_autoreset_after_termination_returns_the_reset_observation():
    """AirJetVectorEnv, the step after a sub-environment terminated: its action ignored, its reset observation (what a
    fresh reset from its generator gives), reward 0, flags False, no time_s."""
    seed = 40
    vec, other = AirJetVectorEnv(N, "conveying"), AirJetVectorEnv(N, "conveying")
    single = AirJetEnv("conveying")
    try:
        vec.reset(seed=seed)
        other.reset(seed=seed)
        closed = np.ones((N, M), dtype=np.int64)
        for t in range(1000):
            _, _, term, _, infos = vec.step(closed)
            other.step(closed)
            if term.any():
                break
        else:
            raise AssertionError("no termination")
        i = int(np.flatnonzero(term)[0])
        assert infos["_success"][i] and infos["_time_s"][i] and infos["time_s"][i] == pytest.approx((t + 1) * 0.01)
        # the next step: sub-environment i resets whatever its action; the others step
        a, b = closed.copy(), closed.copy()
        a[i], b[i] = 0, 2
        obs_a, rew_a, term_a, trunc_a, infos_a = vec.step(a)
        obs_b, *_ = other.step(b)
        single.reset(seed=seed + i)  # sub-environment i's generator: its first start, ...
        expected, _ = single.reset()  # ... then its second: the autoreset's
        assert np.array_equal(obs_a[i], expected) and np.array_equal(obs_b[i], expected)
        assert rew_a[i] == 0.0 and not term_a[i] and not trunc_a[i]
        assert not infos_a["_time_s"][i] and infos_a["time_s"][i] == 0.0
        assert "_success" not in infos_a or not infos_a["_success"][i]
        others = np.arange(N) != i
        assert np.all(infos_a["_time_s"][others])
        # and it goes on as the single environment does
        obs, rew, *_ = vec.step(closed)
        s_obs, s_rew, *_ = single.step(closed[i])
        assert np.array_equal(obs[i], s_obs) and rew[i] == s_rew
    finally:
        vec.close()
        other.close()
        single.close()


def test_autoreset_after_truncation():
    """AirJetVectorEnv, a sub-environment truncated at the 10 s limit: truncated at step 1000 (time_s 10), then its
    autoreset (a new drawn start), reward 0, flags False."""
    vec = AirJetVectorEnv(1, "conveying")
    try:
        vec.reset(seed=2, options={"start": {"vx0": 0.0, "vy0": 0.0}})  # at rest: it stays on the surface
        closed = np.ones((1, M), dtype=np.int64)
        for k in range(1, 1001):
            obs, rew, term, trunc, infos = vec.step(closed)
            assert not term[0] and trunc[0] == (k == 1000)
        assert infos["time_s"][0] == 10.0
        obs, rew, term, trunc, infos = vec.step(closed)
        single = AirJetEnv("conveying")
        single.reset(seed=2, options={"start": {"vx0": 0.0, "vy0": 0.0}})
        assert np.array_equal(obs[0], single.reset()[0])  # autoresets do not take the options
        assert rew[0] == 0.0 and not term[0] and not trunc[0] and infos == {}
        single.close()
    finally:
        vec.close()


def test_reset_mask_resets_only_the_masked_sub_environments(venv):
    """AirJetVectorEnv.reset(options={"reset_mask": mask}): only those sub-environments restart; the others keep their
    state; a bad mask is refused."""
    venv.reset(seed=8)
    obs, *_ = venv.step(np.ones((N, M), dtype=np.int64))
    mask = np.array([False, True, False])
    again, infos = venv.reset(seed=[None, 30, None], options={"reset_mask": mask})
    single = AirJetEnv("conveying")
    try:
        assert np.array_equal(again[1], single.reset(seed=30)[0])
    finally:
        single.close()
    assert np.array_equal(again[[0, 2]], obs[[0, 2]]) and infos == {}
    for bad in (np.zeros(N, dtype=bool), [True] * N, np.ones(N + 1, dtype=bool), np.ones(N)):
        with pytest.raises(InputError, match="reset_mask"):
            venv.reset(options={"reset_mask": bad})


# -- (c) spaces ------------------------------------------------------------------------------
@pytest.mark.parametrize("observation", OBSERVATIONS)
def test_spaces_are_the_batched_single_spaces(observation):
    """AirJetVectorEnv spaces: batch_space of AirJetEnv's for each observation option; every observation (autoresets
    included) is in observation_space."""
    vec, single = AirJetVectorEnv(N, "conveying", observation=observation), AirJetEnv("conveying",
                                                                                    observation=observation)
    try:
        assert vec.single_observation_space == single.observation_space
        assert vec.single_action_space == single.action_space == spaces.MultiDiscrete([3] * M)
        assert vec.observation_space == batch_space(single.observation_space, N)
        assert vec.action_space == batch_space(single.action_space, N)
        assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP and vec.num_envs == N
        d = vec.layout.n_detectors
        if observation == "state":
            space = single.observation_space
            assert isinstance(space, spaces.Box) and space.shape == (6,) and space.dtype == np.float64
        elif observation == "detectors":
            assert single.observation_space == spaces.MultiBinary(d)
        else:
            assert single.observation_space == spaces.Dict({"state": single.observation_space["state"],
                                                            "detectors": spaces.MultiBinary(d)})
        vec.action_space.seed(0)
        obs, _ = vec.reset(seed=0)
        assert obs in vec.observation_space
        ended = 0
        for _ in range(120):
            obs, rew, term, trunc, _ = vec.step(vec.action_space.sample())
            assert obs in vec.observation_space
            assert rew.dtype == np.float64 and term.dtype == trunc.dtype == np.bool_
            ended += int((term | trunc).sum())
        assert ended > 0
        s_obs, _ = single.reset(seed=0)
        assert s_obs in single.observation_space
    finally:
        vec.close()
        single.close()


def test_detectors_are_the_fmus_sensor_bits():
    """AirJetEnv(observation="detectors"): the FMU's sensor[1..D] bits as int8 0/1; "state+detectors" gives both, the
    state as with "state"."""
    envs = {o: AirJetEnv("conveying", observation=o) for o in OBSERVATIONS}
    try:
        first = {o: env.reset(seed=6)[0] for o, env in envs.items()}
        for _ in range(20):
            out = {o: env.step(np.full(M, 2))[0] for o, env in envs.items()}
        bits = envs["detectors"]._ep.sim.plant.sensors
        assert out["detectors"].dtype == np.int8 and np.array_equal(out["detectors"], bits.astype(np.int8))
        assert out["detectors"].any()  # the part covers some detectors
        assert np.array_equal(out["state+detectors"]["detectors"], out["detectors"])
        assert np.array_equal(out["state+detectors"]["state"], out["state"])
        assert np.array_equal(first["state+detectors"]["state"], first["state"])
    finally:
        for env in envs.values():
            env.close()


@pytest.mark.parametrize("make,who", [
    (lambda o: AirJetEnv("conveying", observation=o), "AirJetEnv"),
    (lambda o: AirJetVectorEnv(2, "conveying", observation=o), "AirJetVectorEnv"),
])
@pytest.mark.parametrize("value", ["detector", "State", None, 3, ["state"]])
def test_bad_observation_option_is_refused(make, who, value):
    """AirJetEnv / AirJetVectorEnv(observation=...) not one of "state", "detectors", "state+detectors": InputError
    naming the argument and the accepted values."""
    with pytest.raises(InputError, match=rf"{who}: observation = .*expected one of 'state', 'detectors', "
                                         r"'state\+detectors'"):
        make(value)


@pytest.mark.parametrize("value", [0, -2, 1.5, True, "3", None])
def test_bad_num_envs_is_refused(value):
    """AirJetVectorEnv(num_envs) not a positive int: InputError naming num_envs."""
    with pytest.raises(InputError, match="num_envs = .*positive int"):
        AirJetVectorEnv(value)


# -- (d) Gymnasium's checker -----------------------------------------------------------------
@pytest.mark.parametrize("observation", OBSERVATIONS)
def test_gym_env_passes_the_checker_for_each_observation(observation):
    """AirJetEnv(observation=...): gymnasium.utils.env_checker.check_env passes for each option."""
    env = AirJetEnv("conveying", observation=observation)
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


# -- (e) strict actions and call order -------------------------------------------------------
def _ones(shape=(N, M), dtype=np.int64):
    return np.ones(shape, dtype=dtype)


def _with(value, at):
    a = _ones().astype(type(value)) if isinstance(value, float) else _ones()
    a[at] = value
    return a


@pytest.mark.parametrize("case,actions,match", [
    ("an entry -1", _with(-1, (1, 5)), r"actions\[1, 5\] = -1 is outside \{0, 1, 2\}"),
    ("an entry 3", _with(3, (2, M - 1)), rf"actions\[2, {M - 1}\] = 3 is outside \{{0, 1, 2\}}"),
    ("entries -1 and 3", np.r_[[_with(3, (0, 7))[0]], _ones((N - 1, M)) * -1],
     r"actions\[0, 7\] = 3 is outside .*\(193 entries outside\)"),
    ("floats 1.7", np.full((N, M), 1.7), "dtype float64"),
    ("floats with integer values", _ones(dtype=float), "dtype float64"),
    ("a bool array", _ones(dtype=bool), "dtype bool"),
    ("one sub-environment's action (M,)", _ones((M,)), r"shape \(96,\)"),
    ("N - 1 rows", _ones((N - 1, M)), r"shape \(2, 96\)"),
    ("M - 1 columns", _ones((N, M - 1)), r"shape \(3, 95\)"),
    ("the scalar 1", 1, r"actions = 1 \(a int\): shape \(\)"),
    ("nested lists with a bool", [[1] * M, [1] * 3 + [True] + [1] * (M - 4), [1] * M],
     r"actions\[1, 3\] = True \(bool\) is not an integer"),
    ("nested lists with a float", [[1] * M, [1] * M, [1] * (M - 1) + [2.0]],
     rf"actions\[2, {M - 1}\] = 2.0 \(float\) is not an integer"),
    ("a list of float arrays", [np.ones(M)] * N, r"actions\[0\] = .*numpy.ndarray of float64"),
    ("a list with 2**70", [[1] * M, [1] * M, [2**70] + [1] * (M - 1)], r"actions\[2, 0\] = 1180591620717411303424"),
    ("ragged lists", [[1] * M, [1] * (M - 1), [1] * M], "ragged"),
    ("None", None, r"\(a NoneType\)"),
])
def test_vector_actions_outside_the_space_are_refused(venv, case, actions, match):
    """AirJetVectorEnv.step, actions outside batch_space(MultiDiscrete([3] * M), N): InputError naming the entry; no
    plant moves."""
    venv.reset(seed=1)
    before = venv._plant.time.copy()
    with pytest.raises(InputError, match=match) as err:
        venv.step(actions)
    assert "{0, 1, 2}" in str(err.value) and "MultiDiscrete" in str(err.value)
    assert np.array_equal(venv._plant.time, before)
    venv.step(_ones())  # it goes on


def test_vector_actions_in_the_space_are_taken_in_any_integer_form(venv):
    """AirJetVectorEnv.step, actions as nested lists, tuples, any integer dtype, a list of arrays: accepted, the same
    step."""
    forms = [_ones() * 2, _ones(dtype=np.uint8) * 2, _ones(dtype=np.int8) * 2, [[2] * M] * N,
             tuple((2,) * M for _ in range(N)), [np.full(M, 2)] * N, venv.action_space.sample() * 0 + 2]
    results = []
    for actions in forms:
        venv.reset(seed=4)
        results.append(venv.step(actions)[0])
    assert all(np.array_equal(r, results[0]) for r in results)


def test_vector_call_order():
    """AirJetVectorEnv: step before reset raises ResetNeeded; close() twice is fine; step or reset after close raise
    ClosedEnvironmentError."""
    env = AirJetVectorEnv(2, "stabilization")
    m = env.single_action_space.shape[0]
    with pytest.raises(ResetNeeded, match=r"AirJetVectorEnv.step\(\) before reset\(\)"):
        env.step(np.ones((2, m), dtype=np.int64))
    env.reset(seed=0)
    env.step(np.ones((2, m), dtype=np.int64))
    env.close()
    env.close()
    assert env.closed
    with pytest.raises(ClosedEnvironmentError, match=r"step\(\) after close\(\)"):
        env.step(np.ones((2, m), dtype=np.int64))
    with pytest.raises(ClosedEnvironmentError, match=r"reset\(\) after close\(\)"):
        env.reset(seed=0)


def test_vector_step_after_a_failed_step_is_refused_until_reset(venv, monkeypatch):
    """AirJetVectorEnv.step after a step that raised (an FMI error, Ctrl-C): ResetNeeded until reset()."""
    venv.reset(seed=0)

    def broken(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(venv._plant, "step", broken)
    with pytest.raises(KeyboardInterrupt):
        venv.step(_ones())
    monkeypatch.undo()
    with pytest.raises(ResetNeeded, match=r"raised an error; call reset\(\)"):
        venv.step(_ones())
    venv.reset(seed=0)
    venv.step(_ones())


@pytest.mark.parametrize("seed", [-1, 1.5, "1", [1, 2], [1, -2, 3], [1, 2.0, 3], True])
def test_vector_bad_seed_is_refused(venv, seed):
    """AirJetVectorEnv.reset(seed=...) not None, an int >= 0 or a list of num_envs seeds: InputError naming the seed;
    the environments go on."""
    venv.reset(seed=0)
    before = venv._plant.time.copy()
    with pytest.raises(InputError, match=r"seed = .*expected None, an int >= 0"):
        venv.reset(seed=seed)
    assert np.array_equal(venv._plant.time, before)
    venv.step(_ones())


def test_vector_bad_start_option_is_refused_before_any_change(venv):
    """AirJetVectorEnv.reset(options={"start": {...}}) with an unknown start value: InputError; the environments go
    on."""
    venv.reset(seed=0)
    before = venv._plant.time.copy()
    with pytest.raises(InputError, match="unknown start value"):
        venv.reset(seed=0, options={"start": {"z0": 1.0}})
    assert np.array_equal(venv._plant.time, before)
    venv.step(_ones())


# -- (f) determinism ---------------------------------------------------------------------------
def test_vector_env_is_deterministic_by_seed():
    """AirJetVectorEnv.reset(seed=s): the same trajectory (autoresets included) again and in another instance; another
    seed, another."""
    a, b = AirJetVectorEnv(N, "conveying"), AirJetVectorEnv(N, "conveying")
    actions = np.random.default_rng(0).integers(0, 3, size=(150, N, M))

    def trajectory(env, seed):
        out = [env.reset(seed=seed)[0]]
        for act in actions:
            obs, rew, term, trunc, _ = env.step(act)
            out.append(np.c_[obs, rew, term, trunc])
        return np.array([np.resize(o, (N, 9)) for o in out])

    try:
        first = trajectory(a, 7)
        assert np.array_equal(trajectory(a, 7), first)
        assert np.array_equal(trajectory(b, 7), first)
        other = trajectory(b, 8)
        assert not np.array_equal(other[0], first[0]) and not np.array_equal(other, first)
        assert np.array_equal(trajectory(b, [7, 8, 9])[:, 0], first[:, 0])  # sub-environment 0 has seed 7 both times
    finally:
        a.close()
        b.close()
