"""Repeated cooperative matrix games: where independent learners are usually compared.

Two agents play a 3 x 3 team game again and again and receive the same payoff; an
independent learner sees only its own action and the payoff (Claus and Boutilier 1998;
Kapetanakis and Kudenko 2002; Matignon, Laurent and Le Fort-Piat 2012).

* climbing game: the optimal joint action (a, a) = 11 is surrounded by -30 penalties;
  (b, b) = 7 and (c, c) = 5 are easier to reach;
* partially stochastic climbing game: (b, b) pays 14 or 0 with equal probability
  (mean 7), so an optimistic learner is lured to it;
* penalty game (k = -100): two optimal joint actions (a, a) and (c, c) = 10, with k for
  the mis-coordinated (a, c) and (c, a); (b, b) = 2 is safe.

Runs are vectorized: ``n_runs`` independent games are ``2 n_runs`` agents of one learner
object (one state), agents 2j and 2j + 1 playing game j.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CLIMBING", "PENALTY", "GAMES", "play"]

CLIMBING = np.array([[11.0, -30.0, 0.0], [-30.0, 7.0, 6.0], [0.0, 0.0, 5.0]])
PENALTY = np.array([[10.0, 0.0, -100.0], [0.0, 2.0, 0.0], [-100.0, 0.0, 10.0]])
GAMES = {"climbing": (CLIMBING, False), "climbing-stochastic": (CLIMBING, True), "penalty": (PENALTY, False)}


def _payoff(game: str, a1: np.ndarray, a2: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    table, stochastic = GAMES[game]
    r = table[a1, a2]
    if stochastic:  # (b, b): 14 or 0 with equal probability
        bb = (a1 == 1) & (a2 == 1)
        r = np.where(bb, np.where(rng.random(len(r)) < 0.5, 14.0, 0.0), r)
    return r


def play(make_learners, game: str, n_runs: int, n_steps: int, rng: np.random.Generator,
         eps_start: float = 0.5, eps_end: float = 0.01) -> float:
    """Fraction of runs whose final greedy joint action is optimal.

    Parameters
    ----------
    make_learners : callable
        ``make_learners(n_agents)`` -> a learner with one state and three actions.
    game : str
        A key of :data:`GAMES`.
    n_runs, n_steps : int
        Independent games, and plays per game.
    eps_start, eps_end : float
        Exploration decays geometrically from ``eps_start`` to ``eps_end`` over the plays.
    """
    table, _ = GAMES[game]
    learners = make_learners(2 * n_runs)
    s = np.zeros(2 * n_runs, dtype=np.int64)
    decay = (eps_end / eps_start) ** (1.0 / max(n_steps - 1, 1))
    eps = eps_start
    for _ in range(n_steps):
        a, _ = learners.choose(s, rng, eps)
        r = _payoff(game, a[0::2], a[1::2], rng)
        learners.update(s, a, np.repeat(r, 2), s, 0.0, True)
        eps *= decay
    g, _ = learners.choose(s, rng, 0.0)
    best = table.max()
    return float(np.mean(table[g[0::2], g[1::2]] == best))
