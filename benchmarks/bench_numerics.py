"""What the plant's numerics cost the commands: this tree against other revisions, side by side in one run.

Usage::

    python benchmarks/bench_numerics.py [--baseline 708f95d] [--baseline 8953847] [--repeat 3]
                                        [--commands table1 compare]

Each baseline revision is checked out and built in a temporary worktree (its own FMUs).  The
commands (``airjet table1 --no-progress``; ``airjet compare --quick``) run in each tree in turn,
interleaved, each in a fresh process: median wall time over ``--repeat`` and the ratio of each
baseline to this tree (> 1: this tree is faster).  This tree also runs them under
``--choice numerics=paper-ode45`` (the numerics of the revisions before issue 39), so the table
separates what the numerics cost from what the rest of the tree changed.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_batch import Baseline, time_command  # noqa: E402

COMMANDS = {"table1": ["table1", "--no-progress"], "compare": ["compare", "--quick"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", action="append", default=None, help="a git revision (repeatable)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--commands", nargs="+", default=list(COMMANDS), choices=list(COMMANDS))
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
    finally:
        for b in bases:
            b.close()


if __name__ == "__main__":
    main()
