"""The learners' C step against the Python reference and against the plant alone, side by side in one run.

Usage::

    python benchmarks/bench_learner_path.py [--episodes 6] [--repeat 3] [--batch 32]

For each loop (SOaN with the options framework on conveying-local, 96 agents; Watkins
Q(lambda) with the bias on conveying, 96 agents; Q-learning on stabilization, 10 column
agents), at a batch of R runs and at R = 1, it times the same seeded episodes three ways in
the same process, one after the other, each repetition from fresh tables:

* ``python``: the learning loop with the controller on the Python path (the reference);
* ``c``: the same loop on the C path (:mod:`airjet_ctrl.native`);
* ``replay``: the valve commands the learning run gave, replayed through the same batched
  loop (the Python one: a replay has no C learner) by a controller that only hands them back:
  the plant, the task and the loop's bookkeeping, with no learner;
* ``plant``: the steps of that replay over the time spent inside the batched plant's C call
  alone (``BatchPlant.step``): the limit, the plant.

It checks that both paths give the same returns (they are bit-identical) and prints steps/s
(median of the repetitions, min-max), the C path's speed-up over Python, and C / replay.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from airjet_ctrl.randomness import episode_key
from co_sim import BatchSimulation, TrainConfig, get_task, make_learning_controller, make_local_controller


class _Replay:
    """Hands back the valve commands each run's episodes had, period by period: the loop without a learner."""

    observation = None

    def __init__(self, episodes, like) -> None:
        self.valves = [[e.valves for e in run] for run in episodes]
        self.n_runs, self.n_nozzles, self.observation = like.n_runs, like.n_nozzles, like.observation
        self.episode = [-1] * self.n_runs
        self.k = [0] * self.n_runs

    def reset_runs(self, runs, keys) -> None:
        for r in np.atleast_1d(runs):
            self.episode[int(r)] += 1
            self.k[int(r)] = 0

    def reset(self, rng=None) -> None:  # a batch of one runs through the single-run master
        self.reset_runs([0], None)

    def act_batch(self, obs, active=None):
        out = np.zeros((self.n_runs, self.n_nozzles), dtype=np.int8)
        for r in range(self.n_runs) if active is None else np.flatnonzero(active):
            out[r] = self.valves[r][self.episode[r]][self.k[r]]
            self.k[r] += 1
        return out

    def act(self, obs):
        return self.act_batch(np.asarray(obs)[None])[0]

    def learn_batch(self, *args) -> None:
        pass

    def learn(self, *args) -> None:
        pass


LOOPS = {
    "soan, conveying-local (options)": ("conveying-local", "soan"),
    "q(lambda) + bias, conveying": ("conveying", "qlambda"),
    "q-learning, stabilization": ("stabilization", "q"),
}


def _controller(task_name: str, algo: str, sim, R: int, path: str):
    if algo == "soan":
        return make_local_controller("soan", sim.layout, n_runs=R, path=path)
    cfg = TrainConfig.paper(task_name, algo=algo)
    return make_learning_controller(cfg, sim, n_runs=R, path=path)


def measure(task_name: str, algo: str, R: int, episodes: int) -> dict:
    """Steps/s of each way (one repetition) and the returns of both paths."""
    task = get_task(task_name)
    keys = [[episode_key(7, r, e) for e in range(episodes)] for r in range(R)]
    out = {}
    with BatchSimulation(task, R) as sim:
        for path in ("python", "c"):
            ctl = _controller(task_name, algo, sim, R, path)
            assert ctl.path == path, (path, ctl.path)
            t0 = time.perf_counter()
            res = sim.run(ctl, keys, learn=True, keep="episode")
            wall = time.perf_counter() - t0
            assert sim.last_loop == path, (path, sim.last_loop)  # the C path runs the C lockstep
            steps = sum(len(e.reward) for run in res for e in run)
            out[path] = steps / wall
            out[f"{path}_returns"] = [e.total_reward for run in res for e in run]
        in_plant = [0.0]

        def timed_step(*a, **kw):  # the time inside the plant's C call alone
            t = time.perf_counter()
            plant_step(*a, **kw)
            in_plant[0] += time.perf_counter() - t

        # a batch of one replays through the single-run master, which steps its one Plant
        owner = sim.plant if R > 1 else sim.plant.plants[0]
        plant_step = owner.step
        owner.step = timed_step
        t0 = time.perf_counter()
        rep = sim.run(_Replay(res, ctl), keys, learn=True, keep="episode")
        wall = time.perf_counter() - t0
        del owner.step  # the class's method again
        steps = sum(len(e.reward) for run in rep for e in run)
        out["replay"], out["plant"] = steps / wall, steps / in_plant[0]
        out["replay_returns"] = [e.total_reward for run in rep for e in run]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=6, help="episodes per run (default 6)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--batch", type=int, default=32, help="the batch's runs R (default 32)")
    args = parser.parse_args()
    print(f"{'loop':34s} {'R':>3s} {'python':>9s} {'c':>9s} {'replay':>9s} {'plant':>9s} {'c/python':>9s} "
          f"{'c/replay':>9s} {'c/plant':>9s}")
    for label, (task_name, algo) in LOOPS.items():
        for R in (args.batch, 1):
            reps = [measure(task_name, algo, R, args.episodes if R > 1 else 2 * args.episodes)
                    for _ in range(args.repeat)]
            for rep in reps:
                if not rep["python_returns"] == rep["c_returns"] == rep["replay_returns"]:
                    sys.exit(f"{label}, R = {R}: the paths' returns differ")
            med = {k: statistics.median(r[k] for r in reps) for k in ("python", "c", "replay", "plant")}
            span = {k: (min(r[k] for r in reps), max(r[k] for r in reps)) for k in med}
            print(f"{label:34s} {R:3d} {med['python']:9.0f} {med['c']:9.0f} {med['replay']:9.0f} {med['plant']:9.0f} "
                  f"{med['c'] / med['python']:9.2f} {med['c'] / med['replay']:9.2f} {med['c'] / med['plant']:9.2f}   "
                  f"(c {span['c'][0]:.0f}-{span['c'][1]:.0f}, replay {span['replay'][0]:.0f}-{span['replay'][1]:.0f})",
                  flush=True)


if __name__ == "__main__":
    main()
