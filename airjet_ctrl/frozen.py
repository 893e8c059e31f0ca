"""Learned policies frozen into tables: the deterministic controllers that go on hardware.

A learning controller followed greedily still draws at random among equal maxima (an
untrained observation, or two actions of equal value), and SOaN's greedy choice keeps a
memory of its last choice in each observation.  A controller on a cell of a smart surface,
or in a partner's FMI tool, must give one command per observation and nothing else.
Freezing a policy fixes every table entry once, by one rule:

1. the action of largest value, when it is alone (SOaN: within its tolerance ``tol``);
2. among equal maxima, SOaN's last greedy choice in that observation if it is one of them
   (the choice the team settled on during learning);
3. otherwise the closed valve if it is one of them (an observation never met keeps the
   jet closed);
4. otherwise the first of them in the action coding (-1, 0, +1).

The frozen controllers below are the reference of the exported C (``airjet_gen.controllers``, ``airjet_gen``):
the C reads the same tables and must give the same commands bit for bit.
"""

from __future__ import annotations

import numpy as np

from .controller import CLOSED_ACTION, OBS_X, OBS_Y, VALVE_COMMANDS, VALVE_DTYPE, Controller
from .errors import InputError
from .layout import Layout
from .local import N_LOCAL_OBS, OptionsController, local_observations, observation_matrix
from .tabular import TabularController
from .tiles import TileCoding

__all__ = ["greedy_actions", "FrozenLocalPolicy", "FrozenTabularPolicy", "freeze", "FEATURE_COLUMNS"]

#: observation columns a tabular policy's state codes, by its ``features``
FEATURE_COLUMNS = {"y": (OBS_Y,), "xy": (OBS_X, OBS_Y)}


def greedy_actions(learners, run: int = 0) -> np.ndarray:
    """The frozen greedy action index of every (agent, state) of run ``run``: shape (A, S), int64 in 0 .. 2.

    The rule is the module's; the values are those the learner acts greedily on (SOaN's
    swung values E, the others' Q).
    """
    A, S, nA = learners.n_agents, learners.n_states, learners.n_actions
    rows = slice(run * A, (run + 1) * A)
    values = getattr(learners, "E", learners.Q).reshape(-1, S, nA)[rows]
    tol = float(getattr(learners, "tol", 0.0))
    tied = values >= values.max(axis=-1, keepdims=True) - tol
    if hasattr(learners, "last_greedy"):
        last = np.asarray(learners.last_greedy).reshape(-1, S)[rows]
    else:
        last = np.full((A, S), -1, dtype=np.int64)
    keep = (last >= 0) & np.take_along_axis(tied, np.maximum(last, 0)[..., None], axis=-1)[..., 0]
    if hasattr(learners, "policy"):  # distributed Q-learning: its policy where it has one
        last = np.asarray(learners.policy).reshape(-1, S)[rows]
        keep = last >= 0
    first = np.argmax(tied, axis=-1)
    out = np.where(tied[..., CLOSED_ACTION], CLOSED_ACTION, first)
    return np.where(keep, last, out).astype(np.int64)


class FrozenLocalPolicy(Controller):
    """A fully decentralized policy as one table of 32 commands per nozzle.

    Parameters
    ----------
    commands : array_like of int, shape (M, 32)
        Valve command (-1, 0, +1) of nozzle i for its local observation omega_i (the 5-bit
        number of its view's detectors, :func:`airjet_ctrl.local.local_observations`).
        Column 0 (no detector covered, the non-controlled observation) must be 0: the
        options framework keeps the valve closed there.
    layout : Layout
        Its ``view`` gives each nozzle's five detectors.
    """

    observation = "detectors"

    def __init__(self, commands, layout: Layout, *, meta: dict | None = None) -> None:
        commands = np.asarray(commands)
        if commands.shape != (layout.n_nozzles, N_LOCAL_OBS) or not np.isin(commands, VALVE_COMMANDS).all():
            raise InputError(f"commands: expected shape ({layout.n_nozzles}, {N_LOCAL_OBS}) of values in "
                             f"{{-1, 0, 1}}, got shape {commands.shape}")
        if (commands[:, 0] != 0).any():
            raise InputError("commands[:, 0]: the non-controlled observation (no detector covered) must close "
                             "the valve (section 5.2)")
        self.commands = commands.astype(VALVE_DTYPE)
        self.commands.setflags(write=False)
        self.layout = layout
        self.n_nozzles = layout.n_nozzles
        self.meta = dict(meta or {})
        self._matrix = observation_matrix(layout.view, layout.n_detectors)
        self._rows = np.arange(layout.n_nozzles)

    def observations(self, detectors: np.ndarray) -> np.ndarray:
        """Each nozzle's omega_i (int64, shape (M,)) from the detector bits (shape (D,))."""
        return local_observations(detectors, self.layout.view, self._matrix)

    def act(self, detectors: np.ndarray) -> np.ndarray:
        return self.commands[self._rows, self.observations(detectors)]


class FrozenTabularPolicy(Controller):
    """A semi-decentralized policy: the tile coding of (position, displacement) and one command table per agent.

    Parameters
    ----------
    tiling : TileCoding
        The coding of (position, displacement since the previous period) into states.
    commands : array_like of int, shape (A, n_states)
        Valve command of each agent in each state.
    agent_of_nozzle : array_like of int, shape (M,)
        The agent driving each nozzle (-1: kept closed).
    features : {"y", "xy"}
        Which positions the state codes.

    Notes
    -----
    The one thing kept between periods is the previous position (the displacement of the
    first period of an episode is 0), reset by :meth:`reset`.
    """

    def __init__(self, tiling: TileCoding, commands, agent_of_nozzle, features: str, *,
                 meta: dict | None = None) -> None:
        if features not in FEATURE_COLUMNS:
            raise InputError(f"features: expected 'y' or 'xy', got {features!r}")
        commands = np.asarray(commands)
        agents = np.asarray(agent_of_nozzle, dtype=np.int64)
        if commands.ndim != 2 or commands.shape[1] != tiling.n_states or not np.isin(commands, VALVE_COMMANDS).all():
            raise InputError(f"commands: expected shape (A, {tiling.n_states}) of values in {{-1, 0, 1}}, "
                             f"got {commands.shape}")
        if agents.ndim != 1 or agents.min() < -1 or agents.max() >= commands.shape[0]:
            raise InputError(f"agent_of_nozzle: expected a 1-D array of agents in [-1, {commands.shape[0]})")
        if 2 * len(FEATURE_COLUMNS[features]) != len(tiling.sizes):
            raise InputError(f"tiling has {len(tiling.sizes)} axes; features {features!r} need "
                             f"{2 * len(FEATURE_COLUMNS[features])}")
        self.tiling, self.features = tiling, features
        self.commands = commands.astype(VALVE_DTYPE)
        self.commands.setflags(write=False)
        self.agent_of_nozzle = agents
        self.n_nozzles = len(agents)
        self.meta = dict(meta or {})
        self._pos = list(FEATURE_COLUMNS[features])
        self._driven = np.flatnonzero(agents >= 0)
        self._prev: np.ndarray | None = None

    def reset(self, rng=None) -> None:
        self._prev = None

    def state(self, obs: np.ndarray) -> int:
        """The tile-coded state of ``obs`` given the previous position kept (does not advance it)."""
        p = np.asarray(obs, dtype=float)[self._pos]
        d = np.zeros_like(p) if self._prev is None else p - self._prev
        return int(self.tiling.index_batch(np.concatenate([p, d])[None])[0])

    def act(self, obs: np.ndarray) -> np.ndarray:
        s = self.state(obs)
        self._prev = np.asarray(obs, dtype=float)[self._pos].copy()
        valves = np.zeros(self.n_nozzles, dtype=VALVE_DTYPE)
        valves[self._driven] = self.commands[self.agent_of_nozzle[self._driven], s]
        return valves


def freeze(controller, run: int = 0) -> FrozenLocalPolicy | FrozenTabularPolicy:
    """The frozen policy of a learning controller's run ``run`` (the module's tie rule)."""
    if isinstance(controller, OptionsController):
        commands = VALVE_COMMANDS[greedy_actions(controller.learners, run)].copy()
        commands[:, 0] = 0  # the non-controlled observation closes the valve, whatever its table says
        return FrozenLocalPolicy(commands, controller.layout, meta=controller.meta)
    if isinstance(controller, TabularController):
        commands = VALVE_COMMANDS[greedy_actions(controller.learners, run)]
        return FrozenTabularPolicy(controller.tiling, commands, controller.agent_of_nozzle, controller.features,
                                   meta=controller.meta)
    raise InputError(f"freeze: expected a learning controller (OptionsController or TabularController), got "
                     f"{type(controller).__name__}")

