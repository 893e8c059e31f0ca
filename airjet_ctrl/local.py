"""Fully decentralized learning controllers: local detectors and controlled / non-controlled observations.

The paper's section 5: nothing is broadcast.  Each nozzle's controller sees only the five
binary detectors of its local view (``Layout.view``) and learns with an independent
learner (Q-learning, hysteretic Q-learning, SOaN, distributed Q-learning or recursive FMQ).  The
observation of agent i is the 5-bit number omega_i = sum_k bit_k 2^k of its view (bit 0: the first detector along +axis;
a missing detector reads 0), so 32 observations per agent.  omega_i = 0 (no detector
covered) is the only non-controlled observation (section 5.2): the part is out of the
jet's reach.

Controlled / non-controlled observations, eqs. (14)-(17), written once around any
learner's update (the "options" of Sutton, Precup and Singh): while omega_i is
non-controlled the agent keeps its valve closed and only accumulates the return
r_bar and the discount gamma_bar of the option; on re-entering the controlled set it makes
one update of the pair it left from, with that return and discount.  Reading taken for
eq. (17): the transition that re-enters the controlled set is accounted as in eq. (16)
before the update (its reward joins r_bar, gamma_bar gains one more factor gamma); as
printed, eq. (17) would drop that reward and bootstrap one step too little discounted.
That is the semi-Markov return of the option:
r_bar = r_{k+1} + gamma r_{k+2} + ... + gamma^(n-1) r_{k+n}, gamma_bar = gamma^n.

At the end of an episode an agent inside an option delivers its accumulated return with
a terminal update (the part left the surface); at a time limit inside an option, the
option is dropped without update (its value is unknown).

The same bookkeeping holds every decision (:attr:`OptionsController.held`): a decision is
learned when it ends, with the return and discount of the periods it lasted.  Under the
``every-period`` rule (eqs. 14-17 as printed) a decision ends at the next controlled
observation; under ``on-change`` it ends at the next controlled observation that differs
from the previous period's, and the agent holds its action until then.
"""

from __future__ import annotations

import numpy as np

from .controller import CLOSED_ACTION, N_ACTIONS, VALVE_COMMANDS, BatchController
from .errors import InputError
from .layout import Layout
from .learners import DistributedQ, HystereticQ, IndependentLearners, LearnerConfig, QLearners, RecursiveFMQ, SOaN
from .policy_files import (
    PolicyFileError,
    controller_kind,
    read_policy,
    record_errors,
    reject_non_finite,
    show,
    write_policy,
)
from .randomness import agent_uniforms

__all__ = ["local_observations", "observation_matrix", "view_fingerprint", "OptionsController", "N_LOCAL_OBS",
           "CLOSED_ACTION", "LOCAL_LEARNERS", "DECISION_RULES", "DEFAULT_DECISION_RULE", "COUNTS"]

#: the learners a fully decentralized policy file may hold (their extra parameters are in their tables)
LOCAL_LEARNERS = {"q": QLearners, "hysteretic": HystereticQ, "soan": SOaN, "distributed-q": DistributedQ,
                  "rfmq": RecursiveFMQ}

N_LOCAL_OBS = 32
#: what :meth:`OptionsController.take_counts` counts per run
COUNTS = ("periods", "decisions", "e_differs_from_q", "updates", "self_transitions")
_WEIGHTS = 1 << np.arange(5)


def observation_matrix(view: np.ndarray, n_detectors: int) -> np.ndarray:
    """The (D, M) matrix W with omega = detectors @ W: W[view[i, k], i] = 2^k (missing detectors left out).

    float32 holds the sums 0 .. 31 exactly; a product is one BLAS call for any number of runs.
    """
    view = np.asarray(view)
    w = np.zeros((n_detectors + 1, view.shape[0]), dtype=np.float32)
    for k in range(view.shape[1]):
        np.add.at(w, (view[:, k], np.arange(view.shape[0])), float(_WEIGHTS[k]))
    return w[:n_detectors]  # row -1 (the padding) dropped


def view_fingerprint(view: np.ndarray, n_detectors: int) -> str:
    """A short SHA-256 of the local views and the detector count: a policy fits a layout only if they agree."""
    import hashlib

    v = np.ascontiguousarray(np.asarray(view, dtype=np.int64))
    return hashlib.sha256(v.tobytes() + str((v.shape, int(n_detectors))).encode()).hexdigest()[:16]


def local_observations(detectors: np.ndarray, view: np.ndarray, matrix: np.ndarray | None = None) -> np.ndarray:
    """Each agent's 5-bit observation from the detector readings.

    Parameters
    ----------
    detectors : ndarray of bool, shape (D,) or (R, D)
        The FMU's ``sensor`` outputs (of one run, or of R runs).
    view : ndarray of int, shape (M, 5)
        Detector index of each agent's view, -1 where there is none.
    matrix : ndarray, optional
        :func:`observation_matrix` of ``view`` (computed when not given).

    Returns
    -------
    ndarray of int, shape (M,) or (R, M)
        omega_i in 0 .. 31.

    Examples
    --------
    >>> local_observations(np.array([True, False, True]), np.array([[0, 1, 2, -1, -1], [-1, -1, -1, -1, 1]]))
    array([5, 0])
    """
    detectors = np.asarray(detectors)
    if matrix is None:
        matrix = observation_matrix(view, detectors.shape[-1])
    return (detectors.astype(np.float32) @ matrix).astype(np.int64)


#: when a controlled agent decides: every period (the paper's eqs. 14-17 as printed) or only when its
#: observation changes (a semi-Markov reading: it holds its action while its view stays the same)
DECISION_RULES = ("every-period", "on-change")
#: the decision rule of a controller that names none (and the readings' default, co_sim.studies.readings)
DEFAULT_DECISION_RULE = "every-period"


class OptionsController(BatchController):
    """Independent learners on local observations, within the controlled / non-controlled framework.

    Parameters
    ----------
    learners : IndependentLearners
        One agent per nozzle, ``N_LOCAL_OBS`` states, 3 actions (Q-learning, hysteretic,
        SOaN: any learner whose ``update`` takes per-agent returns, discounts and a mask);
        its ``n_runs`` is the batch size R.
    layout : Layout
        Its ``view`` gives each agent's detectors.
    learning : bool
        Explore and learn (True) or follow the greedy policy (False).
    decide : {"every-period", "on-change"}
        When a controlled agent decides.  ``every-period``: at every period in a controlled
        observation, eqs. (14)-(17) as printed.  ``on-change``: only when its observation
        differs from the previous period's (or at its first controlled period of an episode);
        meanwhile it holds its action, and the decision is learned as one transition with the
        return and discount of the periods it lasted (the options' semi-Markov update, eqs.
        (15)-(17), applied to every held action).  On the conveying task about four in five
        ``every-period`` updates have the same five detector bits before and after (the part
        moves a fraction of a cell per period; measured in docs/READINGS.md); ``on-change``
        learns none of these self-transitions.
    diagnostics : bool
        Count, per run, the decisions made, the periods stepped, the updates and those whose
        observation did not change, and (learners with swung values E) the decisions where the
        first action of largest E is not the first action of largest Q (:meth:`take_counts`).

    Attributes
    ----------
    held, option, s_bar, a_bar, r_bar, g_bar : ndarray, shape (R * M,)
        The bookkeeping of eqs. (15)-(16), per agent of every run: an agent ``held`` has made a
        decision (a_bar in observation s_bar) not yet learned, whose return r_bar and
        discount g_bar accumulate; ``option``: the decision passed through a non-controlled
        observation (eq. 17).

    Notes
    -----
    One run uses :meth:`act` / :meth:`learn`; a batch :meth:`reset_runs`,
    :meth:`act_batch` and :meth:`learn_batch` on (R, ...) arrays.  Every agent makes at
    most one update per period, so a period is one vectorized update over every agent of
    every run.  Run r's decision at period k of its episode draws its variates from
    (episode key, k) only.
    """

    #: the C kernel that steps it (airjet_ctrl.native); it takes every learner with a C step
    native_kernel = "options"
    native_learners = None

    observation = "detectors"

    def __init__(self, learners: IndependentLearners, layout: Layout, *, learning: bool = True,
                 meta: dict | None = None, decide: str = DEFAULT_DECISION_RULE, diagnostics: bool = False) -> None:
        if learners.n_agents != layout.n_nozzles or learners.n_states != N_LOCAL_OBS or learners.n_actions != N_ACTIONS:
            raise InputError(f"learners: expected {layout.n_nozzles} agents, {N_LOCAL_OBS} states and "
                             f"{N_ACTIONS} actions")
        if decide not in DECISION_RULES:
            raise InputError(f"decide = {decide!r}: expected one of {', '.join(DECISION_RULES)}")
        self.learners = learners
        self.layout = layout
        self.view = layout.view
        self.layout_name = layout.name
        self.n_detectors = layout.n_detectors
        self._matrix = observation_matrix(layout.view, layout.n_detectors)
        self.n_nozzles = layout.n_nozzles
        self.learning = learning
        self.decide = decide
        self.diagnostics = diagnostics
        self.meta = dict(meta or {})
        self.n_runs = R = learners.n_runs
        n = learners.n_flat
        self._keys = np.zeros(R, dtype=np.uint64)
        self._k = np.zeros(R, dtype=np.int64)
        self._started = np.zeros(R, bool)
        self._all = np.ones(R, bool)
        self._o = np.zeros(n, np.int64)
        self._a = np.zeros(n, np.int64)
        self.held = np.zeros(n, bool)
        self.option = np.zeros(n, bool)
        self.s_bar = np.zeros(n, np.int64)
        self.a_bar = np.zeros(n, np.int64)
        self.r_bar = np.zeros(n)
        self.g_bar = np.zeros(n)
        self._counts = np.zeros((R, len(COUNTS)), dtype=np.int64)
        self.reset()

    # -- one run (reset, act, learn: the R = 1 case, from BatchController) ----------
    def act_local(self, o: np.ndarray) -> np.ndarray:
        """:meth:`act` from the agents' observations omega (int array of shape (M,)) directly."""
        return self.act_local_batch(np.asarray(o)[None])[0]

    def learn_local(self, reward: float, o2: np.ndarray, terminated: bool, truncated: bool) -> None:
        """:meth:`learn` from the agents' next observations omega directly."""
        self.learn_local_batch(np.array([reward], dtype=float), np.asarray(o2)[None], np.array([terminated]),
                               np.array([truncated]))

    # -- a batch of runs ------------------------------------------------------------
    def reset_runs(self, runs, keys) -> None:
        """Start a new episode of the given runs (indices), with their episode keys (uint64)."""
        runs = np.atleast_1d(np.asarray(runs, dtype=np.int64))
        self._keys[runs] = keys
        self._k[runs] = 0
        self._started[runs] = False
        self.held[self.learners.run_agents(runs)] = False

    def act_batch(self, detectors: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """Valve commands (R, M) from the detectors (R, D); ``active`` (R,) bool: runs that step (default all)."""
        if self._native is not None:
            return self._native.act(detectors, active).reshape(self.n_runs, self.n_nozzles)
        return self.act_local_batch(local_observations(detectors, self.view, self._matrix), active)

    def learn_batch(self, rewards, next_detectors, terminated, truncated, active=None) -> None:
        """Learn the transition of every (active) run: rewards (R,), next detectors (R, D), flags (R,)."""
        if self._native is not None:
            return self._native.learn(rewards, next_detectors, terminated, truncated, active)
        self.learn_local_batch(rewards, local_observations(next_detectors, self.view, self._matrix), terminated,
                               truncated, active)

    def act_local_batch(self, o: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """:meth:`act_batch` from the observations omega (R, M) directly."""
        L = self.learners
        o = np.asarray(o, dtype=np.int64).ravel()
        moving = self._all if active is None else np.asarray(active, dtype=bool)
        controlled = o != 0 if active is None else (o != 0) & np.repeat(moving, L.n_agents)
        # only the agents of controlled observations decide: the others keep the valve closed (section 5.2);
        # on-change, an agent whose observation is the previous period's holds its action
        if self.decide == "on-change":
            changed = (o != self._o) | np.repeat(~self._started, L.n_agents)
            deciding = controlled & changed
        else:
            deciding = controlled
        agents = np.flatnonzero(deciding)
        a = np.full(L.n_flat, CLOSED_ACTION, dtype=np.int64)
        if self.decide == "on-change":
            keep = controlled & ~changed
            a[keep] = self.a_bar[keep]
        if len(agents):
            u = agent_uniforms(self._keys, self._k, agents, L.n_agents, L.n_actions + 2)
            a[agents] = L.choose(o[agents], u, None if self.learning else 0.0, agents)[0]
            self.s_bar[agents], self.a_bar[agents] = o[agents], a[agents]
            if self.learning:  # a new decision, learned when it ends (learn_local_batch)
                self.held[agents] = True
                self.option[agents] = False
                self.r_bar[agents], self.g_bar[agents] = 0.0, 1.0
            if self.diagnostics:
                self._count_decisions(o, agents)
        if active is None:  # in place: the C step (airjet_ctrl.native) holds pointers to these arrays
            self._o[...], self._a[...] = o, a
        else:
            flat_active = np.repeat(moving, L.n_agents)
            self._o[...], self._a[...] = np.where(flat_active, o, self._o), np.where(flat_active, a, self._a)
        if self.diagnostics:
            self._counts[:, COUNTS.index("periods")] += moving
        self._started |= moving
        self._k += moving
        return VALVE_COMMANDS[a].reshape(self.n_runs, self.n_nozzles)

    def _count_decisions(self, o, agents) -> None:
        L = self.learners
        runs = agents // L.n_agents
        np.add.at(self._counts[:, COUNTS.index("decisions")], runs, 1)
        if hasattr(L, "E"):
            rows = L._rows(o[agents], agents)
            nA = L.n_actions
            on_e = L.E.reshape(-1, nA).take(rows, axis=0).argmax(axis=1)
            on_q = L.Q.reshape(-1, nA).take(rows, axis=0).argmax(axis=1)
            np.add.at(self._counts[:, COUNTS.index("e_differs_from_q")], runs, on_e != on_q)

    def learn_local_batch(self, rewards, o2, terminated, truncated, active=None) -> None:
        """:meth:`learn_batch` from the next observations omega (R, M) directly."""
        L, gamma, n = self.learners, self.learners.config.gamma, self.learners.n_agents
        stepped = self._started if active is None else self._started & np.asarray(active, dtype=bool)
        if not stepped.any():
            return
        if not self.learning:
            self._end_episodes(stepped, terminated, truncated)
            return
        o2 = np.asarray(o2, dtype=np.int64).ravel()
        terminated = np.asarray(terminated, dtype=bool)
        truncated = np.asarray(truncated, dtype=bool)
        rewards = np.asarray(rewards, dtype=float)
        # only agents with a decision not yet learned have anything to do
        touch = np.flatnonzero(self.held if stepped.all() else self.held & np.repeat(stepped, n))
        if len(touch):
            run = touch // n
            reward, term, now = rewards[run], terminated[run], o2[touch]
            # eq. (16): the decision's return and discount gain this period
            self.r_bar[touch] += self.g_bar[touch] * reward
            self.g_bar[touch] *= gamma
            self.option[touch] |= now == 0
            # one update per agent, at a terminal state or in a controlled observation: eq. (14) after one
            # period in controlled observations, eq. (17) after an option (on-change: only when it changed)
            ends = now != 0
            if self.decide == "on-change":
                ends &= now != self._o[touch]
            ends |= term
            if ends.any():
                sel = touch[ends]
                L.update(self.s_bar[sel], self.a_bar[sel], self.r_bar[sel], now[ends], self.g_bar[sel],
                         term[ends] if term.any() else False, agents=sel, option=self.option[sel])
                self.held[sel] = False
                if self.diagnostics:
                    np.add.at(self._counts[:, COUNTS.index("updates")], run[ends], 1)
                    np.add.at(self._counts[:, COUNTS.index("self_transitions")], run[ends],
                              (self.s_bar[sel] == now[ends]) & ~term[ends])
        self._end_episodes(stepped, terminated, truncated)

    def _end_episodes(self, stepped, terminated, truncated) -> None:
        ended = stepped & (np.asarray(terminated, dtype=bool) | np.asarray(truncated, dtype=bool))
        if ended.any():
            # an episode's end: decisions still held at a time limit are dropped (their value is unknown)
            self.held[np.repeat(ended, self.learners.n_agents)] = False
            self._started &= ~ended

    def take_counts(self, run: int) -> dict:
        """The counts of run ``run`` since the last call (``diagnostics``), then reset: :data:`COUNTS`."""
        out = {k: int(v) for k, v in zip(COUNTS, self._counts[run])}
        self._counts[run] = 0
        return out

    # -- policies on disk -----------------------------------------------------------
    def policy(self, run: int | None = None, **history) -> tuple[dict, dict]:
        """The record and tables of run ``run``'s policy, as :meth:`save` writes them (``controller: local``)."""
        if run is None and self.n_runs > 1:
            raise InputError(f"save: a batch of {self.n_runs} runs: say which run's policy to write (run=...)")
        L = self.learners
        meta = {"controller": "local", "learner": L.kind, "config": L.config.to_dict(), "n_agents": L.n_agents,
                "n_states": L.n_states, "n_actions": L.n_actions, "layout": self.layout_name,
                "view_fingerprint": view_fingerprint(self.view, self.n_detectors), **self.meta, **history}
        return meta, {k: np.array(v) for k, v in L.state_dict(run).items()}

    def save(self, path, *, run: int | None = None, **history) -> None:
        """Write run ``run``'s tables as a policy file (:mod:`airjet_ctrl.policy_files`, ``controller: local``).

        The record names the layout and a fingerprint of its local views, so the policy is
        refused by a layout whose detectors are not the ones it learned on.
        """
        write_policy(path, *self.policy(run, **history))

    @classmethod
    def load(cls, path, layout: Layout, *, learning: bool = False) -> OptionsController:
        """Read a policy written by :meth:`save` for ``layout``; a damaged, foreign or misfit file raises
        :class:`~airjet_ctrl.policy_files.PolicyFileError`."""
        import dataclasses

        meta, data = read_policy(path)
        if controller_kind(meta) != "local":
            raise PolicyFileError(f"{path}: a {controller_kind(meta)} controller's policy, not a fully decentralized "
                                  "(local) one: load it with airjet_ctrl.tabular.TabularController.load")
        if not isinstance(meta.get("learner"), str) or meta["learner"] not in LOCAL_LEARNERS:
            raise PolicyFileError(f"{path}: unknown learner {show(meta.get('learner'))}, expected one of "
                                  f"{', '.join(LOCAL_LEARNERS)}")
        if meta.get("layout") != layout.name or meta.get("view_fingerprint") != view_fingerprint(layout.view,
                                                                                                 layout.n_detectors):
            raise PolicyFileError(f"{path}: learned on layout {meta.get('layout')!r} (views "
                                  f"{meta.get('view_fingerprint')}), not on this FMU's {layout.name!r} (views "
                                  f"{view_fingerprint(layout.view, layout.n_detectors)})")
        with record_errors(path):
            known = {f.name for f in dataclasses.fields(LearnerConfig)}
            unknown = sorted(set(meta["config"]) - known)
            if unknown:
                raise PolicyFileError(f"{path}: config field(s) {', '.join(unknown)} unknown to this AirJet")
            config = LearnerConfig(**meta["config"])
            if (meta["n_agents"], meta["n_states"], meta["n_actions"]) != (layout.n_nozzles, N_LOCAL_OBS, N_ACTIONS):
                raise PolicyFileError(f"{path}: {meta['n_agents']} agents x {meta['n_states']} observations x "
                                      f"{meta['n_actions']} actions; expected {layout.n_nozzles} x {N_LOCAL_OBS} x "
                                      f"{N_ACTIONS}")
            learners = LOCAL_LEARNERS[meta["learner"]](layout.n_nozzles, N_LOCAL_OBS, N_ACTIONS, config)
            reject_non_finite(path, data)  # before any table is taken in
            learners.load_state_dict(data)
        extra = {k: v for k, v in meta.items() if k not in ("format", "controller", "learner", "config", "n_agents",
                                                             "n_states", "n_actions", "actions", "checksum",
                                                             "layout", "view_fingerprint")}
        decide = meta.get("decision_rule", "every-period")  # files written before the choice: every period
        if not isinstance(decide, str) or decide not in DECISION_RULES:
            raise PolicyFileError(f"{path}: decision_rule {show(decide)}: expected one of {', '.join(DECISION_RULES)}")
        return cls(learners, layout, learning=learning, meta=extra, decide=decide)
