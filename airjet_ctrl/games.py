"""A bench of cooperative games for independent learners: matrix games and small Markov games.

Two agents with three actions each play episodes of a team game and receive the same
reward; an independent learner sees the state, its own action and the reward, never its
teammate's action (the paper's section 4.3; Claus and Boutilier 1998).  Every game is a
:class:`TeamGame`: states, and for each state and joint action a list of outcomes
(probability, reward, next state, or ``TERMINAL``).  A repeated matrix game is the game
of one state whose every outcome is terminal.

=================================  ===============================================================
game                               what it tests
=================================  ===============================================================
``climbing``                       the optimum (a, a) = 11 beside -30 penalties; (b, b) = 7,
                                   (c, c) = 5 are easier to reach (Claus and Boutilier 1998):
                                   shadowed equilibria
``climbing-partially-stochastic``  (b, b) pays 14 or 0 (mean 7): an optimistic learner is lured there
``climbing-fully-stochastic``      every joint action pays one of two values with equal probability,
                                   with the means of the climbing game (Kapetanakis and Kudenko 2002)
``penalty-k``                      two optima (a, a), (c, c) = 10 with k for (a, c), (c, a);
                                   (b, b) = 2 (Claus and Boutilier 1998), k = -100 and -25: Pareto
                                   selection
``boutilier-k``                    Boutilier's coordination game (1999): in s1 agent 1 picks the
                                   risky branch (a: s2) or the safe one (b: s3); in s2 the agents
                                   must match ((a, a) or (b, b): +10, otherwise k); s3 pays +5
                                   whatever they do; k = -10 and -100
``boutilier-stochastic``           this project's variant of it: the safe branch pays 12 or -2 (mean 5)
``chain``                          three stages, the climbing game at the last one and reward 0
                                   before: the value, and any frequency, must travel back two steps
``chain-late-noise``               the same with the partially stochastic climbing game at the last
                                   stage: the noise appears only at a later state
=================================  ===============================================================

A run succeeds when the final greedy joint policy (each agent's greedy action, without
exploration) has the optimal expected return from the start, computed exactly from the
game's model (:meth:`TeamGame.policy_value`).

Randomness: run j of a bench cell draws its agents' decision variates and its outcomes from
the key ``episode_key(seed, j)`` and the step counter alone
(:mod:`airjet_ctrl.randomness`), so a run's result does not depend on how many runs are
played together.

The published settings of these games (the learners' rates, the exploration schedules, the
number of plays) are in the authors' papers, which the project could not consult (see
``docs/GAMES.md``); :data:`PROTOCOL` is this project's, the same for every learner.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import InputError
from .learners import (
    DistributedQ,
    HystereticQ,
    IndependentLearners,
    LearnerConfig,
    QLearners,
    RecursiveFMQ,
    SOaN,
    SOaNRule,
)
from .randomness import agent_uniforms, episode_key, period_uniforms

__all__ = ["TERMINAL", "TeamGame", "GAMES", "matrix_game", "PROTOCOL", "Protocol", "BENCH_LEARNERS", "play_game",
           "bench", "DETERMINISTIC", "PARTIALLY_STOCHASTIC"]

TERMINAL = -1
N_ACTIONS = 3


@dataclass(frozen=True)
class TeamGame:
    """A cooperative Markov game of two agents with three actions each.

    Attributes
    ----------
    name : str
    n_states : int
    outcomes : dict
        ``outcomes[(s, a1, a2)]``: a tuple of (probability, reward, next state or
        :data:`TERMINAL`); probabilities sum to 1.
    start : int
        The start state of every episode.
    source : str
        Where the game comes from.
    """

    name: str
    n_states: int
    outcomes: dict
    start: int = 0
    source: str = ""
    _table: tuple = field(default=(), repr=False, compare=False)

    def __post_init__(self) -> None:
        for s in range(self.n_states):
            for a1 in range(N_ACTIONS):
                for a2 in range(N_ACTIONS):
                    outs = self.outcomes.get((s, a1, a2))
                    if not outs or abs(sum(p for p, _, _ in outs) - 1.0) > 1e-12:
                        raise InputError(f"{self.name}: outcomes of ({s}, {a1}, {a2}) missing or not summing to 1")
        # the outcomes as arrays (S, A, A, K): cumulative probability, reward, next state (K outcomes at most)
        k = max(len(v) for v in self.outcomes.values())
        cum = np.ones((self.n_states, N_ACTIONS, N_ACTIONS, k))
        rew = np.zeros_like(cum)
        nxt = np.full(cum.shape, TERMINAL, dtype=np.int64)
        for (s, a1, a2), outs in self.outcomes.items():
            c = 0.0
            for j, (p, r, s2) in enumerate(outs):
                c += p
                cum[s, a1, a2, j], rew[s, a1, a2, j], nxt[s, a1, a2, j] = c, r, s2
            cum[s, a1, a2, len(outs) - 1:] = 1.0
            rew[s, a1, a2, len(outs):] = rew[s, a1, a2, len(outs) - 1]
            nxt[s, a1, a2, len(outs):] = nxt[s, a1, a2, len(outs) - 1]
        object.__setattr__(self, "_table", (cum, rew, nxt))

    def sample(self, s: np.ndarray, a1: np.ndarray, a2: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rewards and next states of the joint actions in states ``s``, from uniform variates ``u``."""
        cum, rew, nxt = self._table
        j = (u[:, None] >= cum[s, a1, a2]).sum(axis=1)
        j = np.minimum(j, cum.shape[-1] - 1)
        return rew[s, a1, a2, j], nxt[s, a1, a2, j]

    def policy_value(self, pi1: np.ndarray, pi2: np.ndarray, gamma: float) -> float:
        """Expected discounted return from the start of the deterministic joint policy (pi1[s], pi2[s])."""
        v = np.zeros(self.n_states)
        for _ in range(10 * self.n_states + 10):  # the games are acyclic: n_states sweeps are exact
            new = np.zeros(self.n_states)
            for s in range(self.n_states):
                new[s] = sum(p * (r + (0.0 if s2 == TERMINAL else gamma * v[s2]))
                             for p, r, s2 in self.outcomes[(s, int(pi1[s]), int(pi2[s]))])
            if np.array_equal(new, v):
                break
            v = new
        return float(v[self.start])

    def optimal_value(self, gamma: float) -> float:
        """The largest expected return from the start over deterministic joint policies (value iteration)."""
        v = np.zeros(self.n_states)
        for _ in range(10 * self.n_states + 10):
            new = np.array([max(sum(p * (r + (0.0 if s2 == TERMINAL else gamma * v[s2]))
                                    for p, r, s2 in self.outcomes[(s, a1, a2)])
                                for a1 in range(N_ACTIONS) for a2 in range(N_ACTIONS)) for s in range(self.n_states)])
            if np.array_equal(new, v):
                break
            v = new
        return float(v[self.start])


def matrix_game(name: str, payoff, source: str = "") -> TeamGame:
    """A repeated matrix game: ``payoff[a1][a2]`` is a number or a tuple of equally likely numbers."""
    out = {}
    for a1 in range(N_ACTIONS):
        for a2 in range(N_ACTIONS):
            v = payoff[a1][a2]
            values = v if isinstance(v, tuple) else (v,)
            out[(0, a1, a2)] = tuple((1.0 / len(values), float(x), TERMINAL) for x in values)
    return TeamGame(name, 1, out, 0, source)


CLIMBING = [[11, -30, 0], [-30, 7, 6], [0, 0, 5]]
CLIMBING_PARTIAL = [[11, -30, 0], [-30, (14, 0), 6], [0, 0, 5]]
CLIMBING_FULL = [[(10, 12), (5, -65), (8, -8)], [(5, -65), (14, 0), (12, 0)], [(5, -5), (5, -5), (10, 0)]]


def _penalty(k: float):
    return [[10, 0, k], [0, 2, 0], [k, 0, 10]]


def _boutilier(name: str, k: float, safe=(5.0,), source: str = "") -> TeamGame:
    """s1 (0): agent 1's a -> s2 (1), b or c -> s3 (2), reward 0; s2: matching actions +10, else k; s3: ``safe``."""
    out = {}
    for a1 in range(N_ACTIONS):
        for a2 in range(N_ACTIONS):
            out[(0, a1, a2)] = ((1.0, 0.0, 1 if a1 == 0 else 2),)
            out[(1, a1, a2)] = ((1.0, 10.0 if a1 == a2 else float(k), TERMINAL),)
            out[(2, a1, a2)] = tuple((1.0 / len(safe), float(x), TERMINAL) for x in safe)
    return TeamGame(name, 3, out, 0, source)


def _chain(name: str, last, stages: int = 3, source: str = "") -> TeamGame:
    out = {}
    for s in range(stages):
        for a1 in range(N_ACTIONS):
            for a2 in range(N_ACTIONS):
                if s < stages - 1:
                    out[(s, a1, a2)] = ((1.0, 0.0, s + 1),)
                else:
                    v = last[a1][a2]
                    values = v if isinstance(v, tuple) else (v,)
                    out[(s, a1, a2)] = tuple((1.0 / len(values), float(x), TERMINAL) for x in values)
    return TeamGame(name, stages, out, 0, source)


GAMES: dict[str, TeamGame] = {g.name: g for g in (
    matrix_game("climbing", CLIMBING, "Claus and Boutilier 1998"),
    matrix_game("climbing-partially-stochastic", CLIMBING_PARTIAL, "Kapetanakis and Kudenko 2002"),
    matrix_game("climbing-fully-stochastic", CLIMBING_FULL, "Kapetanakis and Kudenko 2002"),
    matrix_game("penalty-100", _penalty(-100.0), "Claus and Boutilier 1998, k = -100"),
    matrix_game("penalty-25", _penalty(-25.0), "Claus and Boutilier 1998, k = -25"),
    _boutilier("boutilier-10", -10.0, source="Boutilier 1999, k = -10"),
    _boutilier("boutilier-100", -100.0, source="Boutilier 1999, k = -100"),
    _boutilier("boutilier-stochastic", -10.0, (12.0, -2.0), "this project's variant of Boutilier 1999: the safe "
                                                             "branch pays 12 or -2, k = -10"),
    _chain("chain", CLIMBING, source="this project's: the climbing game after two steps of reward 0"),
    _chain("chain-late-noise", CLIMBING_PARTIAL,
           source="this project's: the partially stochastic climbing game after two steps of reward 0"),
)}
#: the games whose outcomes are all deterministic, and those whose noise lies off the optimum
DETERMINISTIC = ("climbing", "penalty-100", "penalty-25", "boutilier-10", "boutilier-100", "chain")
PARTIALLY_STOCHASTIC = ("climbing-partially-stochastic", "boutilier-stochastic", "chain-late-noise")


@dataclass(frozen=True)
class Protocol:
    """How every learner plays a bench cell (this project's; the same for all learners)."""

    episodes: int = 5000
    """Episodes per run (a matrix game's episode is one play)."""
    eps_start: float = 0.3
    eps_end: float = 0.01
    """Exploration decays geometrically from ``eps_start`` to ``eps_end`` over the episodes."""
    alpha: float = 0.1
    gamma: float = 0.9
    beta: float = 0.01
    """Hysteretic Q-learning's rate of the decreases."""
    alpha_f: float = 0.01
    """The frequency's rate of recursive FMQ and SOaN."""


PROTOCOL = Protocol()


#: SOaN's earlier reading in this project (before its parts were named): every bench variant below
#: is this rule with the parts its name gives changed, whatever the current default rule is
EARLIER_SOAN = {"frequency": "myopic", "target": "swung", "new_max": "hit", "evaluation": "interpolate",
                "swing_threshold": 0.5, "option": "count", "f0": 1.0, "qmax_init": "first-target", "tol": 1e-6,
                "alpha_max": 1.0}


def _soan(**parts):
    rule = {**EARLIER_SOAN, **parts}
    return lambda n, S, cfg, p: SOaN(n, S, N_ACTIONS, cfg, rule=SOaNRule(alpha_f=p.alpha_f, **rule))


def _default_soan(n, S, cfg, p):
    return SOaN(n, S, N_ACTIONS, cfg, rule=replace(SOaNRule(), alpha_f=p.alpha_f))


#: the learners of the bench: name -> factory(n_agents, n_states, LearnerConfig, Protocol)
BENCH_LEARNERS: dict[str, Callable[..., IndependentLearners]] = {
    "q": lambda n, S, cfg, p: QLearners(n, S, N_ACTIONS, cfg),
    "hysteretic": lambda n, S, cfg, p: HystereticQ(n, S, N_ACTIONS, cfg, beta=p.beta),
    "distributed-q": lambda n, S, cfg, p: DistributedQ(n, S, N_ACTIONS, cfg, q0=-1e3),
    "rfmq": lambda n, S, cfg, p: RecursiveFMQ(n, S, N_ACTIONS, cfg, alpha_f=p.alpha_f),
    "soan": _default_soan,  # the default rule (SOaNRule()), at the protocol's alpha_f
    "soan-myopic": _soan(),
    "soan-myopic-optimistic": _soan(target="optimistic"),
    "soan-farsighted": _soan(frequency="farsighted"),
    "soan-farsighted-f0.5": _soan(frequency="farsighted", f0=0.5),
    "soan-farsighted-optimistic": _soan(frequency="farsighted", target="optimistic"),
    "soan-farsighted-optimistic-restart": _soan(frequency="farsighted", target="optimistic", new_max="restart"),
    "soan-swing": _soan(evaluation="swing"),
    "soan-farsighted-swing": _soan(frequency="farsighted", evaluation="swing"),
    "soan-farsighted-optimistic-swing": _soan(frequency="farsighted", target="optimistic", evaluation="swing"),
}


def play_game(make: Callable, game: TeamGame, n_runs: int, seed: int = 1, protocol: Protocol = PROTOCOL,
              runs: np.ndarray | None = None) -> np.ndarray:
    """Play ``n_runs`` independent runs of ``game``; per run, whether its final greedy joint policy is optimal.

    Parameters
    ----------
    make : callable
        ``make(n_agents, n_states, config, protocol)`` -> a learner (agents 2j and 2j + 1 play run j).
    runs : ndarray of int, optional
        The runs' indices (their keys ``episode_key(seed, j)``; default 0 .. n_runs - 1).
    """
    runs = np.arange(n_runs) if runs is None else np.asarray(runs, dtype=np.int64)
    R = len(runs)
    cfg = LearnerConfig(alpha=protocol.alpha, gamma=protocol.gamma, epsilon=protocol.eps_start)
    L = make(2 * R, game.n_states, cfg, protocol)
    keys = np.array([episode_key(seed, int(j)) for j in runs], dtype=np.uint64)
    world = np.array([episode_key(seed, int(j), 1) for j in runs], dtype=np.uint64)  # the outcomes' draws
    decay = (protocol.eps_end / protocol.eps_start) ** (1.0 / max(protocol.episodes - 1, 1))
    eps = protocol.eps_start
    counter = np.zeros(R, dtype=np.int64)
    for _ in range(protocol.episodes):
        s = np.full(R, game.start, dtype=np.int64)
        live = np.arange(R)
        while len(live):
            agents = np.stack([2 * live, 2 * live + 1], axis=1).ravel()
            u = agent_uniforms(keys[live], counter[live], np.arange(2 * len(live)), 2, N_ACTIONS + 2)
            a = L.choose(np.repeat(s[live], 2), u, eps, agents)[0]
            r, s2 = game.sample(s[live], a[0::2], a[1::2], period_uniforms(world[live], counter[live], 1)[:, 0])
            term = s2 == TERMINAL
            nxt = np.where(term, 0, s2)
            L.update(np.repeat(s[live], 2), a, np.repeat(r, 2), np.repeat(nxt, 2), protocol.gamma,
                     np.repeat(term, 2), agents=agents)
            counter[live] += 1
            s[live] = nxt
            live = live[~term]
        eps *= decay
    best = game.optimal_value(protocol.gamma)
    ok = np.zeros(R, bool)
    states = np.arange(game.n_states)
    greedy = {}
    for j in range(R):
        for i in (0, 1):
            agent = np.full(game.n_states, 2 * j + i)
            v = L.values(states, agent)
            greedy[i] = L._select_greedy(states, v, np.zeros_like(v), agent)[0]
        ok[j] = abs(game.policy_value(greedy[0], greedy[1], protocol.gamma) - best) <= 1e-9 * max(1.0, abs(best))
    return ok


def bench(learners: dict | None = None, games: list[str] | None = None, n_runs: int = 200, seed: int = 1,
          protocol: Protocol = PROTOCOL, progress: Callable | None = None) -> dict:
    """Every learner on every game: ``{(learner, game): fraction of runs optimal}``."""
    learners = BENCH_LEARNERS if learners is None else learners
    names = list(GAMES) if games is None else list(games)
    for g in names:
        if g not in GAMES:
            raise InputError(f"game {g!r}: expected one of {', '.join(GAMES)}")
    out = {}
    for ln, make in learners.items():
        for g in names:
            out[(ln, g)] = float(np.mean(play_game(make, GAMES[g], n_runs, seed, protocol)))
            if progress is not None:
                progress(ln, g, out[(ln, g)])
    return out
