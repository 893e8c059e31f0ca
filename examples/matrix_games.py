"""The three independent learners on the cooperative matrix games: fraction of runs ending optimal.

    python examples/matrix_games.py [RUNS]

Protocol: two agents, one state, three actions; 10^4 plays per run with epsilon-greedy
exploration decaying geometrically from 0.3 to 0.01; alpha 0.1; hysteretic beta 0.01;
SOaN alpha_f 0.001.  A run ends optimal when both agents' greedy actions form an optimal
joint action.  Prints a Markdown table (docs/MATRIX_GAMES.md holds the 500-run one).
"""

import sys

import numpy as np

from airjet_ctrl.learners import HystereticQ, LearnerConfig, QLearners, SOaN
from airjet_ctrl.matrix_games import GAMES, play

runs = int(sys.argv[1]) if len(sys.argv) > 1 else 500
cfg = LearnerConfig(alpha=0.1, gamma=0.0, epsilon=0.1)
learners = {
    "Q-learning": lambda n: QLearners(n, 1, 3, cfg),
    "Hysteretic Q-learning": lambda n: HystereticQ(n, 1, 3, cfg, beta=0.01),
    "SOaN": lambda n: SOaN(n, 1, 3, cfg, alpha_f=0.001),
}
print(f"| learner | {' | '.join(GAMES)} |")
print("|---|" + "---|" * len(GAMES))
for name, make in learners.items():
    cells = [f"{play(make, g, runs, 10_000, np.random.default_rng(0), eps_start=0.3):.1%}" for g in GAMES]
    print(f"| {name} | {' | '.join(cells)} |")
