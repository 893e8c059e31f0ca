"""Co-simulation steps per second during training: FMU + learning agents through the master.

Usage::

    python benchmarks/bench_training.py [--episodes 200] [--repeat 3]

Two loops, each timed over the same seeded episodes, several repetitions (median, min-max):
conveying with 96 Watkins Q(lambda) agents (lambda 0.7, transient bias of the conveying
field) and stabilization with 10 Q-learning column agents.  Every repetition starts from
fresh tables, so the episodes (and their lengths) are the same in each.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from co_sim import (
    Simulation,
    TrainConfig,
    get_task,
    make_learning_controller,
)


def rate(task_name: str, episodes: int) -> tuple[float, int]:
    task = get_task(task_name)
    cfg = TrainConfig.paper(task_name, trials=episodes)
    with Simulation(task) as sim:
        ctl = make_learning_controller(cfg, sim)
        steps = 0
        t0 = time.perf_counter()
        for k in range(episodes):
            steps += len(sim.run(ctl, rng=np.random.default_rng([1, k]), learn=True).reward)
        return steps / (time.perf_counter() - t0), steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print("| loop | steps per repetition | steps/s (median) | steps/s (min .. max) |")
    print("|---|---|---|---|")
    for name, label in (("conveying", "FMU + 96 Q(lambda) agents (conveying)"),
                        ("stabilization", "FMU + 10 Q-learning agents (stabilization)")):
        runs = [rate(name, args.episodes) for _ in range(args.repeat)]
        r = [v for v, _ in runs]
        print(f"| {label} | {runs[0][1]} | {statistics.median(r):,.0f} | {min(r):,.0f} .. {max(r):,.0f} |")


if __name__ == "__main__":
    main()
