"""What the plant's numerics cost the commands: this tree against other revisions, side by side in one run.

Usage::

    python benchmarks/bench_numerics.py [--baseline 708f95d] [--baseline 8953847] [--repeat 3]
                                        [--commands table1 compare] [--loops]

Each baseline revision is checked out and built in a temporary worktree (its own FMUs).  The
commands (``airjet table1 --no-progress``; ``airjet compare --quick``) run in each tree in turn,
interleaved, each in a fresh process: median wall time over ``--repeat`` and the ratio of each
baseline to this tree (> 1: this tree is faster).  This tree also runs them under
``--choice numerics=paper-ode45`` (the numerics of the revisions before issue 39), so the table
separates what the numerics cost from what the rest of the tree changed.  ``--loops`` adds
``bench_all.py``'s loops (3) (the surface FMU through fmpy on a SOaN learner's valve patterns) and
(4) (the learning loops, SOaN and Q(lambda), 100 episodes), steps per second, each tree's own code.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

from bench_batch import Baseline, time_command

ROOT = Path(__file__).resolve().parent.parent

COMMANDS = {"table1": ["table1", "--no-progress"], "compare": ["compare", "--quick"]}
#: bench_all.py's loops (3) and (4), each tree's own code and FMUs, in a fresh process; prints steps/s.  NUMERICS:
#: the FMU parameter for this tree ("" for a tree without it)
_LOOPS = """
import sys, numpy as np
sys.path[:0] = [sys.argv[1], sys.argv[1] + "/benchmarks"]
from bench_all import learner_patterns
from bench_fmu import run_fmpy
from co_sim import Plant, Simulation, TrainConfig, get_task, make_learning_controller, make_local_controller
import time
extra = {"numerics": int(sys.argv[2])} if sys.argv[2] else {}
pats = learner_patterns()
with Plant("surface", extra) as plant:
    t = run_fmpy(plant, pats, 4000)[0]
print("(3)", 1 / t)
for kind in ("soan", "qlambda"):
    if kind == "soan":
        sim = Simulation(get_task("conveying-local"), extra)
        ctl = make_local_controller("soan", sim.layout)
    else:
        sim = Simulation(get_task("conveying"), extra)
        ctl = make_learning_controller(TrainConfig.paper("conveying", trials=100), sim)
    steps, t0 = 0, time.perf_counter()
    for k in range(100):
        steps += len(sim.run(ctl, rng=np.random.default_rng([1, k]), learn=True).reward)
    print("(4)" + kind, steps / (time.perf_counter() - t0))
    sim.close()
"""


def loop_rates(tree: Path, numerics: str) -> dict:
    import subprocess

    from bench_batch import _env

    r = subprocess.run([sys.executable, "-c", _LOOPS, str(tree), numerics], env=_env(tree / "build"), cwd=tree,
                       check=True, capture_output=True, text=True)
    return {k: float(v) for k, v in (line.split() for line in r.stdout.splitlines() if line.startswith("("))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", action="append", default=None, help="a git revision (repeatable)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--commands", nargs="+", default=list(COMMANDS), choices=list(COMMANDS))
    parser.add_argument("--loops", action="store_true", help="also bench_all.py's loops (3) and (4), steps/s")
    args = parser.parse_args()
    bases = [Baseline(rev) for rev in (args.baseline or ["708f95d"])]
    try:
        trees = [(f"this tree ({numerics})", ROOT, extra) for numerics, extra in
                 (("switch-located", []), ("paper-ode45", ["--choice", "numerics=paper-ode45"]))]
        trees += [(b.rev, b.tree, []) for b in bases]
        print("| command | tree | median wall time (s) | min .. max | this tree, switch-located, faster by |")
        print("|---|---|---|---|---|")
        for name in args.commands:
            times = {label: [] for label, _, _ in trees}
            for _ in range(args.repeat):
                for label, tree, extra in trees:
                    times[label].append(time_command(tree, [*COMMANDS[name], *extra]))
            ours = statistics.median(times[trees[0][0]])
            for label, _, _ in trees:
                t = times[label]
                print(f"| {name} | {label} | {statistics.median(t):.2f} | {min(t):.2f} .. {max(t):.2f} "
                      f"| {statistics.median(t) / ours:.2f}x |", flush=True)
        if args.loops:
            numerics = {trees[0][0]: "0", trees[1][0]: "1"}
            rates = {label: [] for label, _, _ in trees}
            for _ in range(args.repeat):
                for label, tree, _ in trees:
                    rates[label].append(loop_rates(tree, numerics.get(label, "")))
            print("\n| loop (bench_all.py) | tree | median steps/s | this tree, switch-located, faster by |")
            print("|---|---|---|---|")
            for key in rates[trees[0][0]][0]:
                ours = statistics.median(r[key] for r in rates[trees[0][0]])
                for label, _, _ in trees:
                    v = statistics.median(r[key] for r in rates[label])
                    print(f"| {key} | {label} | {v:,.0f} | {ours / v:.2f}x |", flush=True)
    finally:
        for b in bases:
            b.close()


if __name__ == "__main__":
    main()
