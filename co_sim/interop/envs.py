"""Gymnasium and PettingZoo environments over the AirJet FMU, for RL libraries of your own.

:class:`AirJetEnv` and :class:`AirJetLocalParallelEnv` wrap the same
:class:`co_sim.core.master.Simulation` (the master's plant wrapper and the paper's tasks);
:class:`AirJetVectorEnv` runs ``num_envs`` copies of :class:`AirJetEnv` on one
:class:`co_sim.core.batch.BatchPlant`, all stepped in one call into C.  One ``step`` is one
sample period T of the FMU (its default step, 0.01 s).

Every environment renders (``render_mode="rgb_array"``: the frame of the current period, an (H, W, 3) uint8
array; ``"human"``: the same frame in a matplotlib window) with the drawing of ``airjet animate``
(:class:`co_sim.core.drawing.RunDrawing`); with ``render_mode=None`` nothing is drawn or made.  The
registered ids carry the task's time limit as ``max_episode_steps``: ``gym.make`` puts Gymnasium's
``TimeLimit`` over the environment, which is then the one limit.
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Mapping

import gymnasium
import numpy as np
from gymnasium import error as gym_error
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from pettingzoo import ParallelEnv

from airjet_ctrl.controller import N_ACTIONS, VALVE_COMMANDS, valves_of_actions
from airjet_ctrl.errors import AirJetError, InputError
from airjet_ctrl.local import N_LOCAL_OBS, local_observations
from co_sim.core.batch import BatchSimulation
from co_sim.core.fmu_files import fmu_period
from co_sim.core.master import TO_OBSERVATION, Simulation
from co_sim.core.tasks import get_task

from .env_checks import INT_TYPES, checked_actions, is_action, kind, listing, short, unsigned
from .env_frames import RENDER_MODES, RENDER_MODES_HERE, Renderer, checked_render_mode, instance_metadata

__all__ = ["AirJetEnv", "AirJetVectorEnv", "AirJetLocalParallelEnv", "ResetNeeded", "ClosedEnvironmentError", "GYM_IDS",
           "OBSERVATIONS", "RENDER_MODES", "RENDER_MODES_HERE", "episode_steps"]

#: the observation options of the Gymnasium environments
OBSERVATIONS = ("state", "detectors", "state+detectors")

#: bounds of the state observation: mm, mm, rad, mm/s, mm/s, rad/s, far beyond any run
_STATE_BOUND = np.array([1e4, 1e4, 1e6, 1e4, 1e4, 1e6])
class ResetNeeded(AirJetError, gym_error.ResetNeeded):
    """``step`` out of the API's order (before ``reset``, after the end): Gymnasium's error, and an AirJetError."""


class ClosedEnvironmentError(AirJetError, gym_error.ClosedEnvironmentError):
    """``reset`` or ``step`` after ``close``: Gymnasium's error, and an AirJetError."""


def _observation_option(observation, who: str) -> str:
    """``observation`` if it is one of :data:`OBSERVATIONS`, else InputError naming the argument."""
    if isinstance(observation, str) and observation in OBSERVATIONS:
        return observation
    raise InputError(f"{who}: observation = {short(observation)}: expected one of "
                     f"{', '.join(map(repr, OBSERVATIONS))}")


def _observation_space(observation: str, n_detectors: int) -> spaces.Space:
    """One environment's observation space for an observation option."""
    state = spaces.Box(-_STATE_BOUND, _STATE_BOUND, dtype=np.float64)
    if observation == "state":
        return state
    detectors = spaces.MultiBinary(n_detectors)
    return detectors if observation == "detectors" else spaces.Dict({"state": state, "detectors": detectors})


def _observation(observation: str, state: np.ndarray, sensors) -> object:
    """The observation (fresh arrays) of a state (mm, rad) and detectors (bool; a callable is read only if needed)."""
    if observation == "state":
        return state.copy()
    detectors = (sensors() if callable(sensors) else sensors).astype(np.int8)
    return detectors if observation == "detectors" else {"state": state.copy(), "detectors": detectors}


def episode_steps(task, period: float) -> int:
    """The task's time limit in steps of the plant: its duration over the FMU's period."""
    return int(round(task.max_duration / period))


class _Episode:
    """The bookkeeping both environments share: start, step, reward, termination, truncation.

    It also keeps the call order both APIs prescribe: ``step`` only between a ``reset`` and
    the end of that episode (terminated or truncated), nothing after ``close``.
    """

    def __init__(self, task: str, parameters: dict | None):
        self.task = get_task(task)
        self.sim = Simulation(self.task, parameters)
        self.layout = self.sim.layout
        self.period = self.sim.period
        #: the task's time limit, periods; None: no limit of its own (a TimeLimit wrapper's)
        self.n_max = episode_steps(self.task, self.period)
        #: the command applied over the period that ended (closed before the first step)
        self.valves = np.zeros(self.layout.n_nozzles, np.int8)
        #: "new" (no reset yet), "running", "terminated", "truncated", "failed" (a step raised) or "closed"
        self.phase = "new"

    def check_reset(self, who: str) -> None:
        if self.phase == "closed":
            raise ClosedEnvironmentError(f"{who}.reset() after close(): the environment's FMU is unloaded; "
                                         f"create a new {who}")

    def check_step(self, who: str) -> None:
        """Refuse a step out of order (before reset, after the end, after close), as Gymnasium prescribes."""
        if self.phase == "running":
            return
        if self.phase == "new":
            raise ResetNeeded(f"{who}.step() before reset(): call reset() first")
        if self.phase == "closed":
            raise ClosedEnvironmentError(f"{who}.step() after close(): the environment's FMU is unloaded; "
                                         f"create a new {who}")
        if self.phase == "failed":
            raise ResetNeeded(f"{who}.step(): step {self.k + 1} raised an error; call reset() before stepping again")
        raise ResetNeeded(f"{who}.step(): the episode ended ({self.phase} at step {self.k}, "
                          f"t = {self.k * self.period:g} s); call reset() before stepping again")

    def start(self, rng: np.random.Generator, options: dict | None) -> np.ndarray:
        start = self.task.start(self.layout, rng, **dict((options or {}).get("start", {})))
        start["seed"] = int(rng.integers(0, 2**31 - 1))
        self.sim.start_episode(start)
        self.k = 0
        self.state = self.sim.observation()
        self.valves[:] = 0
        self.phase = "running"
        return self.state

    def step(self, valves: np.ndarray):
        prev = self.state
        try:
            self.sim.plant.step(valves)  # exactly as the master's loop steps: one period
        except BaseException:  # an FMI error or Ctrl-C mid-step: the plant's state is not this episode's any more
            self.phase = "failed"
            raise
        self.k += 1
        self.valves = valves
        self.state = self.sim.observation()
        reward = float(self.task.reward(self.state, prev, self.layout))
        terminated = bool(self.task.terminated(self.state, self.layout))
        truncated = not terminated and self.n_max is not None and self.k >= self.n_max
        info = {"time_s": self.k * self.period}
        if terminated:
            info["success"] = self.task.success(self.state, prev, self.layout)
            self.phase = "terminated"
        elif truncated:
            self.phase = "truncated"
        return reward, terminated, truncated, info

    def frame(self, renderer: Renderer) -> np.ndarray:
        """The frame of the current period."""
        return renderer.frame(self.state, self.valves, lambda: self.sim.plant.sensors, self.k * self.period)

    def render(self, renderer: Renderer, who: str):
        """``render()`` of an environment over this episode: the frame (rgb_array), None (human: drawn at each
        step; no render mode: with a warning), ResetNeeded before the first reset."""
        if renderer.render_mode is None:
            gymnasium.logger.warn(f"{who}.render() without a render mode: make the environment with "
                                  f"render_mode='rgb_array' (or 'human')")
            return None
        if self.phase == "new":
            raise ResetNeeded(f"{who}.render() before reset(): call reset() first")
        return self.frame(renderer) if renderer.render_mode == "rgb_array" else None

    def show(self, renderer: Renderer) -> None:
        """The frame in the window, for ``render_mode="human"`` (after a reset or a step)."""
        if renderer.render_mode == "human":
            renderer.show(self.frame(renderer))

    def close(self) -> None:
        self.phase = "closed"
        self.sim.close()  # a second close is a no-op (Plant.close is idempotent)


class AirJetEnv(gymnasium.Env):
    """Centralized view of an AirJet task: the broadcast state in, all valves out.

    ==============  ==========================================================
    Observation     by ``observation``: ``"state"`` (default): ``Box(6)``, x, y (mm),
                    theta (rad), vx, vy (mm/s), omega (rad/s); ``"detectors"``:
                    ``MultiBinary(D)``, the FMU's ``sensor[1..D]`` bits (int8 0/1);
                    ``"state+detectors"``: ``Dict({"state": Box(6), "detectors":
                    MultiBinary(D)})``
    Action          ``MultiDiscrete([3] * M)``: per nozzle 0, 1, 2 = valve -1, 0, +1;
                    exactly that space: an integer array (any integer dtype, or a list
                    or tuple of ints) of shape ``(M,)`` with entries in {0, 1, 2}.
                    Anything else (-1, 3, a scalar, floats even with integer values,
                    bools, another shape) raises ``InputError`` naming the entry, and
                    the plant does not move
    Reward          the task's: eq. (12) (stabilization) or eq. (13) (conveying)
    Start           the task's start; ``options={"start": {"vx0": -30}}`` fixes values (mm, mm/s)
    Termination     the centre leaves the task's area
    Truncation      the task's time limit (10 s = 1000 steps): the registered ids'
                    ``spec.max_episode_steps``, so ``gym.make`` puts a ``TimeLimit``
                    over the environment and that wrapper is the one limit
                    (``gym.make(id, max_episode_steps=N)`` changes it, ``-1`` removes
                    it); made directly, the environment truncates at the task's limit
                    itself
    After the end   ``step`` after ``terminated`` or ``truncated``, or before the first
                    ``reset``, raises ``gymnasium.error.ResetNeeded`` until ``reset``
    Seeding         ``reset(seed=s)``: the same start and, for the same actions, the
                    same trajectory (the FMU's failure seed is drawn from the seed),
                    rendering or not
    Rendering       ``render_mode="rgb_array"``: ``render()`` returns the frame of the
                    current period, an (H, W, 3) uint8 array drawn as ``airjet animate``
                    draws (the part, the jets of the command of the period that ended,
                    the covered detectors); ``"human"``: the frame in a matplotlib
                    window after every ``reset`` and ``step`` (refused in one line
                    where there is no display); ``None`` (default): nothing drawn.
                    ``metadata["render_modes"]``: the modes this machine has ("human"
                    only with a display); ``metadata["render_fps"]``: the plant's periods
                    per second
    Close           ``close()`` twice is fine; ``step`` or ``reset`` after it raise
                    ``gymnasium.error.ClosedEnvironmentError``
    Arguments       ``task`` ("stabilization", "conveying", "conveying-local"),
                    ``parameters``: FMU parameters (SI), ``observation`` ("state",
                    "detectors", "state+detectors"), ``render_mode`` (None, "rgb_array",
                    "human"); anything else raises ``InputError``
    ==============  ==========================================================

    Version history: v0 (AirJet 0.1); strict actions and call order (AirJet 0.1);
    the ``observation`` option (AirJet 0.1); render modes and the time limit in the
    spec (AirJet 0.1).
    """

    metadata = {"render_modes": list(RENDER_MODES_HERE), "render_fps": None}

    def __init__(self, task: str = "conveying", parameters: dict | None = None, observation: str = "state",
                 render_mode: str | None = None):
        self._observation = _observation_option(observation, "AirJetEnv")
        self.render_mode = checked_render_mode(render_mode, "AirJetEnv")
        self._ep = _Episode(task, parameters)
        self.metadata = instance_metadata(type(self).metadata, self._ep.period)
        self._renderer = Renderer(self.render_mode, self._ep.sim, "AirJetEnv")
        m = self._ep.layout.n_nozzles
        self.observation_space = _observation_space(self._observation, self._ep.layout.n_detectors)
        self.action_space = spaces.MultiDiscrete([N_ACTIONS] * m)
        self._expected = (f"expected an integer array of shape ({m},) with entries in {{0, 1, 2}} "
                          f"(MultiDiscrete([3] * {m}); 0, 1, 2 = valve -1, 0, +1)")

    @property
    def simulation(self) -> Simulation:
        """The :class:`~co_sim.core.master.Simulation` under the environment: its task, layout and plant, for
        AirJet's own controllers on the same plant (``co_sim.make_controller("dvf", env.unwrapped.simulation)``)."""
        return self._ep.sim

    def _observe(self):
        return _observation(self._observation, self._ep.state, lambda: self._ep.sim.plant.sensors)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._ep.check_reset("AirJetEnv")
        super().reset(seed=seed)
        if self.spec is not None:
            self._ep.n_max = None  # made by gym.make (it sets the spec): the TimeLimit it put on is the one limit
        self._ep.start(self.np_random, options)
        self._ep.show(self._renderer)
        return self._observe(), {}

    def step(self, action):
        self._ep.check_step("AirJetEnv")
        reward, terminated, truncated, info = self._ep.step(valves_of_actions(self._action(action)))
        self._ep.show(self._renderer)
        return self._observe(), reward, terminated, truncated, info

    def render(self):
        """The frame of the current period (``render_mode="rgb_array"``): an (H, W, 3) uint8 array; None for
        ``"human"`` (drawn at each step) and, with a warning, for no render mode."""
        return self._ep.render(self._renderer, "AirJetEnv")

    def _action(self, action) -> np.ndarray:
        """``action`` as an integer array in the action space, or InputError (nothing truncated or wrapped)."""
        return checked_actions(action, self.action_space.shape, "action", self._expected)

    def close(self):
        self._renderer.close()
        self._ep.close()


class AirJetVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` copies of :class:`AirJetEnv` stepped together: one batched plant step per ``step``.

    The sub-environments are the instances of one :class:`co_sim.core.batch.BatchPlant` (one FMU
    extracted and loaded once); ``step`` advances all of them in a single call into C, and
    Python does per-sub-environment work only when one of them resets.  For the same seeds
    and actions it gives, bit for bit, the observations, rewards, terminations,
    truncations and infos of ``gymnasium.vector.SyncVectorEnv([lambda: AirJetEnv(task,
    parameters, observation)] * num_envs, autoreset_mode=AutoresetMode.NEXT_STEP)``.

    ==============  ==========================================================
    Observation     ``batch_space`` of :class:`AirJetEnv`'s for ``observation``:
                    ``"state"``: ``Box`` of shape (num_envs, 6); ``"detectors"``:
                    ``MultiBinary((num_envs, D))`` (int8 0/1); ``"state+detectors"``:
                    ``Dict`` of those two
    Action          ``batch_space(MultiDiscrete([3] * M), num_envs)``: an integer array
                    (or nested lists of ints) of shape ``(num_envs, M)`` with entries in
                    {0, 1, 2}.  Anything else (-1, 3, floats even with integer values,
                    bools, another shape) raises ``InputError`` naming the entry
                    (``actions[i, j]``), and no plant moves
    Reward          per sub-environment, the task's (as :class:`AirJetEnv`); float64 (num_envs,)
    Autoreset       next step (``metadata["autoreset_mode"]`` is
                    ``AutoresetMode.NEXT_STEP``): when sub-environment i ended
                    (terminated or truncated) at step t, step t + 1 ignores its action,
                    resets it (its own generator: a new start and failure seed) and
                    returns its reset observation with reward 0, terminated False and
                    truncated False; its ``time_s`` is left out (``_time_s[i]`` False)
    Infos           as SyncVectorEnv gathers :class:`AirJetEnv`'s: ``time_s`` (float64)
                    of the sub-environments that stepped and ``success`` of those that
                    terminated, each with its mask ``_time_s``, ``_success``; ``{}`` at
                    ``reset``
    Seeding         ``reset(seed=s)`` seeds sub-environment i with s + i, a list of
                    ``num_envs`` seeds (int or None) each with its own; each keeps its
                    numpy Generator (``gymnasium.utils.seeding.np_random``, as
                    :class:`AirJetEnv`) for its starts and failure seeds, autoresets
                    included; ``reset()`` goes on with the generators
    Reset options   ``{"start": {...}}`` as :class:`AirJetEnv` (every sub-environment;
                    not the autoresets), ``{"reset_mask": mask}`` (bool, (num_envs,)):
                    reset those sub-environments only (the observation of the others
                    is their current one)
    Call order      ``step`` before the first ``reset``, or after a ``step`` that raised
                    (an FMI error, Ctrl-C), raises ``gymnasium.error.ResetNeeded``;
                    ``close()`` twice is fine, ``step`` or ``reset`` after it raise
                    ``gymnasium.error.ClosedEnvironmentError``
    Time limit      ``max_episode_steps`` (``gym.make_vec`` passes the spec's): each
                    sub-environment is truncated after that many steps; None: the
                    task's (10 s = 1000 steps)
    Rendering       ``render_mode="rgb_array"``: ``render()`` returns a tuple of
                    ``num_envs`` frames, each :class:`AirJetEnv`'s of that
                    sub-environment; ``"human"``: them tiled in one matplotlib window
                    after every ``reset`` and ``step``; None (default): nothing drawn
    Arguments       ``num_envs`` (a positive int), ``task``, ``parameters``,
                    ``observation``, ``render_mode`` as :class:`AirJetEnv`,
                    ``max_episode_steps`` (a positive int or None)
    ==============  ==========================================================

    Version history: v0 (AirJet 0.1); render modes and ``max_episode_steps`` (AirJet 0.1).
    """

    metadata = {"render_modes": list(RENDER_MODES_HERE), "render_fps": None, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, task: str = "conveying", parameters: dict | None = None,
                 observation: str = "state", render_mode: str | None = None, max_episode_steps: int | None = None):
        if not (isinstance(num_envs, (int, np.integer)) and not isinstance(num_envs, (bool, np.bool_))
                and num_envs >= 1):
            raise InputError(f"AirJetVectorEnv: num_envs = {short(num_envs)}: expected a positive int")
        if max_episode_steps is not None and not (isinstance(max_episode_steps, (int, np.integer))
                                                  and not isinstance(max_episode_steps, (bool, np.bool_))
                                                  and max_episode_steps >= 1):
            raise InputError(f"AirJetVectorEnv: max_episode_steps = {short(max_episode_steps)}: expected a "
                             f"positive int, or None for the task's time limit")
        self._observation = _observation_option(observation, "AirJetVectorEnv")
        self.render_mode = checked_render_mode(render_mode, "AirJetVectorEnv")
        self.num_envs = n = int(num_envs)
        self.task = get_task(task)
        self._phase = "new"  # "new", "running", "failed" (a step or reset raised), "closed"
        self._sim = BatchSimulation(self.task, n, parameters)
        self._plant = self._sim.plant
        self.layout = self._sim.layout
        self.period = self._sim.period
        self.n_max = episode_steps(self.task, self.period) if max_episode_steps is None else int(max_episode_steps)
        self.metadata = instance_metadata(type(self).metadata, self.period)
        self._renderer = Renderer(self.render_mode, self._sim, "AirJetEnv")  # its sub-environments
        self._valves = np.zeros((n, self.layout.n_nozzles), np.int8)  # the commands of the period that ended
        m = self.layout.n_nozzles
        self.single_observation_space = _observation_space(self._observation, self.layout.n_detectors)
        self.single_action_space = spaces.MultiDiscrete([N_ACTIONS] * m)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._detectors = self._observation != "state"
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._state = np.zeros((n, 6))
        self._k = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=bool)
        self._expected = (f"expected an integer array of shape ({n}, {m}) with entries in {{0, 1, 2}} "
                          f"(batch_space of MultiDiscrete([3] * {m}); 0, 1, 2 = valve -1, 0, +1)")

    # -- resets ----------------------------------------------------------------------
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        """Reset every sub-environment (or those of ``options["reset_mask"]``): observations, ``{}``."""
        if self._phase == "closed":
            raise ClosedEnvironmentError("AirJetVectorEnv.reset() after close(): the environments' FMU is "
                                         "unloaded; create a new AirJetVectorEnv")
        n = self.num_envs
        seeds = self._seeds(seed)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            rows = range(n)
        else:
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,) and mask.any()):
                raise InputError(f"AirJetVectorEnv.reset: options['reset_mask'] = {short(mask)}: expected a numpy "
                                 f"bool array of shape ({n},) with at least one True")
            if self._phase != "running" and not mask.all():
                raise ResetNeeded("AirJetVectorEnv.reset: a reset_mask needs every sub-environment started: "
                                  "call reset() without one first")
            rows = np.flatnonzero(mask)
        start = dict(options.get("start", {}))
        self.task.start(self.layout, np.random.default_rng(0), **dict(start))  # bad start values: before any change
        try:
            for i in rows:
                if seeds[i] is not None or self._rngs[i] is None:
                    self._rngs[i] = seeding.np_random(seeds[i])[0]
                self._begin(int(i), start)
        except BaseException:
            self._phase = "failed"
            raise
        self._phase = "running"
        if self.render_mode == "human":
            self._show()
        return self._observe(), {}

    def _seeds(self, seed) -> list:
        """Each sub-environment's seed (None or an int >= 0), or InputError before any change."""
        n = self.num_envs

        def is_seed(s) -> bool:
            return isinstance(s, (int, np.integer)) and not isinstance(s, (bool, np.bool_)) and s >= 0

        if seed is None:
            return [None] * n
        if is_seed(seed):
            return [int(seed) + i for i in range(n)]
        if isinstance(seed, (list, tuple)) and len(seed) == n and all(s is None or is_seed(s) for s in seed):
            return [None if s is None else int(s) for s in seed]
        raise InputError(f"AirJetVectorEnv.reset: seed = {short(seed)}: expected None, an int >= 0 "
                         f"(sub-environment i gets seed + i) or a list of {n} seeds (ints >= 0 or None)")

    def _begin(self, i: int, start: dict | None) -> None:
        """Sub-environment i at the start of a new episode drawn from its generator."""
        self._sim._start(i, self._rngs[i], start, True)
        np.multiply(self._plant.outputs[i, :6], TO_OBSERVATION, out=self._state[i])
        if self._detectors:
            self._plant.read_sensors(i)
        self._k[i] = 0
        self._valves[i] = 0
        self._autoreset[i] = False

    def _observe(self):
        return _observation(self._observation, self._state, self._plant.sensors)

    # -- the period ------------------------------------------------------------------
    def step(self, actions):
        """One period of every sub-environment (the ended ones reset instead): obs, rewards, terminations,
        truncations, infos."""
        if self._phase != "running":
            self._refuse_step()
        a = checked_actions(actions, self.action_space.shape, "actions", self._expected)
        auto = self._autoreset
        resetting = auto.any()
        active = ~auto
        plant, task, layout = self._plant, self.task, self.layout
        try:
            commands = VALVE_COMMANDS[a]
            plant.step(commands, active if resetting else None, sensors=self._detectors)
        except BaseException:  # the instances' states are not their episodes' any more
            self._phase = "failed"
            raise
        if self.render_mode is not None:
            self._valves[active] = commands[active]
        prev = self._state
        state = plant.outputs[:, :6] * TO_OBSERVATION
        self._k += active
        terminated = task.terminated(state, layout)
        truncated = ~terminated & (self._k >= self.n_max)
        rewards = task.reward(state, prev, layout)
        if resetting:
            terminated &= active
            truncated &= active
            rewards = np.where(active, rewards, 0.0)
        infos = {}
        if not auto.all():
            infos["time_s"] = np.where(active, self._k * self.period, 0.0)
            infos["_time_s"] = active.copy()
        if terminated.any():
            success = task.success(state[terminated], prev[terminated], layout)
            infos["success"] = (np.full(self.num_envs, None, dtype=object) if success is None
                                else np.zeros(self.num_envs, dtype=bool))
            if success is not None:
                infos["success"][terminated] = success
            infos["_success"] = terminated.copy()
        self._state = state
        if resetting:
            try:
                for i in np.flatnonzero(auto):
                    self._begin(int(i), None)
            except BaseException:
                self._phase = "failed"
                raise
        self._autoreset = terminated | truncated
        if self.render_mode == "human":
            self._show()
        return self._observe(), rewards, terminated, truncated, infos

    def render(self):
        """The frames of the current period (``render_mode="rgb_array"``): a tuple of ``num_envs`` (H, W, 3) uint8
        arrays; None for ``"human"`` (drawn at each step) and, with a warning, for no render mode."""
        if self.render_mode is None:
            gymnasium.logger.warn("AirJetVectorEnv.render() without a render mode: make the environments with "
                                  "render_mode='rgb_array' (or 'human')")
            return None
        if self._phase == "new":
            raise ResetNeeded("AirJetVectorEnv.render() before reset(): call reset() first")
        return self._frames() if self.render_mode == "rgb_array" else None

    def _frames(self) -> tuple:
        plant = self._plant
        if self.layout.n_detectors and not self._detectors:
            for i in range(self.num_envs):
                plant.read_sensors(i)
        return tuple(self._renderer.frame(self._state[i], self._valves[i], plant.sensors[i], self._k[i] * self.period)
                     for i in range(self.num_envs))

    def _show(self) -> None:
        """The sub-environments' frames tiled in one window, as square a grid as they fill."""
        frames = self._frames()
        cols = int(np.ceil(np.sqrt(len(frames))))
        blank = np.full_like(frames[0], 255)
        rows = [np.concatenate([*frames[r:r + cols], *[blank] * (r + cols - len(frames))][:cols], axis=1)
                for r in range(0, len(frames), cols)]
        self._renderer.show(np.concatenate(rows, axis=0))

    def _refuse_step(self):
        if self._phase == "new":
            raise ResetNeeded("AirJetVectorEnv.step() before reset(): call reset() first")
        if self._phase == "closed":
            raise ClosedEnvironmentError("AirJetVectorEnv.step() after close(): the environments' FMU is unloaded; "
                                         "create a new AirJetVectorEnv")
        raise ResetNeeded("AirJetVectorEnv.step(): a step or reset raised an error; call reset() before stepping "
                          "again")

    def close_extras(self, **kwargs):
        self._phase = "closed"
        renderer = getattr(self, "_renderer", None)
        if renderer is not None:
            renderer.close()
        sim = getattr(self, "_sim", None)
        if sim is not None:
            sim.close()


class AirJetLocalParallelEnv(ParallelEnv):
    """Fully decentralized view (the paper's section 5): one agent per nozzle, its five detectors.

    ==============  ==========================================================
    Agents          ``nozzle_1`` .. ``nozzle_M`` (FMU ``valve[i]``); all live from
                    ``reset`` to the end of the episode, none after it
    Observation     ``Discrete(32)`` per agent: omega = sum_k bit_k 2^k of its five
                    detectors along its jet axis (0: non-controlled, section 5.2), a
                    ``numpy.int64`` as ``Discrete.sample()`` gives
    State           ``state()``: the part's state for centralized critics (MAPPO, QMIX),
                    ``state_space`` = ``Box(6)`` of float64: x, y (mm), theta (rad), vx,
                    vy (mm/s), omega (rad/s), as :class:`AirJetEnv`'s observation
    Action          ``Discrete(3)`` per agent: 0, 1, 2 = valve -1, 0, +1; ``step`` takes
                    a dict with exactly the live agents (``env.agents``), each action an
                    int or numpy integer in {0, 1, 2}.  Missing or unknown agents, bools,
                    floats, -1, 3 raise ``InputError`` naming the agents, and the plant
                    does not move
    Reward          shared: eq. (13), the same for every agent
    Start           the conveying-local start (centre, -1 mm/s); ``options={"start": {...}}``
    Termination     the centre crosses a border (all agents); truncation at 10 s
    After the end   ``agents`` is empty; ``step`` (``step({})`` too), or ``step`` before
                    the first ``reset``, raises ``gymnasium.error.ResetNeeded`` until ``reset``
    Seeding         ``reset(seed=s)`` seeds ``np_random`` (the start, the failure seed);
                    ``reset()`` goes on with the same generator
    Rendering       ``render_mode`` as :class:`AirJetEnv` (``render()``: the frame of the
                    current period, or a window at each step)
    Close           ``close()`` twice is fine; ``step`` or ``reset`` after it raise
                    ``gymnasium.error.ClosedEnvironmentError``
    Name            ``metadata["name"]`` = ``"airjet_local_v0"``, PettingZoo's
                    ``<name>_v<version>``; :mod:`co_sim.interop.airjet_local_v0` holds its
                    ``env()`` (AEC), ``parallel_env()`` and ``raw_env()``
    ==============  ==========================================================

    Version history: v0 (AirJet 0.1); strict actions, agents and call order (AirJet 0.1); numpy
    observations, ``state()``, render modes (AirJet 0.1).
    """

    metadata = {"render_modes": list(RENDER_MODES_HERE), "render_fps": None, "name": "airjet_local_v0"}

    def __init__(self, task: str = "conveying-local", parameters: dict | None = None, render_mode: str | None = None):
        self.render_mode = checked_render_mode(render_mode, "AirJetLocalParallelEnv")
        self._ep = _Episode(task, parameters)
        self.metadata = instance_metadata(type(self).metadata, self._ep.period)
        self._renderer = Renderer(self.render_mode, self._ep.sim, "AirJetLocalParallelEnv")
        self.state_space = spaces.Box(-_STATE_BOUND, _STATE_BOUND, dtype=np.float64)
        self.possible_agents = [f"nozzle_{i + 1}" for i in range(self._ep.layout.n_nozzles)]
        self.agents = []
        self._all = frozenset(self.possible_agents)
        self._in_order = operator.itemgetter(*self.possible_agents)
        self._view = self._ep.layout.view
        self.np_random = np.random.default_rng()

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return spaces.Discrete(N_LOCAL_OBS)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return spaces.Discrete(N_ACTIONS)

    def _observe(self) -> dict:
        omega = local_observations(self._ep.sim.plant.sensors, self._view).astype(np.int64)
        return dict(zip(self.possible_agents, omega))

    def state(self) -> np.ndarray:
        """The part's state now (a fresh float64 array in ``state_space``): x, y (mm), theta (rad), vx, vy (mm/s),
        omega (rad/s)."""
        if self._ep.phase == "new":
            raise ResetNeeded("AirJetLocalParallelEnv.state() before reset(): call reset() first")
        return np.array(self._ep.state, dtype=np.float64)

    def render(self):
        """The frame of the current period (``render_mode="rgb_array"``), as :meth:`AirJetEnv.render`."""
        return self._ep.render(self._renderer, "AirJetLocalParallelEnv")

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._ep.check_reset("AirJetLocalParallelEnv")
        if seed is not None or not hasattr(self, "_seeded"):
            self.np_random = np.random.default_rng(seed)
            self._seeded = True
        self._ep.start(self.np_random, options)
        self.agents = list(self.possible_agents)
        self._ep.show(self._renderer)
        return self._observe(), {a: {} for a in self.agents}

    def step(self, actions: dict):
        self._ep.check_step("AirJetLocalParallelEnv")
        reward, terminated, truncated, info = self._ep.step(valves_of_actions(self._actions(actions)))
        obs = self._observe()
        agents = self.agents
        out = ({a: obs[a] for a in agents}, {a: reward for a in agents}, {a: terminated for a in agents},
               {a: truncated for a in agents}, {a: dict(info) for a in agents})
        if terminated or truncated:
            self.agents = []
        self._ep.show(self._renderer)
        return out

    def _actions(self, actions) -> np.ndarray:
        """The live agents' actions in ``possible_agents`` order, or InputError (nothing defaulted or ignored)."""
        if not isinstance(actions, Mapping):
            raise InputError(f"actions = {short(actions)} (a {kind(actions)}): expected a dict keyed by "
                             f"agent, one action in {{0, 1, 2}} for each of env.agents")
        if actions.keys() != self._all:  # every agent is live from reset to the end
            missing = [a for a in self.possible_agents if a not in actions]
            unknown = [k for k in actions if k not in self._all]
            said = [f"missing {len(missing)} live agent{'s' * (len(missing) > 1)}: {listing(missing)}"] * bool(missing)
            said += [f"unknown agent{'s' * (len(unknown) > 1)}: {listing(unknown)}"] * bool(unknown)
            raise InputError(f"actions: {'; '.join(said)}; step needs one action for exactly the live agents "
                             f"(env.agents: nozzle_1 .. nozzle_{len(self.possible_agents)})")
        values = self._in_order(actions)
        if len(self.possible_agents) == 1:
            values = (values,)
        if set(map(type, values)) <= INT_TYPES:
            a = np.array(values)
            if a.dtype.kind in "iu" and a.view(unsigned(a.dtype)).max() < N_ACTIONS:
                return a
        bad = [f"{agent!r} = {short(v)} ({kind(v)})"
               for agent, v in zip(self.possible_agents, values) if not is_action(v)]
        if bad:
            raise InputError(f"action{'s' * (len(bad) > 1)} outside Discrete(3): {listing(bad, shown=str)}"
                             f"; expected an int in {{0, 1, 2}} (Discrete(3); 0, 1, 2 = valve -1, 0, +1)")
        return np.array([int(v) for v in values])  # 0-d integer arrays, mixed integer types

    def close(self):
        self._renderer.close()
        self._ep.close()


#: the Gymnasium ids: ``gym.make("AirJet/Conveying-v0")`` after ``import co_sim.interop.envs`` (or
#: ``gym.make("co_sim.interop.envs:AirJet/Conveying-v0")``, which imports it); ``gym.make_vec(id, num_envs=n)``
#: gives :class:`AirJetVectorEnv` (every copy in one C call per period)
GYM_IDS = {"AirJet/Stabilization-v0": "stabilization", "AirJet/Conveying-v0": "conveying",
           "AirJet/ConveyingLocal-v0": "conveying-local"}


def _register() -> None:
    """The ids, each with its task's time limit as ``max_episode_steps`` (the FMU's own period: read from it)."""
    for env_id, name in GYM_IDS.items():
        if env_id not in gymnasium.registry:
            task = get_task(name)
            gymnasium.register(env_id, entry_point=f"{__name__}:AirJetEnv",
                               vector_entry_point=f"{__name__}:AirJetVectorEnv", kwargs={"task": name},
                               max_episode_steps=episode_steps(task, fmu_period(task.fmu)))


_register()
