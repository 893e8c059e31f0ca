"""Gymnasium and PettingZoo environments over the AirJet FMU, for RL libraries of your own.

:class:`AirJetEnv` and :class:`AirJetLocalParallelEnv` wrap the same
:class:`co_sim.core.master.Simulation` (the master's plant wrapper and the paper's tasks);
:class:`AirJetVectorEnv` runs ``num_envs`` copies of :class:`AirJetEnv` on one
:class:`co_sim.core.batch.BatchPlant`, all stepped in one call into C.  One ``step`` is one
sample period T of the FMU (its default step, 0.01 s).
"""

from __future__ import annotations

import functools
import operator
import reprlib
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
from co_sim.core.master import TO_OBSERVATION, Simulation
from co_sim.core.tasks import get_task

__all__ = ["AirJetEnv", "AirJetVectorEnv", "AirJetLocalParallelEnv", "ResetNeeded", "ClosedEnvironmentError", "GYM_IDS",
           "OBSERVATIONS"]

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
    raise InputError(f"{who}: observation = {_short(observation)}: expected one of "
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


def _listing(names, limit: int = 8, shown=repr) -> str:
    """``'a', 'b', ...`` for an error message: the first ``limit`` names, then how many in all."""
    shown = ", ".join(map(shown, names[:limit]))
    return shown if len(names) <= limit else f"{shown}, ... ({len(names)} in all)"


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
        self.n_max = int(round(self.task.max_duration / self.period))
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
        self.state = self.sim.observation()
        reward = float(self.task.reward(self.state, prev, self.layout))
        terminated = bool(self.task.terminated(self.state, self.layout))
        truncated = not terminated and self.k >= self.n_max
        info = {"time_s": self.k * self.period}
        if terminated:
            info["success"] = self.task.success(self.state, prev, self.layout)
            self.phase = "terminated"
        elif truncated:
            self.phase = "truncated"
        return reward, terminated, truncated, info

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
    Truncation      the task's time limit (10 s = 1000 steps)
    After the end   ``step`` after ``terminated`` or ``truncated``, or before the first
                    ``reset``, raises ``gymnasium.error.ResetNeeded`` until ``reset``
    Seeding         ``reset(seed=s)``: the same start and, for the same actions, the
                    same trajectory (the FMU's failure seed is drawn from the seed)
    Close           ``close()`` twice is fine; ``step`` or ``reset`` after it raise
                    ``gymnasium.error.ClosedEnvironmentError``
    Arguments       ``task`` ("stabilization", "conveying", "conveying-local"),
                    ``parameters``: FMU parameters (SI), ``observation`` ("state",
                    "detectors", "state+detectors"; anything else raises ``InputError``)
    ==============  ==========================================================

    Version history: v0 (AirJet 0.1); strict actions and call order (AirJet 0.1);
    the ``observation`` option (AirJet 0.1).
    """

    metadata = {"render_modes": []}

    def __init__(self, task: str = "conveying", parameters: dict | None = None, observation: str = "state"):
        self._observation = _observation_option(observation, "AirJetEnv")
        self._ep = _Episode(task, parameters)
        m = self._ep.layout.n_nozzles
        self.observation_space = _observation_space(self._observation, self._ep.layout.n_detectors)
        self.action_space = spaces.MultiDiscrete([N_ACTIONS] * m)
        self._expected = (f"expected an integer array of shape ({m},) with entries in {{0, 1, 2}} "
                          f"(MultiDiscrete([3] * {m}); 0, 1, 2 = valve -1, 0, +1)")

    def _observe(self):
        return _observation(self._observation, self._ep.state, lambda: self._ep.sim.plant.sensors)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._ep.check_reset("AirJetEnv")
        super().reset(seed=seed)
        self._ep.start(self.np_random, options)
        return self._observe(), {}

    def step(self, action):
        self._ep.check_step("AirJetEnv")
        reward, terminated, truncated, info = self._ep.step(valves_of_actions(self._action(action)))
        return self._observe(), reward, terminated, truncated, info

    def _action(self, action) -> np.ndarray:
        """``action`` as an integer array in the action space, or InputError (nothing truncated or wrapped)."""
        return _checked_actions(action, self.action_space.shape, "action", self._expected)

    def close(self):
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
    Arguments       ``num_envs`` (a positive int), ``task``, ``parameters``,
                    ``observation`` as :class:`AirJetEnv`
    ==============  ==========================================================

    Version history: v0 (AirJet 0.1).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, task: str = "conveying", parameters: dict | None = None,
                 observation: str = "state"):
        if not (isinstance(num_envs, (int, np.integer)) and not isinstance(num_envs, (bool, np.bool_))
                and num_envs >= 1):
            raise InputError(f"AirJetVectorEnv: num_envs = {_short(num_envs)}: expected a positive int")
        self._observation = _observation_option(observation, "AirJetVectorEnv")
        self.num_envs = n = int(num_envs)
        self.task = get_task(task)
        self._phase = "new"  # "new", "running", "failed" (a step or reset raised), "closed"
        self._sim = BatchSimulation(self.task, n, parameters)
        self._plant = self._sim.plant
        self.layout = self._sim.layout
        self.period = self._sim.period
        self.n_max = round(self.task.max_duration / self.period)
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
                raise InputError(f"AirJetVectorEnv.reset: options['reset_mask'] = {_short(mask)}: expected a numpy "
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
        raise InputError(f"AirJetVectorEnv.reset: seed = {_short(seed)}: expected None, an int >= 0 "
                         f"(sub-environment i gets seed + i) or a list of {n} seeds (ints >= 0 or None)")

    def _begin(self, i: int, start: dict | None) -> None:
        """Sub-environment i at the start of a new episode drawn from its generator."""
        self._sim._start(i, self._rngs[i], start, True)
        np.multiply(self._plant.outputs[i, :6], TO_OBSERVATION, out=self._state[i])
        if self._detectors:
            self._plant.read_sensors(i)
        self._k[i] = 0
        self._autoreset[i] = False

    def _observe(self):
        return _observation(self._observation, self._state, self._plant.sensors)

    # -- the period ------------------------------------------------------------------
    def step(self, actions):
        """One period of every sub-environment (the ended ones reset instead): obs, rewards, terminations,
        truncations, infos."""
        if self._phase != "running":
            self._refuse_step()
        a = _checked_actions(actions, self.action_space.shape, "actions", self._expected)
        auto = self._autoreset
        resetting = auto.any()
        active = ~auto
        plant, task, layout = self._plant, self.task, self.layout
        try:
            plant.step(VALVE_COMMANDS[a], active if resetting else None, sensors=self._detectors)
        except BaseException:  # the instances' states are not their episodes' any more
            self._phase = "failed"
            raise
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
        return self._observe(), rewards, terminated, truncated, infos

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
        sim = getattr(self, "_sim", None)
        if sim is not None:
            sim.close()


class AirJetLocalParallelEnv(ParallelEnv):
    """Fully decentralized view (the paper's section 5): one agent per nozzle, its five detectors.

    ==============  ==========================================================
    Agents          ``nozzle_1`` .. ``nozzle_M`` (FMU ``valve[i]``); all live from
                    ``reset`` to the end of the episode, none after it
    Observation     ``Discrete(32)`` per agent: omega = sum_k bit_k 2^k of its five
                    detectors along its jet axis (0: non-controlled, section 5.2)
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
    Close           ``close()`` twice is fine; ``step`` or ``reset`` after it raise
                    ``gymnasium.error.ClosedEnvironmentError``
    ==============  ==========================================================

    Version history: v0 (AirJet 0.1); strict actions, agents and call order (AirJet 0.1).
    """

    metadata = {"render_modes": [], "name": "airjet_local_v0"}

    def __init__(self, task: str = "conveying-local", parameters: dict | None = None):
        self._ep = _Episode(task, parameters)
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
        omega = local_observations(self._ep.sim.plant.sensors, self._view)
        return {a: int(o) for a, o in zip(self.possible_agents, omega)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._ep.check_reset("AirJetLocalParallelEnv")
        if seed is not None or not hasattr(self, "_seeded"):
            self.np_random = np.random.default_rng(seed)
            self._seeded = True
        self._ep.start(self.np_random, options)
        self.agents = list(self.possible_agents)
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
        return out

    def _actions(self, actions) -> np.ndarray:
        """The live agents' actions in ``possible_agents`` order, or InputError (nothing defaulted or ignored)."""
        if not isinstance(actions, Mapping):
            raise InputError(f"actions = {_short(actions)} (a {_kind(actions)}): expected a dict keyed by "
                             f"agent, one action in {{0, 1, 2}} for each of env.agents")
        if actions.keys() != self._all:  # every agent is live from reset to the end
            missing = [a for a in self.possible_agents if a not in actions]
            unknown = [k for k in actions if k not in self._all]
            said = [f"missing {len(missing)} live agent{'s' * (len(missing) > 1)}: {_listing(missing)}"] * bool(missing)
            said += [f"unknown agent{'s' * (len(unknown) > 1)}: {_listing(unknown)}"] * bool(unknown)
            raise InputError(f"actions: {'; '.join(said)}; step needs one action for exactly the live agents "
                             f"(env.agents: nozzle_1 .. nozzle_{len(self.possible_agents)})")
        values = self._in_order(actions)
        if len(self.possible_agents) == 1:
            values = (values,)
        if set(map(type, values)) <= _INT_TYPES:
            a = np.array(values)
            if a.dtype.kind in "iu" and a.view(_unsigned(a.dtype)).max() < N_ACTIONS:
                return a
        bad = [f"{agent!r} = {_short(v)} ({_kind(v)})"
               for agent, v in zip(self.possible_agents, values) if not _is_action(v)]
        if bad:
            raise InputError(f"action{'s' * (len(bad) > 1)} outside Discrete(3): {_listing(bad, shown=str)}"
                             f"; expected an int in {{0, 1, 2}} (Discrete(3); 0, 1, 2 = valve -1, 0, +1)")
        return np.array([int(v) for v in values])  # 0-d integer arrays, mixed integer types

    def close(self):
        self._ep.close()


def _checked_actions(action, shape: tuple, name: str, expected: str) -> np.ndarray:
    """``action`` as an integer array of ``shape`` with entries in {0, 1, 2}, or InputError naming the entry.

    Nothing is truncated, wrapped or broadcast: lists and tuples (nested for more than one
    dimension) of ints are taken, bools, floats (even with integer values), strings and
    other shapes are refused.
    """
    a = action
    if not isinstance(a, np.ndarray):
        if isinstance(a, (list, tuple)):
            _refuse_entries(a, name, expected, _is_integer)
        try:
            a = np.asarray(a)
        except (ValueError, TypeError):  # ragged nesting
            raise InputError(f"{name} = {_short(action)}: ragged, not an array; {expected}") from None
    if a.dtype.kind in "iu" and a.shape == shape:
        # one reduction: negative entries become huge in the unsigned view of the same width
        if a.view(_unsigned(a.dtype)).max() < N_ACTIONS:
            return a
        bad = np.argwhere((a < 0) | (a >= N_ACTIONS))
        at = tuple(int(j) for j in bad[0])
        more = f" ({len(bad)} entries outside)" if len(bad) > 1 else ""
        raise InputError(f"{name}{_at(at)} = {a[at]} is outside {{0, 1, 2}}{more}; {expected}")
    if isinstance(action, (list, tuple)) and a.dtype == object:  # ints beyond int64
        _refuse_entries(action, name, expected, _is_action)
    what = "" if isinstance(action, np.ndarray) else f" (a {_kind(action)})"
    raise InputError(f"{name} = {_short(action)}{what}: shape {a.shape}, dtype {a.dtype}; {expected}")


def _refuse_entries(seq, name: str, expected: str, ok, at: tuple = ()) -> None:
    """InputError naming the first entry of nested lists and tuples that is not ``ok``."""
    if ok is _is_integer and set(map(type, seq)) <= _INT_TYPES:  # the usual case, without a loop in Python
        return
    for i, v in enumerate(seq):
        if isinstance(v, (list, tuple)):
            _refuse_entries(v, name, expected, ok, at + (i,))
        elif isinstance(v, np.ndarray) and v.ndim > 0:
            if v.dtype.kind not in "iu":
                raise InputError(f"{name}{_at(at + (i,))} = {_short(v)} (numpy.ndarray of {v.dtype}) is not "
                                 f"integers in {{0, 1, 2}}; {expected}")
        elif not ok(v):
            raise InputError(f"{name}{_at(at + (i,))} = {_short(v)} ({_kind(v)}) is not an integer in {{0, 1, 2}}; "
                             f"{expected}")


def _at(index: tuple) -> str:
    return f"[{', '.join(map(str, index))}]"


def _is_integer(v) -> bool:
    """Whether ``v`` is an int, a numpy integer or a 0-d integer array (range checked later)."""
    return type(v) in _INT_TYPES or (isinstance(v, np.ndarray) and v.shape == () and v.dtype.kind in "iu")


#: the scalar types of an integer action (bool is not one: True would be action 1)
_INT_TYPES = frozenset({int} | {t for t in np.sctypeDict.values()
                               if issubclass(t, np.integer) and not issubclass(t, np.timedelta64)})


@functools.cache
def _unsigned(dtype: np.dtype) -> np.dtype:
    """The unsigned integer dtype of ``dtype``'s width: viewed through it, a negative entry is huge."""
    return np.dtype(dtype.str.replace("i", "u"))


def _is_action(v) -> bool:
    """Whether ``v`` is one action in {0, 1, 2}: an int, a numpy integer or a 0-d integer array (as
    Discrete(3).contains)."""
    if type(v) in _INT_TYPES or (isinstance(v, np.ndarray) and v.shape == () and v.dtype.kind in "iu"):
        return bool(0 <= v < N_ACTIONS)
    return False


def _short(v) -> str:
    """A repr short enough for a one-line message."""
    if isinstance(v, np.ndarray):
        return np.array2string(v, threshold=8, edgeitems=3)
    return str(v) if isinstance(v, np.generic) else reprlib.repr(v)


def _kind(v) -> str:
    """The type's name for a message: ``int``, ``numpy.bool``, ``numpy.ndarray``."""
    t = type(v)
    return f"numpy.{t.__name__}" if t.__module__ == "numpy" else t.__name__


#: the Gymnasium ids: ``gym.make("AirJet/Conveying-v0")`` after ``import co_sim.interop.envs`` (or
#: ``gym.make("co_sim.interop.envs:AirJet/Conveying-v0")``, which imports it); ``gym.make_vec(id, num_envs=n)``
#: gives :class:`AirJetVectorEnv` (every copy in one C call per period)
GYM_IDS = {"AirJet/Stabilization-v0": "stabilization", "AirJet/Conveying-v0": "conveying",
           "AirJet/ConveyingLocal-v0": "conveying-local"}


def _register() -> None:
    for env_id, task in GYM_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=f"{__name__}:AirJetEnv",
                               vector_entry_point=f"{__name__}:AirJetVectorEnv", kwargs={"task": task})


_register()
