"""The environments as RL libraries expect them: render modes, the time limit in the spec, PettingZoo's AEC side
and global state, RecordVideo (issue 43).

Frames are checked against the state they draw (the part's disc where x and y put it, the jets of the command
that acted); rendering changes no trajectory; ``gym.make``'s TimeLimit is the one limit of a made environment.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

from airjet_ctrl.controller import actions_of_valves
from airjet_ctrl.errors import InputError
from co_sim.core.controllers import make_controller
from co_sim.core.drawing import COLOURS
from co_sim.core.fmu_files import fmu_period
from co_sim.core.tasks import get_task
from co_sim.interop import airjet_local_v0
from co_sim.interop.envs import (
    GYM_IDS,
    AirJetEnv,
    AirJetLocalParallelEnv,
    AirJetVectorEnv,
    ResetNeeded,
    episode_steps,
)

IDS = sorted(GYM_IDS)


def _centroid(frame: np.ndarray, colour) -> tuple[float, float]:
    """(column, row) of the pixels of ``colour`` (within 30 of it, summed over RGB)."""
    mask = np.abs(frame.astype(int) - np.array(colour)).sum(axis=2) < 30
    rows, cols = np.nonzero(mask)
    assert len(rows) > 50, "the part is not in the frame"
    return float(cols.mean()), float(rows.mean())


def _pixels(frame: np.ndarray, colour) -> int:
    return int((np.abs(frame.astype(int) - np.array(colour)).sum(axis=2) < 30).sum())


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
@pytest.mark.parametrize("env_id", IDS)
def test_gymnasiums_checker_passes_every_id_in_every_render_mode_with_no_warning(env_id, render_mode):
    env = gym.make(env_id, render_mode=render_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    assert [str(w.message) for w in caught] == []
    assert env.unwrapped.render_mode == render_mode
    env.close()


def test_the_metadata_lists_the_modes_and_the_plants_frame_rate():
    for env in (AirJetEnv("stabilization"), AirJetLocalParallelEnv(), AirJetVectorEnv(2, "conveying")):
        assert "rgb_array" in env.metadata["render_modes"]
        assert env.metadata["render_fps"] == round(1 / fmu_period(env._ep.task.fmu if hasattr(env, "_ep")
                                                                  else env.task.fmu)) == 100
        env.close()


@pytest.mark.parametrize("make", [lambda: AirJetEnv("stabilization", render_mode="human"),
                                  lambda: AirJetVectorEnv(2, "stabilization", render_mode="human"),
                                  lambda: AirJetLocalParallelEnv(render_mode="human")],
                         ids=["AirJetEnv", "AirJetVectorEnv", "AirJetLocalParallelEnv"])
def test_human_rendering_is_refused_in_one_line_where_no_window_can_open(make, monkeypatch):
    """``render_mode="human"`` without a display: InputError naming it and the way out, before any FMU loads."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(InputError, match=r"render_mode = 'human' needs a display.*rgb_array") as e:
        make()
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("render_mode", ["RGB", 3, "ansi"])
def test_an_unknown_render_mode_is_refused_naming_the_modes(render_mode):
    """An unknown ``render_mode`` (AirJetEnv; the three environments share the check): InputError naming it and the
    modes, before any FMU loads."""
    with pytest.raises(InputError, match=r"render_mode = .*expected None or one of 'rgb_array', 'human'"):
        AirJetEnv("stabilization", render_mode=render_mode)


def test_human_rendering_shows_the_rgb_array_frame_in_a_window_at_each_step(monkeypatch):
    """With a display (faked here over matplotlib's Agg canvas), reset and step draw the frame that rgb_array
    returns for the same run, and wait one period of the plant."""
    import matplotlib.pyplot as plt

    monkeypatch.setenv("DISPLAY", ":99")
    plt.switch_backend("Agg")
    pauses = []
    monkeypatch.setattr(plt, "pause", lambda s: pauses.append(s))
    monkeypatch.setattr(plt, "show", lambda *a, **k: None)
    human, frames = AirJetEnv("conveying", render_mode="human"), AirJetEnv("conveying", render_mode="rgb_array")
    try:
        assert human.reset(seed=4)[0].tolist() == frames.reset(seed=4)[0].tolist()
        action = np.full(human.action_space.shape, 2)
        for _ in range(3):
            human.step(action)
            frames.step(action)
        assert human.render() is None
        shown = np.asarray(human._renderer._window[1].get_array())
        assert np.array_equal(shown, frames.render())
        assert pauses == [human._ep.period] * 4  # reset and three steps
    finally:
        human.close()
        frames.close()
        plt.close("all")


@pytest.mark.parametrize("env_id", IDS)
def test_the_spec_carries_the_tasks_time_limit(env_id):
    task = get_task(GYM_IDS[env_id])
    assert gym.spec(env_id).max_episode_steps == episode_steps(task, fmu_period(task.fmu)) == 1000


def _dvf_run(env, n_steps: int, seed: int = 2) -> tuple[int, bool, bool]:
    """Steps of the dynamic vector field until the end or ``n_steps``: (steps, terminated, truncated)."""
    obs, _ = env.reset(seed=seed, options={"start": {"y0": 9.0, "vy0": 0.0}})
    controller = make_controller("dvf", env.unwrapped.simulation)
    controller.reset(np.random.default_rng(0))
    for k in range(1, n_steps + 1):
        obs, _, terminated, truncated, _ = env.step(actions_of_valves(controller.act(obs)))
        if terminated or truncated:
            return k, terminated, truncated
    return n_steps, False, False


def test_gym_make_truncates_at_max_episode_steps_and_its_timelimit_is_the_one_limit():
    """With the stabilization field holding the part, gym.make's TimeLimit truncates at the spec's 1000 steps, at 30
    when asked, and a longer one runs past the task's 1000 (the environment then sets no limit of its own), none with
    -1; made directly, the environment truncates at 1000 itself."""
    env_id = "AirJet/Stabilization-v0"
    for make, want in [(lambda: gym.make(env_id), (1000, False, True)),
                       (lambda: gym.make(env_id, max_episode_steps=30), (30, False, True)),
                       (lambda: gym.make(env_id, max_episode_steps=1100), (1100, False, True)),
                       (lambda: gym.make(env_id, max_episode_steps=-1), (1200, False, False)),
                       (lambda: AirJetEnv("stabilization"), (1000, False, True))]:
        env = make()
        assert _dvf_run(env, 1200) == want, want
        env.close()


def test_a_frame_draws_the_part_where_the_state_puts_it_and_the_jets_of_the_command_that_acted():
    env = gym.make("AirJet/Conveying-v0", render_mode="rgb_array")
    try:
        env.reset(seed=3)
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
        assert _pixels(frame, COLOURS["jet"]) == 0  # before the first step: valves closed
        unwrapped = env.unwrapped
        for k in range(6):
            env.step(np.full(env.action_space.shape, 2))  # every valve +1
            frame = env.render()
            x, y = unwrapped._ep.state[:2]
            col, row = _centroid(frame, COLOURS["part"])
            want = unwrapped._renderer.to_pixel(x, y)
            assert abs(col - want[0]) < 2.0 and abs(row - want[1]) < 2.0, (k, (col, row), want)
            assert _pixels(frame, COLOURS["jet"]) > 1000
        env.step(np.full(env.action_space.shape, 1))  # every valve closed
        assert _pixels(env.render(), COLOURS["jet"]) == 0
    finally:
        env.close()


def test_rendering_changes_no_trajectory_and_the_same_seed_gives_the_same_frames():
    envs = [AirJetEnv("conveying", render_mode=mode) for mode in (None, "rgb_array", "rgb_array")]
    try:
        runs = []
        for env in envs:
            rng = np.random.default_rng(7)
            obs, _ = env.reset(seed=11)
            run = [obs]
            frames = [env.render()] if env.render_mode else []
            for _ in range(40):
                obs, reward, terminated, truncated, _ = env.step(rng.integers(0, 3, env.action_space.shape))
                run.append(np.r_[obs, reward])
                if env.render_mode:
                    frames.append(env.render())
                if terminated or truncated:
                    break
            runs.append((np.concatenate(run), frames))
        assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[1][0], runs[2][0])
        assert len(runs[1][1]) > 1 and all(np.array_equal(a, b) for a, b in zip(runs[1][1], runs[2][1]))
    finally:
        for env in envs:
            env.close()


def test_gymnasiums_render_benchmark_runs():
    """gymnasium.utils.performance.benchmark_render (it raised NotImplementedError before render modes)."""
    from gymnasium.utils.performance import benchmark_render

    env = gym.make("AirJet/Conveying-v0", render_mode="rgb_array")
    env.reset(seed=1)
    assert benchmark_render(env.unwrapped, target_duration=0.2) > 1.0  # frames per second
    env.close()


def test_render_out_of_order_or_without_a_mode():
    env = AirJetEnv("stabilization", render_mode="rgb_array")
    with pytest.raises(ResetNeeded, match="before reset"):
        env.render()
    env.close()
    plain = AirJetEnv("stabilization")
    plain.reset(seed=1)
    with pytest.warns(UserWarning, match="without a render mode"):
        assert plain.render() is None
    plain.close()


def test_the_vector_envs_frames_are_each_sub_environments_frame():
    vec = AirJetVectorEnv(2, "conveying", render_mode="rgb_array")
    singles = [AirJetEnv("conveying", render_mode="rgb_array") for _ in range(2)]
    try:
        vec.reset(seed=5)
        for i, env in enumerate(singles):
            env.reset(seed=5 + i)
        actions = np.random.default_rng(3).integers(0, 3, vec.action_space.shape)
        for _ in range(2):
            vec.step(actions)
            for i, env in enumerate(singles):
                env.step(actions[i])
        frames = vec.render()
        assert len(frames) == 2
        for i, env in enumerate(singles):
            assert np.array_equal(frames[i], env.render()), i
    finally:
        vec.close()
        for env in singles:
            env.close()


def test_gym_make_vec_passes_the_time_limit_and_the_render_mode_to_the_vector_env():
    vec = gym.make_vec("AirJet/Stabilization-v0", num_envs=2, render_mode="rgb_array")
    try:
        assert isinstance(vec.unwrapped, AirJetVectorEnv) and vec.unwrapped.n_max == 1000
        vec.reset(seed=1)
        assert len(vec.render()) == 2
    finally:
        vec.close()


@pytest.mark.parametrize("limit", [0, -5, 2.5, True, "1000"])
def test_a_vector_env_time_limit_that_is_not_a_positive_int_is_refused(limit):
    """``AirJetVectorEnv(max_episode_steps=...)`` not a positive int: InputError naming it, before any FMU loads."""
    with pytest.raises(InputError, match=r"max_episode_steps = .*: expected a positive int"):
        AirJetVectorEnv(2, "stabilization", max_episode_steps=limit)


def test_pettingzoos_aec_api_test_passes_on_the_conversion_and_the_parallel_tests_on_the_env():
    parallel_api_test(airjet_local_v0.parallel_env(), num_cycles=60)
    parallel_seed_test(lambda: airjet_local_v0.parallel_env())
    api_test(parallel_to_aec(AirJetLocalParallelEnv()), num_cycles=30, verbose_progress=False)
    api_test(airjet_local_v0.env(render_mode="rgb_array"), num_cycles=10, verbose_progress=False)


def test_local_observations_are_numpy_integers_and_state_is_the_parts_state():
    env, central = AirJetLocalParallelEnv(render_mode="rgb_array"), AirJetEnv("conveying-local")
    try:
        with pytest.raises(ResetNeeded):
            env.state()
        obs, _ = env.reset(seed=9)
        want, _ = central.reset(seed=9)
        sample = env.observation_space("nozzle_1").sample()
        assert {type(o) for o in obs.values()} == {type(sample)} == {np.int64}
        assert all(env.observation_space(a).contains(o) for a, o in obs.items())
        state = env.state()
        assert env.state_space.contains(state) and state.dtype == np.float64
        assert np.array_equal(state, want)  # the same seed, the same start
        env.step({a: 1 for a in env.agents})
        central.step(np.ones(central.action_space.shape, int))
        assert np.array_equal(env.state(), central._ep.state)
        frame = env.render()
        x, y = env.state()[:2]
        col, row = _centroid(frame, COLOURS["part"])
        want_px = env._renderer.to_pixel(x, y)
        assert abs(col - want_px[0]) < 2.0 and abs(row - want_px[1]) < 2.0
        assert env.metadata["name"] == "airjet_local_v0"
    finally:
        env.close()
        central.close()


def test_record_video_records_a_run(tmp_path):
    """Gymnasium's RecordVideo over ``render_mode="rgb_array"`` (its writer, moviepy, when installed)."""
    pytest.importorskip("moviepy", reason="RecordVideo's writer (pip install 'airjet[sb3]' brings moviepy)")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("AirJet/Conveying-v0", render_mode="rgb_array", max_episode_steps=25),
                      video_folder=str(tmp_path / "videos"), episode_trigger=lambda episode: True, disable_logger=True)
    env.reset(seed=1)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.full(env.action_space.shape, 2))
        done = terminated or truncated
    env.close()
    videos = sorted((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_stable_baselines3s_checker_passes_where_it_is_installed():
    env_checker = pytest.importorskip("stable_baselines3.common.env_checker",
                                      reason="stable-baselines3 is the [sb3] extra")
    for env_id in IDS:
        env = gym.make(env_id, render_mode="rgb_array")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            env_checker.check_env(env.unwrapped, warn=True)
        assert not [w for w in caught if "render" in str(w.message).lower()], [str(w.message) for w in caught]
        env.close()
