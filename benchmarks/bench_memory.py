"""What a batch of learning runs holds in memory, against its tables.

Usage::

    python benchmarks/bench_memory.py [--runs 32] [--task conveying] [--episodes 1]

In a fresh process it measures the resident set (``ru_maxrss``, the peak) before anything of
the batch exists, after the batch and its controller are made, and after its episodes ran,
and prints each against the bytes of the learners' arrays (tables, traces, bookkeeping).  The
issue's target: the batch holds no more than its tables plus 10 %.
"""

from __future__ import annotations

import argparse
import resource


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=32)
    parser.add_argument("--task", default="conveying", choices=("conveying", "stabilization"))
    parser.add_argument("--episodes", type=int, default=1)
    args = parser.parse_args()
    from airjet_ctrl.randomness import episode_key
    from co_sim import BatchSimulation, TrainConfig, get_task, make_learning_controller
    try:
        from co_sim.core.learner_path import library

        library()  # the C library loaded, as the batch will
    except ImportError:  # a tree before the C learner step (benchmarks side by side)
        pass
    task = get_task(args.task)
    with BatchSimulation(task, 1):  # fmpy's modules and the FMU's library loaded once
        pass
    base = peak_mb()
    with BatchSimulation(task, args.runs) as sim:
        ctl = make_learning_controller(TrainConfig.paper(args.task), sim, n_runs=args.runs)
        L = ctl.learners
        tables = sum(v.nbytes for v in vars(L).values() if hasattr(v, "nbytes")) / 2**20
        made = peak_mb()
        sim.run(ctl, [[episode_key(1, r, e) for e in range(args.episodes)] for r in range(args.runs)], learn=True)
        ran = peak_mb()
    print(f"{args.task}, {args.runs} runs ({getattr(ctl, 'path', 'python')} path): learners' arrays {tables:.0f} MB")
    print(f"  peak resident set: {base:.0f} MB with the modules loaded, {made:.0f} MB once made, {ran:.0f} MB after "
          f"{args.episodes} episode(s) a run")
    print(f"  the batch's own memory (peak minus the modules): {ran - base:.0f} MB = {(ran - base) / tables:.3f} x "
          "its learners' arrays")


if __name__ == "__main__":
    main()
