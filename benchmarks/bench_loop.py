"""Steps per second of the full learning loops (FMU + 96 agents), as `python benchmarks/bench_loop.py` prints them."""
from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from co_sim import (
    Simulation,
    TrainConfig,
    get_task,
    make_learning_controller,
    make_local_controller,
)


def loop_rate(kind: str, episodes: int) -> tuple[float, int]:
    if kind == "soan":
        task = get_task("conveying-local")
        sim = Simulation(task)
        ctl = make_local_controller("soan", sim.layout)
    else:
        task = get_task("conveying")
        sim = Simulation(task)
        ctl = make_learning_controller(TrainConfig.paper("conveying", trials=episodes), sim)
    steps = 0
    t0 = time.perf_counter()
    for k in range(episodes):
        steps += len(sim.run(ctl, rng=np.random.default_rng([1, k]), learn=True).reward)
    dt = time.perf_counter() - t0
    sim.close()
    return steps / dt, steps


if __name__ == "__main__":
    episodes = int(sys.argv[1]) if len(sys.argv) > 1 else 60
    for kind in ("soan", "qlambda"):
        r = [loop_rate(kind, episodes) for _ in range(3)]
        print(kind, f"{statistics.median(v for v, _ in r):,.0f} steps/s over {r[0][1]} steps")
