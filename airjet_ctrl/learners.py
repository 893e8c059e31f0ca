"""Independent tabular learners, vectorized over agents: decentralized Q-learning and Watkins's Q(lambda).

Every agent i keeps its own table Q_i of size ``|S| x |A_i|`` (the paper's section 4.3); all
tables live in one array ``Q`` of shape (n_agents, n_states, n_actions), and one call
updates every agent at once.  States are given per agent (an array of n_agents state
indices): the broadcast architecture passes the same index to all, the fully
decentralized one each agent's own.

Decentralized Q-learning, eq. (10)::

    delta_i = r + gamma max_b Q_i(s'_i, b) - Q_i(s_i, a_i)
    Q_i(s_i, a_i) += alpha delta_i

Watkins's Q(lambda), eq. (11), with accumulating eligibility traces (Sutton and Barto,
*Reinforcement Learning*, 1998, figure 7.14): the trace of the pair just visited is
increased by 1, every live pair is updated by alpha delta_i e_i(s, a), and then the traces
decay by gamma lambda if the agent's next action is greedy and are cut to 0 if it
explores.  The traces are kept sparse: a short buffer of the recent (state, action) pairs
with their per-agent traces, pruned once every agent's trace of the oldest pair is below
``trace_threshold``; a step costs in proportion to the live traces, not to the table.
With lambda = 0 it is Q-learning exactly.

Batches of runs: ``n_runs`` = R independent runs of the same agents are one learner of
R x n_agents agents (run r's agent i is flat agent r * n_agents + i); their tables are
``Q.reshape(R, n_agents, n_states, n_actions)`` (:meth:`IndependentLearners.tables`).
Every update is elementwise over agents, so a run's tables do not depend on the batch
it is in; the single run is the R = 1 case of the same code.

Randomness: :meth:`IndependentLearners.choose` takes the decision's uniform variates
``u`` (n_agents x (n_actions + 2): the tie-breaks, the exploration test and the random
action), so a learner holds no generator; the controllers draw ``u`` with
:func:`airjet_ctrl.randomness.period_uniforms`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from .errors import InputError
from .readers import finite_number

__all__ = ["LearnerConfig", "IndependentLearners", "QLearners", "HystereticQ", "SOaN", "SOaNRule", "WatkinsQLambda",
           "DistributedQ", "RecursiveFMQ", "field_bias", "SOAN_PARTS"]


@dataclass(frozen=True)
class LearnerConfig:
    """Hyper-parameters of the tabular learners (defaults: the paper's sections 4.5 and 4.6)."""

    alpha: float = 0.1
    """Learning rate alpha in ]0, 1]."""
    gamma: float = 0.9
    """Discount factor gamma in [0, 1[."""
    epsilon: float = 0.01
    """Probability that an agent takes a uniformly random action (epsilon-greedy)."""
    lam: float = 0.0
    """Trace decay lambda of Watkins's Q(lambda); 0 is Q-learning."""
    trace_threshold: float = 1e-3
    """Traces below this are dropped (sparse traces)."""

    def __post_init__(self) -> None:
        checks = [("alpha", 0 < self.alpha <= 1, "in ]0, 1]"), ("gamma", 0 <= self.gamma < 1, "in [0, 1["),
                  ("epsilon", 0 <= self.epsilon <= 1, "in [0, 1]"), ("lam", 0 <= self.lam <= 1, "in [0, 1]"),
                  ("trace_threshold", 0 < self.trace_threshold < 1, "in ]0, 1[")]
        for name, ok, expected in checks:
            if not ok:
                raise InputError(f"{name} = {getattr(self, name)!r}: expected a value {expected}")

    def to_dict(self) -> dict:
        return asdict(self)


def _flat(table: np.ndarray) -> np.ndarray:
    """A table as a flat view (its cells written in place by index), never a copy."""
    if not table.flags.c_contiguous:
        raise InputError("learner tables must be C-contiguous arrays (assign them with [...] = , not a view)")
    return table.reshape(-1)


def row_max(x: np.ndarray) -> np.ndarray:
    """``x.max(axis=1)`` for a few columns (the actions): a maximum per column, much faster than the reduction."""
    best = x[:, 0].copy()
    for j in range(1, x.shape[1]):
        np.maximum(best, x[:, j], out=best)
    return best


def row_argmax(x: np.ndarray) -> np.ndarray:
    """``np.argmax(x, axis=1)`` (the first of equal maxima) for a few columns, as :func:`row_max`."""
    best = x[:, 0].copy()
    idx = np.zeros(len(x), dtype=np.int64)
    for j in range(1, x.shape[1]):
        better = x[:, j] > best
        idx[better] = j
        np.maximum(best, x[:, j], out=best)
    return idx


def field_bias(field_actions: np.ndarray, n_states: int, n_actions: int, bias: float = 1.0) -> np.ndarray:
    """Initial Q tables whose greedy actions reproduce a vector field: the transient bias of section 4.6.

    Following the paper's ref. [20], the bias is embedded in the initial Q values: for
    every state, agent i's action ``field_actions[i]`` starts at ``bias`` and the others at 0.
    The greedy policy is then the field everywhere; as soon as learning moves a value by
    more than ``bias`` the agent's choice in that state can change, so the bias is
    transient.

    Returns
    -------
    ndarray, shape (n_agents, n_states, n_actions)
    """
    field_actions = np.asarray(field_actions, dtype=np.int64)
    q = np.zeros((len(field_actions), n_states, n_actions))
    q[np.arange(len(field_actions)), :, field_actions] = bias
    return q


class IndependentLearners:
    """Base of the tabular independent learners: the tables and epsilon-greedy selection.

    Parameters
    ----------
    n_agents, n_states, n_actions : int
        Table sizes (agents of one run).
    config : LearnerConfig
        Hyper-parameters.
    q0 : ndarray, optional
        Initial tables (default zeros), shape (n_agents, n_states, n_actions) (the same for
        every run) or (n_runs * n_agents, n_states, n_actions).
    n_runs : int
        Independent runs held together (default 1).

    Attributes
    ----------
    Q : ndarray, shape (n_runs * n_agents, n_states, n_actions)
        The tables of every agent of every run (run-major).
    """

    kind = "base"

    def __init__(self, n_agents: int, n_states: int, n_actions: int, config: LearnerConfig = LearnerConfig(),
                 q0: np.ndarray | None = None, *, n_runs: int = 1) -> None:
        if not (isinstance(n_runs, (int, np.integer)) and n_runs >= 1):
            raise InputError(f"n_runs = {n_runs!r}: expected a positive integer")
        self.config = config
        self.n_agents, self.n_states, self.n_actions, self.n_runs = n_agents, n_states, n_actions, int(n_runs)
        self.n_flat = self.n_runs * n_agents
        shape = (self.n_flat, n_states, n_actions)
        if q0 is None:
            self.Q = np.zeros(shape)
        else:
            q0 = np.asarray(q0, dtype=float)
            if q0.shape == (n_agents, n_states, n_actions) and self.n_runs > 1:
                self.Q = np.tile(q0, (self.n_runs, 1, 1))  # a new array: no second copy (32 conveying runs: 1 GB)
            else:
                self.Q = np.array(q0, dtype=float)
        if self.Q.shape != shape:
            raise InputError(f"q0: expected shape {shape}, got {self.Q.shape}")
        self._agents = np.arange(self.n_flat)
        self._base = self._agents * n_states  # row of (agent, state 0) in Q.reshape(-1, n_actions)

    def _rows(self, s, agents=None) -> np.ndarray:
        """Rows of (agent, s) in the tables seen as (n_flat * n_states, n_actions) (for ``take``, the fast gather)."""
        return (self._base if agents is None else self._base[agents]) + s

    def tables(self) -> np.ndarray:
        """The tables as (n_runs, n_agents, n_states, n_actions) (a view)."""
        return self.Q.reshape(self.n_runs, self.n_agents, self.n_states, self.n_actions)

    def run_agents(self, runs: np.ndarray) -> np.ndarray:
        """Flat agent indices of the given runs, shape (len(runs) * n_agents,), run-major."""
        return (np.asarray(runs, dtype=np.int64)[:, None] * self.n_agents + np.arange(self.n_agents)).ravel()

    def values(self, s: np.ndarray, agents: np.ndarray | None = None) -> np.ndarray:
        """Action values the policy is greedy on, shape (n_flat, n_actions) (or of ``agents``)."""
        return self.Q.reshape(-1, self.n_actions).take(self._rows(s, agents), axis=0)

    def greedy(self, s: np.ndarray) -> np.ndarray:
        """Greedy action of each agent in its state (the first of equal maxima)."""
        return row_argmax(self.values(s))

    def draws(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """The variates ``u`` of one decision of ``n`` agents (default all) drawn from a generator."""
        return rng.random((self.n_flat if n is None else n, self.n_actions + 2))

    def choose(self, s: np.ndarray, u, epsilon: float | None = None,
               agents: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Epsilon-greedy actions and the mask of agents that explored (took a non-greedy action).

        Parameters
        ----------
        s : ndarray of int, shape (n,)
            Each deciding agent's state.
        u : ndarray, shape (n, n_actions + 2), or a Generator
            The decision's uniform variates in [0, 1[: columns 0 .. n_actions - 1 break
            equal maxima at random (so untrained, all-zero tables act at random rather
            than all alike), column n_actions is the exploration test (explore when
            below epsilon), the last column picks the random action.  A Generator
            draws them (:meth:`draws`).
        epsilon : float, optional
            Exploration probability (default the config's).
        agents : ndarray of int, optional
            The flat indices of the deciding agents (default all n_flat, in order); the
            others are not touched.

        An action is exploratory when its value is below the agent's maximum.
        """
        n = self.n_flat if agents is None else len(agents)
        if isinstance(u, np.random.Generator):
            u = self.draws(u, n)
        eps = self.config.epsilon if epsilon is None else epsilon
        v = self.values(s, agents)
        nA = self.n_actions
        greedy, tied = self._select_greedy(s, v, u[:, :nA], agents)
        if eps <= 0:
            return greedy, np.zeros(n, bool)
        explore = u[:, nA] < eps
        random_action = np.minimum((u[:, nA + 1] * nA).astype(np.int64), nA - 1)
        actions = np.where(explore, random_action, greedy)
        return actions, ~tied.reshape(-1).take(np.arange(n) * nA + actions)

    def _select_greedy(self, s, v, u_ties, agents):
        """Greedy actions (ties broken by ``u_ties``) and the mask of tied maxima."""
        tied = v == row_max(v)[:, None]
        return row_argmax(np.where(tied, u_ties, -1.0)), tied

    def update(self, s, a, r, s_next, discount, terminal, next_explored=None, mask=None,
               agents=None, option=None) -> np.ndarray:
        """One transition for every agent; returns the TD errors delta_i.

        ``r`` and ``discount`` are scalars or per-agent arrays (the return and discount
        accumulated over an option); ``terminal``: no bootstrap from ``s_next`` (a bool,
        or per-agent flags); ``next_explored``: agents whose next action is exploratory
        (Watkins cuts their traces); ``mask``: only these agents update (the others'
        tables are untouched); ``agents``: instead of a mask, the flat indices of the
        agents that update, every other argument then being theirs (in that order);
        ``option``: per-agent flags of the transitions that are an option's (eq. 17; only
        :class:`SOaN` reads them).
        """
        raise NotImplementedError

    def _target(self, table, r, s_next, discount, terminal, agents=None):
        if terminal is True:
            return np.broadcast_to(np.asarray(r, dtype=float), (self.n_flat if agents is None else len(agents),))
        boot = np.asarray(discount, dtype=float) * row_max(table.reshape(-1, self.n_actions).take(
            self._rows(s_next, agents), axis=0))
        if terminal is not False:  # per-agent terminal flags
            boot = np.where(terminal, 0.0, boot)
        return r + boot

    def end_episode(self, agents: np.ndarray | None = None) -> None:
        """Forget what only lives within an episode (the traces), of every agent or of a bool mask of agents."""

    def state_dict(self, run: int | None = None) -> dict:
        """Arrays to save (``.npz``): of every run, or of run ``run`` alone (its tables as a 1-run learner's)."""
        return {"Q": self._of_run(self.Q, run)}

    def _of_run(self, array: np.ndarray, run: int | None) -> np.ndarray:
        if run is None:
            return array
        if not 0 <= run < self.n_runs:
            raise InputError(f"run {run!r}: expected 0 .. {self.n_runs - 1}")
        return array[run * self.n_agents:(run + 1) * self.n_agents]

    def load_state_dict(self, d: dict, run: int | None = None) -> None:
        """Load arrays of :meth:`state_dict` (into every run, or into run ``run``), each checked (:meth:`_load`)."""
        self._load(d, "Q", self.Q, run)

    def _load(self, d: dict, name: str, table: np.ndarray, run: int | None, actions: bool = False,
              unit: bool = False) -> None:
        """``d[name]`` into ``table`` (run ``run``'s rows), refused (InputError naming it) unless it has their shape,
        finite values, and, for ``actions``, whole numbers in [-1, n_actions) (-1: none yet), for ``unit``, values
        in [0, 1]: so that a forged file cannot index past a table, nor put a frequency outside its range."""
        dest = self._of_run(table, run)
        src = np.asarray(d[name])
        if src.shape != dest.shape:
            raise InputError(f"{name}: expected shape {dest.shape}, got {src.shape}")
        if src.dtype.kind not in "biuf" or (src.dtype.kind == "f" and not np.isfinite(src).all()):
            raise InputError(f"{name}: expected finite numbers, got {src.dtype} values")
        if actions and src.size and (src.dtype.kind == "f" or src.min() < -1 or src.max() >= self.n_actions):
            raise InputError(f"{name}: expected actions, whole numbers in [-1, {self.n_actions})")
        if unit and src.size and (src.min() < 0 or src.max() > 1):
            raise InputError(f"{name}: expected values in [0, 1]")
        dest[...] = src


class QLearners(IndependentLearners):
    """Decentralized Q-learning, eq. (10), for all agents at once."""

    kind = "q"

    def rates(self, delta: np.ndarray) -> np.ndarray | float:
        """Learning rate of each agent's update (alpha; the hysteretic learner overrides it)."""
        return self.config.alpha

    def update(self, s, a, r, s_next, discount, terminal, next_explored=None, mask=None, agents=None, option=None):
        cell = self._rows(s, agents) * self.n_actions + a
        flat = _flat(self.Q)
        q = flat.take(cell)
        delta = self._target(self.Q, r, s_next, discount, terminal, agents) - q
        step = self.rates(delta) * delta
        if mask is not None:
            step = np.where(mask, step, 0.0)
        flat[cell] = q + step  # one cell per agent: no repeated index
        return delta


class HystereticQ(QLearners):
    """Hysteretic Q-learning (Matignon, Laurent and Le Fort-Piat, 2007; the paper's ref. [21]).

    Two learning rates: alpha when the TD error delta >= 0 (good news), beta < alpha when
    delta < 0, so an agent is slow to blame its action for a teammate's exploration.
    beta = alpha is Q-learning.
    """

    kind = "hysteretic"

    def __init__(self, n_agents, n_states, n_actions, config=LearnerConfig(), q0=None, beta: float = 0.01, *,
                 n_runs: int = 1):
        super().__init__(n_agents, n_states, n_actions, config, q0, n_runs=n_runs)
        if not (0 < beta <= config.alpha):
            raise InputError(f"beta = {beta!r}: expected a value in ]0, alpha]")
        self.beta = beta

    def rates(self, delta):
        return np.where(delta >= 0, self.config.alpha, self.beta)

    def state_dict(self, run=None) -> dict:
        return {**super().state_dict(run), "beta": np.array(self.beta)}

    def load_state_dict(self, d: dict, run=None) -> None:
        super().load_state_dict(d, run)
        beta = np.asarray(d["beta"])
        if beta.size != 1 or beta.dtype.kind not in "iuf" or not 0 < float(beta.item()) <= self.config.alpha:
            raise InputError(f"beta = {beta.ravel()[:3]}: expected one value in ]0, alpha = {self.config.alpha}]")
        self.beta = float(beta.item())  # 0-d (or (1,) in files of an earlier writer)


class WatkinsQLambda(IndependentLearners):
    """Watkins's Q(lambda), eq. (11), with sparse accumulating traces cut on exploratory actions.

    The traces are a buffer of the last ``cap`` (state, action) pairs of every agent with
    their traces, newest last (one row per agent: an agent's traces are contiguous, as one cell's
    own; :mod:`airjet_ctrl.native` works on the same rows); a trace below ``trace_threshold`` is set to 0 (it no longer
    counts), and ``cap`` is the age after which every trace is below the threshold, so the
    oldest pair leaves the buffer with a zero trace.  All of an agent's pairs are updated,
    oldest first, in one vectorized call (``np.add.at`` adds in index order, so a pair
    visited twice within the window gets its two updates in the order of the loop of the
    textbook algorithm).  A mask marks agents that do not step this period (finished runs
    of a batch): they neither update nor gain a trace.
    """

    kind = "qlambda"

    def __init__(self, n_agents, n_states, n_actions, config=LearnerConfig(lam=0.7), q0=None, *, n_runs: int = 1):
        super().__init__(n_agents, n_states, n_actions, config, q0, n_runs=n_runs)
        decay = config.gamma * config.lam
        live = 1 if decay <= 0 else math.ceil(math.log(config.trace_threshold) / math.log(decay)) + 1
        self._cap = max(2, live + 1)
        # each pair as its cell s * n_actions + a within its agent's table (so a pair never names another
        # agent's table, and one agent's traces are a cell's own: airjet_ctrl.native)
        self._cell = np.zeros((self.n_flat, self._cap), dtype=np.int64)
        self._e = np.zeros((self.n_flat, self._cap))
        self._block = self._agents * (n_states * n_actions)

    @property
    def live_traces(self) -> int:
        """Number of (state, action) pairs of the buffer with a trace above the threshold for some agent."""
        return int((self._e != 0).any(axis=0).sum())

    def end_episode(self, agents=None) -> None:
        if agents is None:
            self._e[...] = 0.0
        else:
            self._e[agents] = 0.0

    def update(self, s, a, r, s_next, discount, terminal, next_explored=None, mask=None, agents=None, option=None):
        if agents is not None:
            raise InputError("WatkinsQLambda: the traces need every agent's transition (a mask, not agents)")
        cfg = self.config
        local = np.asarray(s) * self.n_actions + a
        flat = _flat(self.Q)
        delta = self._target(self.Q, r, s_next, discount, terminal) - flat.take(self._block + local)
        step = cfg.alpha * delta
        if mask is not None:
            step = np.where(mask, step, 0.0)
        for buf in (self._cell, self._e):  # the oldest pair leaves (its trace is 0)
            buf[:, :-1] = buf[:, 1:]
        self._cell[:, -1] = local
        self._e[:, -1] = 1.0 if mask is None else mask
        # every agent's pairs, oldest first (agents never share a cell: the order across agents is free)
        np.add.at(flat, (self._cell + self._block[:, None]).reshape(-1), (step[:, None] * self._e).reshape(-1))
        if terminal is True:
            self._e[...] = 0.0
            return delta
        self._e *= np.asarray(discount, dtype=float) * cfg.lam
        if terminal is not False:
            self._e[np.asarray(terminal, dtype=bool)] = 0.0
        if next_explored is not None:
            self._e[np.asarray(next_explored, dtype=bool)] = 0.0
        self._e[self._e < cfg.trace_threshold] = 0.0
        return delta


#: SOaN's named parts and their values (the first of each is this project's earlier reading)
SOAN_PARTS = {
    "frequency": ("myopic", "farsighted"),
    "target": ("swung", "optimistic"),
    "new_max": ("hit", "restart"),
    "evaluation": ("interpolate", "swing"),
    "option": ("count", "skip-frequency", "neutral"),
    "qmax_init": ("first-target", "q0"),
}


@dataclass(frozen=True)
class SOaNRule:
    """SOaN's parts, each a named choice (the paper sketches the algorithm in one sentence, section 5.3).

    The paper: "thanks to the computation of a farsighted frequency and to a heuristic
    evaluation of the action values, this algorithm sways from optimistic to neutral
    evaluation according to a detection of the noise in the environment" (refs. [19, 22]).
    Neither reference was found in the stored public material this project could search,
    so each part below is a reading with a name.  The defaults (a farsighted frequency, the
    swung target, the swing evaluation, alpha_f = 0.2) were chosen on the games bench
    (``docs/GAMES.md``) and on table 1's study (``docs/READINGS.md``); the project's earlier
    reading, before the parts were named, was the ``myopic`` frequency with the
    ``interpolate`` evaluation and alpha_f = 0.05 (``airjet_ctrl.games.EARLIER_SOAN``).
    """

    alpha_f: float = 0.2
    """Rate of the frequency F, in ]0, 1].  Problem-dependent: it sets how many outcomes of a pair the
    frequency remembers (0.2 on the conveying task; 0.01 in the games of :mod:`airjet_ctrl.games`,
    where 5000 plays of one state would make a fast frequency chase the teammate's exploration)."""
    frequency: str = "farsighted"
    """``myopic``: on a hit F moves towards 1, on a miss towards 0 (it asks only whether this one
    step reached Qmax); ``farsighted``: on a hit F(s, a) moves towards F(s', a*), a* the agent's
    greedy action in s' (its kept policy-selection action), towards 1 at a terminal transition,
    and towards 0 on a miss, so F(s, a) estimates how often the whole future from (s, a), not
    only its first step, reaches the maximum."""
    target: str = "swung"
    """What the optimistic estimate bootstraps from: ``swung``, max_b E(s', b); ``optimistic``,
    max_b Qmax(s', b) (distributed Q-learning's)."""
    new_max: str = "hit"
    """A target above Qmax: ``hit`` counts it as one more hit; ``restart`` sets F to 1 (recursive FMQ)."""
    evaluation: str = "swing"
    """The values the agent acts on: ``interpolate``, E = F Qmax + (1 - F) Q; ``swing``, E = Qmax
    while F >= ``swing_threshold`` and Q below it."""
    swing_threshold: float = 0.5
    """The frequency at which ``swing`` passes from the neutral to the optimistic value."""
    option: str = "count"
    """An option's transition (eq. 17, through non-controlled observations): ``count`` as any
    transition; ``skip-frequency``: F is left as it is (a return over periods in which the agent
    did not act says little of its teammates' noise); ``neutral``: F and Qmax are left, Q learns."""
    f0: float = 1.0
    """Initial F, in [0, 1]: 1 evaluates an untried action optimistically."""
    qmax_init: str = "first-target"
    """``first-target``: an unvisited pair's Qmax is its first target; ``q0``: Qmax starts at the
    initial Q values (then only raised)."""
    tol: float = 1e-6
    """A target within ``tol`` of Qmax is a hit; E values within ``tol`` of the maximum tie."""
    alpha_max: float = 1.0
    """Rate at which Qmax rises towards a larger target (1: it takes the target)."""

    def __post_init__(self) -> None:
        for name, values in SOAN_PARTS.items():
            if getattr(self, name) not in values:
                raise InputError(f"SOaN {name} = {getattr(self, name)!r}: expected one of {', '.join(values)}")
        for name, ok, expected in (("alpha_f", 0 < self.alpha_f <= 1, "in ]0, 1]"),
                                   ("alpha_max", 0 < self.alpha_max <= 1, "in ]0, 1]"),
                                   ("tol", self.tol >= 0, ">= 0"), ("f0", 0 <= self.f0 <= 1, "in [0, 1]"),
                                   ("swing_threshold", 0 <= self.swing_threshold <= 1, "in [0, 1]")):
            v = getattr(self, name)
            if not finite_number(v) or not ok:
                raise InputError(f"SOaN {name} = {v!r}: expected a value {expected}")

    def to_dict(self) -> dict:
        return asdict(self)

    # the array of policy files: [alpha_f, alpha_max, tol, target is swung, then the later parts]
    def to_array(self) -> np.ndarray:
        idx = {k: float(SOAN_PARTS[k].index(getattr(self, k))) for k in SOAN_PARTS}
        return np.array([self.alpha_f, self.alpha_max, self.tol, float(self.target == "swung"), idx["frequency"],
                         idx["new_max"], idx["evaluation"], self.swing_threshold, idx["option"], self.f0,
                         idx["qmax_init"]])

    @classmethod
    def from_array(cls, v) -> SOaNRule:
        """The rule of a policy file's ``soan_params`` (the 4 values of earlier files: the later parts at their
        first value, the rule those files were learned with)."""
        v = [float(x) for x in np.asarray(v, dtype=float).ravel()]
        if len(v) not in (4, 11):
            raise InputError(f"soan_params: {len(v)} values, expected 4 or 11")

        def part(name, x):
            i = int(x)
            if i != x or not 0 <= i < len(SOAN_PARTS[name]):
                raise InputError(f"soan_params: {name} index {x!r}: expected 0 .. {len(SOAN_PARTS[name]) - 1}")
            return SOAN_PARTS[name][i]

        kw = {"alpha_f": v[0], "alpha_max": v[1], "tol": v[2], "target": "swung" if v[3] else "optimistic",
              **{k: SOAN_PARTS[k][0] for k in ("frequency", "new_max", "evaluation", "option", "qmax_init")},
              "swing_threshold": 0.5, "f0": 1.0}
        if len(v) == 11:
            kw |= {"frequency": part("frequency", v[4]), "new_max": part("new_max", v[5]),
                   "evaluation": part("evaluation", v[6]), "swing_threshold": v[7], "option": part("option", v[8]),
                   "f0": v[9], "qmax_init": part("qmax_init", v[10])}
        return cls(**kw)


class SOaN(IndependentLearners):
    """SOaN, "swing between optimistic or neutral" (the paper's section 5.3 and refs. [19, 22]), part by part.

    Each agent keeps, per (observation, action):

    * ``Q``: a neutral estimate, learned as Q-learning (eq. 10);
    * ``Qmax``: an optimistic estimate, only ever raised: with the target
      t = r + gamma max_b X(s', b) (X = E or Qmax, :attr:`SOaNRule.target`),
      Qmax <- Qmax + alpha_max (t - Qmax) when t > Qmax;
    * ``F``: the frequency with which the outcome of (s, a) reaches Qmax: a *hit* is a target
      t >= Qmax - tol (judged before Qmax is raised); :attr:`SOaNRule.frequency` says what F
      moves towards on a hit (1, or the frequency of what follows), :attr:`SOaNRule.new_max`
      what a new maximum does;
    * ``E``: the values the agent acts on, from F, Qmax and Q (:attr:`SOaNRule.evaluation`):
      optimistic where the outcomes of an action look deterministic (F high: only the
      teammates' exploration lowers its returns), neutral where they look noisy.

    The agent acts epsilon-greedily on E.  Policy selection: among actions whose E ties the
    maximum (within ``tol``), an agent keeps the greedy action it last chose in that
    observation, so that teammates settle on the same one of several equivalent optimal
    joint actions; a new choice among ties is drawn at random.

    In a repeated matrix game (one state, terminal plays, gamma unused) the ``myopic``,
    ``restart``, ``interpolate`` rule is recursive FMQ (:class:`RecursiveFMQ`), and the
    ``farsighted`` rule equals the ``myopic`` one (every play is terminal).  Under the options
    framework (:class:`airjet_ctrl.local.OptionsController`) the next observation of an update
    is always controlled (or the transition is terminal), so a* is always defined.

    Parameters
    ----------
    rule : SOaNRule, optional
        The parts (default :class:`SOaNRule`'s defaults); keyword arguments of
        :class:`SOaNRule` (``alpha_f=0.2``, ``frequency="farsighted"``) set them instead.
        ``bootstrap_e`` (True: ``target="swung"``) is accepted for earlier callers.
    """

    kind = "soan"

    def __init__(self, n_agents, n_states, n_actions, config=LearnerConfig(), q0=None, *, rule: SOaNRule | None = None,
                 n_runs: int = 1, **parts):
        super().__init__(n_agents, n_states, n_actions, config, q0, n_runs=n_runs)
        if "bootstrap_e" in parts:
            parts["target"] = "swung" if parts.pop("bootstrap_e") else "optimistic"
        if rule is not None and parts:
            raise InputError("SOaN: give its rule or its parts, not both")
        try:
            self.rule = rule if rule is not None else SOaNRule(**parts)
        except TypeError as exc:
            raise InputError(f"SOaN: {exc}; its parts are {', '.join(f.name for f in fields(SOaNRule))}") from None
        shape = self.Q.shape
        self.Qmax = self.Q.copy()
        self.visited = np.zeros(shape, dtype=bool)
        self.F = np.full(shape, float(self.rule.f0))
        self.E = self._evaluate(self.F, self.Qmax, self.Q)  # kept up to date entry by entry
        self.last_greedy = np.full((self.n_flat, n_states), -1, dtype=np.int64)

    # the earlier attribute names, read-only
    alpha_f = property(lambda self: self.rule.alpha_f)
    tol = property(lambda self: self.rule.tol)
    bootstrap_e = property(lambda self: self.rule.target == "swung")

    def _evaluate(self, f, qmax, q):
        if self.rule.evaluation == "interpolate":
            return f * qmax + (1 - f) * q
        return np.where(f >= self.rule.swing_threshold, qmax, q)

    def values(self, s, agents=None):
        return self.E.reshape(-1, self.n_actions).take(self._rows(s, agents), axis=0)

    def _select_greedy(self, s, v, u_ties=None, agents=None):
        tied = v >= row_max(v)[:, None] - self.rule.tol
        rows = self._rows(s, agents)
        last = _flat(self.last_greedy)
        prev = last.take(rows)
        keep = (prev >= 0) & tied.reshape(-1).take(np.arange(len(v)) * self.n_actions + np.maximum(prev, 0))
        # a new choice among equal maxima is random (first of them without variates)
        fresh = row_argmax(tied if u_ties is None else np.where(tied, u_ties, -1.0))
        greedy = np.where(keep, prev, fresh)
        last[rows] = greedy
        return greedy, tied

    def greedy(self, s):
        return self._select_greedy(s, self.values(s))[0]

    def kept_greedy(self, rows: np.ndarray) -> np.ndarray:
        """a* of each row (agent, state) of the tables: the kept greedy action where it still ties the maximum
        of E, else the first action of largest E (no draw, nothing written)."""
        v = self.E.reshape(-1, self.n_actions).take(rows, axis=0)
        tied = v >= row_max(v)[:, None] - self.rule.tol
        prev = _flat(self.last_greedy).take(rows)
        keep = (prev >= 0) & tied.reshape(-1).take(np.arange(len(v)) * self.n_actions + np.maximum(prev, 0))
        return np.where(keep, prev, row_argmax(tied))

    def update(self, s, a, r, s_next, discount, terminal, next_explored=None, mask=None, agents=None, option=None):
        """One transition of every (masked, or listed) agent, as :meth:`IndependentLearners.update`.

        ``option``: per-agent flags of the transitions that are an option's (eq. 17), for
        :attr:`SOaNRule.option`; None: none is.
        """
        cfg, rule = self.config, self.rule
        # only the agents that update are touched: gather them once
        if agents is not None:
            i = np.asarray(agents, dtype=np.int64)
        elif mask is None:
            i = self._agents
        else:
            i = np.flatnonzero(mask)
            if len(i) == 0:
                return np.zeros(self.n_flat)
            s, a, s_next = np.asarray(s)[i], np.asarray(a)[i], np.asarray(s_next)[i]
            r = np.asarray(r)[i] if np.ndim(r) else r
            discount = np.asarray(discount)[i] if np.ndim(discount) else discount
            terminal = terminal if isinstance(terminal, bool) else np.asarray(terminal)[i]
            option = None if option is None else np.asarray(option)[i]
        nA = self.n_actions
        rows_next = self._base[i] + s_next
        cell = (self._base[i] + s) * nA + a
        boot_q = 0.0 if terminal is True else discount * row_max(self.Q.reshape(-1, nA).take(rows_next, 0))
        table = self.E if rule.target == "swung" else self.Qmax
        boot_max = 0.0 if terminal is True else discount * row_max(table.reshape(-1, nA).take(rows_next, 0))
        if terminal is not True and terminal is not False:
            boot_q, boot_max = np.where(terminal, 0.0, boot_q), np.where(terminal, 0.0, boot_max)
        Qf, Mf, Ff, Vf = (_flat(x) for x in (self.Q, self.Qmax, self.F, self.visited))
        q0 = Qf.take(cell)
        delta = r + boot_q - q0
        q = q0 + cfg.alpha * delta                       # neutral estimate: Q-learning
        t = r + boot_max                                  # optimistic target
        qmax = Mf.take(cell)
        seen = Vf.take(cell) if rule.qmax_init == "first-target" else np.ones(len(cell), dtype=bool)
        hit = ~seen | (t >= qmax - rule.tol)
        f0 = Ff.take(cell)
        if rule.frequency == "myopic":
            f = f0 + rule.alpha_f * (hit - f0)
        else:  # farsighted: what follows the hit counts too
            if terminal is True:
                ahead = 1.0
            else:
                ahead = Ff.take(rows_next * nA + self.kept_greedy(rows_next))
                if terminal is not False:
                    ahead = np.where(terminal, 1.0, ahead)
            f = f0 + rule.alpha_f * (np.where(hit, ahead, 0.0) - f0)
        if rule.new_max == "restart":
            f = np.where(~seen | (t > qmax + rule.tol), 1.0, f)
        qmax_new = np.where(~seen, t, np.where(t > qmax, qmax + rule.alpha_max * (t - qmax), qmax))
        visited = True
        if option is not None and rule.option != "count":
            opt = np.asarray(option, dtype=bool)
            f = np.where(opt, f0, f)
            if rule.option == "neutral":
                qmax_new = np.where(opt, qmax, qmax_new)
                visited = ~opt | Vf.take(cell)
        Qf[cell], Mf[cell], Ff[cell] = q, qmax_new, f
        Vf[cell] = visited
        _flat(self.E)[cell] = self._evaluate(f, qmax_new, q)
        if mask is None:
            return delta  # every agent's, or those of ``agents``
        full = np.zeros(self.n_flat)
        full[i] = delta
        return full

    def state_dict(self, run=None) -> dict:
        return {**super().state_dict(run), **{k: self._of_run(getattr(self, k), run)
                                              for k in ("Qmax", "visited", "F", "last_greedy")},
                "soan_params": self.rule.to_array()}

    def load_state_dict(self, d: dict, run=None) -> None:
        super().load_state_dict(d, run)
        self._load(d, "Qmax", self.Qmax, run)
        self._load(d, "visited", self.visited, run)
        self._load(d, "F", self.F, run, unit=True)
        self._load(d, "last_greedy", self.last_greedy, run, actions=True)
        params = np.asarray(d["soan_params"])
        if params.dtype.kind not in "iuf" or not np.isfinite(params).all():
            raise InputError(f"soan_params: expected finite numbers, got {params.ravel()[:11]}")
        self.rule = SOaNRule.from_array(params)
        self.E[...] = self._evaluate(self.F, self.Qmax, self.Q)


class RecursiveFMQ(SOaN):
    """Recursive FMQ (Matignon, Laurent and Le Fort-Piat, 2008; their 2012 survey): SOaN's myopic part alone.

    For a repeated matrix game: Q(a) learns the mean payoff, Qmax(a) the largest one seen; a
    new maximum sets F(a) to 1, a play that reaches Qmax moves F towards 1 and any other
    towards 0, at rate alpha_f; the agent acts on E = F Qmax + (1 - F) Q, with SOaN's policy
    selection.  It is :class:`SOaN` with the rule fixed to ``myopic``, ``restart``,
    ``interpolate`` and the ``optimistic`` target (which only matters in a Markov game, where
    this is the myopic extension: it is no published algorithm there).
    """

    kind = "rfmq"
    FIXED = {"frequency": "myopic", "new_max": "restart", "evaluation": "interpolate", "target": "optimistic"}

    def __init__(self, n_agents, n_states, n_actions, config=LearnerConfig(), q0=None, *, alpha_f: float = 0.05,
                 tol: float = 1e-6, n_runs: int = 1):
        super().__init__(n_agents, n_states, n_actions, config, q0, n_runs=n_runs,
                         rule=SOaNRule(alpha_f=alpha_f, tol=tol, **self.FIXED))

    def load_state_dict(self, d: dict, run=None) -> None:
        super().load_state_dict(d, run)
        if any(getattr(self.rule, k) != v for k, v in self.FIXED.items()):
            raise InputError("rfmq: the table's rule is not recursive FMQ's")


class DistributedQ(IndependentLearners):
    """Distributed Q-learning (Lauer and Riedmiller, 2000): optimistic values and a policy changed only by progress.

    Q_i(s, a) <- max(Q_i(s, a), r + gamma max_b Q_i(s', b)): an agent assumes its teammates
    will play their best, so a value is never lowered.  Equilibrium selection: the policy
    pi_i(s) changes only when an update raises max_b Q_i(s, b), and then to the action just
    updated; until a state's first such update the agent acts at random there.  The agent
    acts epsilon-greedily on pi.  It is exact in deterministic cooperative games with
    non-negative rewards from zero initial values; with ``q0`` below the smallest return
    (``q0`` = that value) it also covers punishments.

    Parameters
    ----------
    q0 : float or ndarray, optional
        Initial values (a number for every entry, or tables as :class:`IndependentLearners`).
    """

    kind = "distributed-q"

    def __init__(self, n_agents, n_states, n_actions, config=LearnerConfig(), q0=None, *, n_runs: int = 1):
        if q0 is not None and np.ndim(q0) == 0:
            q0 = np.full((n_agents, n_states, n_actions), float(q0))
        super().__init__(n_agents, n_states, n_actions, config, q0, n_runs=n_runs)
        self.policy = np.full((self.n_flat, n_states), -1, dtype=np.int64)

    def _select_greedy(self, s, v, u_ties, agents):
        tied = v == row_max(v)[:, None]
        pi = _flat(self.policy).take(self._rows(s, agents))
        fresh = row_argmax(np.where(tied, u_ties, -1.0))
        known = pi >= 0
        greedy = np.where(known, pi, fresh)
        # the policy's action is the greedy one: only another action is exploratory
        tied = np.where(known[:, None], np.arange(self.n_actions) == greedy[:, None], tied)
        return greedy, tied

    def greedy(self, s):
        v = self.values(s)
        return self._select_greedy(s, v, np.zeros_like(v), None)[0]

    def update(self, s, a, r, s_next, discount, terminal, next_explored=None, mask=None, agents=None, option=None):
        nA = self.n_actions
        rows = self._rows(s, agents)
        cell = rows * nA + a
        flat = _flat(self.Q)
        q = flat.take(cell)
        best = row_max(self.Q.reshape(-1, nA).take(rows, axis=0))
        t = self._target(self.Q, r, s_next, discount, terminal, agents)
        raise_ = t > q
        if mask is not None:
            raise_ &= np.asarray(mask, dtype=bool)
        flat[cell] = np.where(raise_, t, q)
        progressed = raise_ & (t > best)  # max_b Q(s, b) rose: the policy follows
        pol = _flat(self.policy)
        pol[rows[progressed]] = np.asarray(a)[progressed] if np.ndim(a) else a
        return t - q

    def state_dict(self, run=None) -> dict:
        return {**super().state_dict(run), "policy": self._of_run(self.policy, run)}

    def load_state_dict(self, d: dict, run=None) -> None:
        super().load_state_dict(d, run)
        self._load(d, "policy", self.policy, run, actions=True)
