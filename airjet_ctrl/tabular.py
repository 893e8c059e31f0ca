"""Semi-decentralized learning controllers: one independent learner per air jet (or per column).

The object's position is broadcast to every agent (the paper's section 4, figure 10);
each agent drives one nozzle, or a group of nozzles that share a command (the strip's
columns, section 4.5).  Actions are the three valve states, coded as :data:`airjet_ctrl.controller.VALVE_COMMANDS`.

The state of each period is the tile-coded (position, displacement) of
:mod:`airjet_ctrl.tiles`, the displacement measured from the previous observation (0 at
the first period of an episode).  The next action is chosen (epsilon-greedy) before the
update of the transition that leads to it, as Watkins's Q(lambda) needs; Q-learning uses
the same order, so that lambda = 0 gives the same tables with either learner.

Policies are saved as ``.npz`` (no pickle): the tables plus a JSON record of the tiling,
the hyper-parameters, the agent-to-nozzle map and the training history.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .controller import N_ACTIONS, OBS_X, OBS_Y, VALVE_COMMANDS, VALVE_DTYPE, BatchController
from .errors import InputError
from .layout import AXIS_Y, Layout
from .learners import IndependentLearners, LearnerConfig, QLearners, WatkinsQLambda
from .policy_files import (
    POLICY_FORMAT,
    PolicyFileError,
    checksum,
    controller_kind,
    read_policy,
    record_errors,
    reject_non_finite,
    show,
    write_policy,
)
from .randomness import agent_uniforms
from .tiles import TileCoding

__all__ = ["TabularController", "PolicyFileError", "column_agents", "nozzle_agents", "LEARNERS"]

LEARNERS = {"q": QLearners, "qlambda": WatkinsQLambda}
_FEATURES = {"y": (OBS_Y,), "xy": (OBS_X, OBS_Y)}
__all__ += ["POLICY_FORMAT"]


def column_agents(layout: Layout, axis: int = AXIS_Y) -> np.ndarray:
    """One agent per column of nozzles blowing along ``axis`` (nozzles sharing the axis coordinate).

    Returns the agent of each nozzle, -1 for nozzles that stay closed (the other axis):
    on the strip, 10 agents for its 10 along-axis columns of two nozzles.
    """
    along = layout.nozzle_axis == axis
    coord = np.round(layout.nozzle_xy[:, axis], 9)
    columns = np.unique(coord[along])
    out = np.full(layout.n_nozzles, -1, dtype=np.int64)
    out[along] = np.searchsorted(columns, coord[along])
    return out


def nozzle_agents(layout: Layout) -> np.ndarray:
    """One agent per nozzle."""
    return np.arange(layout.n_nozzles, dtype=np.int64)


class TabularController(BatchController):
    """Independent tabular learners behind the controller interface, for one run or a batch of runs.

    Parameters
    ----------
    learners : IndependentLearners
        The agents' tables and update rule; its ``n_runs`` is the batch size R.
    tiling : TileCoding
        Coding of (position, displacement) into states.
    agent_of_nozzle : array_like of int, shape (M,)
        Which agent drives each nozzle (-1: kept closed).
    features : {"y", "xy"}
        Which position(s) the state codes: y only (the strip) or x and y (the surface).
    learning : bool
        Explore and learn (True) or follow the greedy policy (False).

    Notes
    -----
    One run (R = 1) uses :meth:`act` and :meth:`learn`; a batch uses :meth:`reset_runs`,
    :meth:`act_batch` and :meth:`learn_batch` on (R, ...) arrays, with no loop over runs or
    agents.  Run r's decision at period k of its episode draws its variates from
    (episode key, k) only (:func:`airjet_ctrl.randomness.period_uniforms`), so a run's
    actions and tables do not depend on the batch.
    """

    #: the C kernel that steps it (airjet_ctrl.native), and the learners that kernel takes
    native_kernel = "tabular"
    native_learners = (QLearners, WatkinsQLambda)

    def __init__(self, learners: IndependentLearners, tiling: TileCoding, agent_of_nozzle, features: str,
                 *, learning: bool = True, meta: dict | None = None) -> None:
        self.learners = learners
        self.tiling = tiling
        self.agent_of_nozzle = np.asarray(agent_of_nozzle, dtype=np.int64)
        self.n_nozzles = len(self.agent_of_nozzle)
        if features not in _FEATURES:
            raise InputError(f"features: expected 'y' or 'xy', got {features!r}")
        self.features = features
        self._pos = list(_FEATURES[features])
        if len(self._pos) * 2 != len(tiling.sizes):
            raise InputError(f"tiling has {len(tiling.sizes)} axes; features {features!r} need {2 * len(self._pos)}")
        if self.agent_of_nozzle.max() + 1 != learners.n_agents:
            raise InputError("agent_of_nozzle: its agents must be 0 .. n_agents - 1")
        self._driven = np.flatnonzero(self.agent_of_nozzle >= 0)
        self.learning = learning
        self.meta = dict(meta or {})
        R, A = learners.n_runs, learners.n_agents
        self.n_runs = R
        self._keys = np.zeros(R, dtype=np.uint64)
        self._k = np.zeros(R, dtype=np.int64)        # period of each run's next decision
        self._prev = np.zeros((R, len(self._pos)))
        self._has_prev = np.zeros(R, bool)
        self._s = np.zeros(R * A, dtype=np.int64)
        self._a = np.zeros(R * A, dtype=np.int64)
        self._pending = np.zeros(R, bool)            # the action of the next period is already chosen
        self._started = np.zeros(R, bool)            # a decision was made in the current episode
        self._all = np.ones(R, bool)
        # nozzle -> flat agent of each run
        self._nozzle_agent = (np.arange(R)[:, None] * A + self.agent_of_nozzle[self._driven]).astype(np.int64)
        self.reset()

    # -- one run (reset, act, learn: the R = 1 case, from BatchController) ----------
    def state_index(self, obs: np.ndarray, prev: np.ndarray | None) -> int:
        """Tile-coded state of an observation, given the previous position (or None)."""
        p = np.asarray(obs, dtype=float)[self._pos]
        d = np.zeros_like(p) if prev is None else p - prev
        return self.tiling.index(np.r_[p, d])

    # -- a batch of runs ------------------------------------------------------------
    def reset_runs(self, runs, keys) -> None:
        """Start a new episode of the given runs (indices), with their episode keys (uint64)."""
        runs = np.atleast_1d(np.asarray(runs, dtype=np.int64))
        self._keys[runs] = keys
        self._k[runs] = 0
        self._has_prev[runs] = False
        self._pending[runs] = False
        self._started[runs] = False
        mask = np.zeros(self.learners.n_flat, bool)
        mask[self.learners.run_agents(runs)] = True
        self.learners.end_episode(mask)

    def _states(self, obs: np.ndarray) -> np.ndarray:
        """Tile-coded state of each run (R,), from positions and displacements since the previous observation."""
        p = obs[:, self._pos].astype(float)
        d = p - self._prev if self._has_prev.all() else np.where(self._has_prev[:, None], p - self._prev, 0.0)
        return self.tiling.index_batch(np.concatenate([p, d], axis=1))

    def _choose(self, s_run: np.ndarray, epsilon, runs: np.ndarray):
        """Actions (and explored flags) of every agent, chosen for the agents of the ``runs`` mask only."""
        L = self.learners
        if runs.all():
            agents = None
            s = np.repeat(s_run, L.n_agents)
        else:
            agents = L.run_agents(np.flatnonzero(runs))
            s = np.repeat(s_run[runs], L.n_agents)
        u = agent_uniforms(self._keys, self._k, agents, L.n_agents, L.n_actions + 2)
        a, explored = L.choose(s, u, epsilon, agents)
        if agents is None:
            return a, explored
        full_a, full_x = self._a.copy(), np.zeros(L.n_flat, bool)
        full_a[agents], full_x[agents] = a, explored
        return full_a, full_x

    def act_batch(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """Valve commands (R, M) for observations (R, 6); ``active`` (R,) bool: runs that step (default all)."""
        if self._native is not None:
            return self._native.act(obs, active)
        L = self.learners
        moving = self._all if active is None else np.asarray(active, dtype=bool)
        fresh = ~self._pending & moving
        s_run = self._states(obs) if fresh.any() else None  # pending runs chose in learn(), from this very state
        # every array is written in place (the C step, airjet_ctrl.native, holds pointers to them)
        if fresh.all():
            self._a[...] = self._choose(s_run, None if self.learning else 0.0, fresh)[0]
            self._s[...] = np.repeat(s_run, L.n_agents)
        elif fresh.any():
            a, _ = self._choose(s_run, None if self.learning else 0.0, fresh)
            flat = np.repeat(fresh, L.n_agents)
            self._s[...] = np.where(flat, np.repeat(s_run, L.n_agents), self._s)
            self._a[...] = np.where(flat, a, self._a)
        self._pending &= ~moving
        self._started |= moving
        if active is None:
            self._prev[...] = obs[:, self._pos]
            self._has_prev[:] = True
        else:
            self._prev[...] = np.where(moving[:, None], obs[:, self._pos], self._prev)
            self._has_prev |= moving
        self._k += moving
        valves = np.zeros((self.n_runs, self.n_nozzles), dtype=VALVE_DTYPE)
        valves[:, self._driven] = VALVE_COMMANDS[self._a[self._nozzle_agent]]
        return valves

    def learn_batch(self, rewards, next_obs, terminated, truncated, active: np.ndarray | None = None) -> None:
        """Learn the transition of every (active) run: rewards (R,), next observations (R, 6), flags (R,)."""
        if self._native is not None:
            return self._native.learn(rewards, next_obs, terminated, truncated, active)
        if not self.learning:
            return
        L = self.learners
        terminated = np.asarray(terminated, dtype=bool)
        truncated = np.asarray(truncated, dtype=bool)
        stepped = self._started if active is None else self._started & active
        if not stepped.any():
            return
        s_run = self._states(next_obs)
        go_on = stepped & ~terminated                 # these runs choose their next action now
        a_next, explored = self._choose(s_run, None, go_on)
        n = L.n_agents
        s_next = np.repeat(s_run, n)
        r = np.repeat(np.asarray(rewards, dtype=float), n)
        mask = None if stepped.all() else np.repeat(stepped, n)
        if terminated.any():
            term = np.repeat(terminated, n)
            L.update(self._s, self._a, r, s_next, L.config.gamma, term, explored & ~term, mask)
        else:
            L.update(self._s, self._a, r, s_next, L.config.gamma, False, explored, mask)
        keep = go_on & ~truncated
        if keep.all():
            self._s[...], self._a[...] = s_next, a_next
        else:
            flat = np.repeat(keep, n)
            self._s[...] = np.where(flat, s_next, self._s)
            self._a[...] = np.where(flat, a_next, self._a)
        self._pending[...] = keep
        ended = stepped & (terminated | truncated)
        if ended.any():
            L.end_episode(np.repeat(ended, n))
            self._started &= ~ended

    def run_controller(self, run: int, *, learning: bool | None = None) -> TabularController:
        """Run ``run`` of a batch as a one-run controller (a copy of its tables; greedy unless ``learning``)."""
        L = self.learners
        kw = {"beta": L.beta} if hasattr(L, "beta") else {}
        one = type(L)(L.n_agents, L.n_states, L.n_actions, L.config, **kw)
        one.load_state_dict({k: np.array(v) for k, v in L.state_dict(run).items()})
        ctl = TabularController(one, self.tiling, self.agent_of_nozzle, self.features,
                                learning=self.learning if learning is None else learning, meta=self.meta)
        if self._native is not None:  # on the batch's path
            from .native import attach

            attach(ctl, self._native.lib)
        return ctl

    # -- policies on disk -----------------------------------------------------------
    def save(self, path: str | Path, *, run: int | None = None, **history) -> None:
        """Write the policy as ``.npz`` (atomically: a temporary file, then a rename).

        A batch of runs writes one run's policy (``run``), readable as a one-run controller.
        """
        if run is None and self.n_runs > 1:
            raise InputError(f"save: a batch of {self.n_runs} runs: say which run's policy to write (run=...)")
        meta = {
            "controller": "tabular", "learner": self.learners.kind, "config": self.learners.config.to_dict(),
            "tiling": self.tiling.to_dict(), "features": self.features,
            "n_agents": self.learners.n_agents, "n_actions": self.learners.n_actions, **self.meta, **history,
        }
        arrays = {k: np.ascontiguousarray(v) for k, v in self.learners.state_dict(run).items()}
        arrays["agent_of_nozzle"] = self.agent_of_nozzle
        write_policy(path, meta, arrays)

    @classmethod
    def load(cls, path: str | Path, *, learning: bool = False) -> TabularController:
        """Read a policy written by :meth:`save`; a damaged or foreign file raises :class:`PolicyFileError`."""
        path = Path(path)
        meta, data = read_policy(path)
        if controller_kind(meta) != "tabular":
            raise PolicyFileError(f"{path}: a {controller_kind(meta)} controller's policy, not a semi-decentralized "
                                  "(tabular) one: load it with airjet_ctrl.local.OptionsController.load")
        with record_errors(path):  # every field of the record, in the form save() writes it
            if not isinstance(meta.get("learner"), str) or meta["learner"] not in LEARNERS:
                raise PolicyFileError(f"{path}: unknown learner {show(meta.get('learner'))}; expected one of "
                                      f"{', '.join(LEARNERS)}")
            tiling = TileCoding.from_dict(meta["tiling"])
            known = {f.name for f in dataclasses.fields(LearnerConfig)}
            unknown = sorted(set(meta["config"]) - known)
            if unknown:
                raise PolicyFileError(f"{path}: config field(s) {', '.join(unknown)} unknown to this AirJet "
                                      f"(a policy of a newer version?); known: {', '.join(sorted(known))}")
            config = LearnerConfig(**meta["config"])
            n_agents, n_actions = meta["n_agents"], meta["n_actions"]
            if not (isinstance(n_agents, int) and n_agents >= 1 and n_actions == N_ACTIONS):
                raise PolicyFileError(f"{path}: n_agents {n_agents!r}, n_actions {n_actions!r}: expected a "
                                      f"positive integer and {N_ACTIONS}")
            # the record's sizes against the tables the file holds, before anything of that size is allocated
            want = (n_agents, tiling.n_states, n_actions)
            if "Q" not in data or tuple(np.shape(data["Q"])) != want:
                raise PolicyFileError(f"{path}: Q has shape {np.shape(data.get('Q'))}; the record's sizes "
                                      f"(n_agents {n_agents}, the tiling's {tiling.n_states} states, {n_actions} "
                                      f"actions) need {want}")
            learners = LEARNERS[meta["learner"]](n_agents, tiling.n_states, n_actions, config)
            reject_non_finite(path, data)  # before any table is taken in
            learners.load_state_dict(data)
            agents = np.asarray(data["agent_of_nozzle"])
            if agents.ndim != 1 or agents.dtype.kind not in "iu" or agents.min() < -1 or agents.max() >= n_agents:
                raise PolicyFileError(f"{path}: agent_of_nozzle: expected a 1-D integer array in [-1, {n_agents})")
            if meta["features"] not in _FEATURES:
                raise PolicyFileError(f"{path}: features {meta['features']!r}, expected one of {list(_FEATURES)}")
        kept = ("format", "controller", "learner", "config", "tiling", "features", "n_agents", "n_actions", "actions",
                "checksum")
        extra = {k: v for k, v in meta.items() if k not in kept}
        return cls(learners, tiling, data["agent_of_nozzle"], meta["features"], learning=learning, meta=extra)


#: the tables' checksum (kept under its old name for callers)
_checksum = checksum
