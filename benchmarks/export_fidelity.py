"""What exporting costs a learned policy: freezing its ties, and the one-period delay of an FMI master.

Usage::

    python benchmarks/export_fidelity.py POLICY_DIR [--episodes 100] [--seed 2]

POLICY_DIR is ``airjet table1``'s ``policies/`` folder.  Each policy (one per algorithm and
run) is evaluated greedily on the conveying-local task over the same ``--episodes`` episode
starts, three ways:

* ``python greedy``: the learner itself, greedy, ties broken at random (as table 1's
  evaluation and figure 15 see it);
* ``frozen``: the exported policy (``airjet_ctrl.frozen``: ties fixed once), in AirJet's master;
* ``frozen, FMI timing``: the same under the timing of a Jacobi FMI master
  (``co_sim.interop.export.SampledController``: the command of the sample at t_(k-1), closed valves
  over the first two periods): what the SSP loop in libcosim or fmpy does.

Prints per algorithm the success percentage over the runs (median, min-max) of each way.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from airjet_ctrl.frozen import freeze
from airjet_ctrl.local import OptionsController
from airjet_ctrl.randomness import CounterStream, episode_key
from co_sim import (
    SampledController,
    Simulation,
    get_task,
)


def success_rate(sim, controller, episodes: int, seed: int) -> float:
    wins = sum(bool(sim.run(controller, rng=CounterStream(episode_key(seed, 0, k))).success) for k in range(episodes))
    return 100.0 * wins / episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policies", type=Path)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=2)
    args = parser.parse_args()
    ways = ("python greedy", "frozen", "frozen, FMI timing")
    table: dict[str, dict[str, list[float]]] = {}
    with Simulation(get_task("conveying-local")) as sim:
        for path in sorted(args.policies.glob("*_run*.npz")):
            algo = path.stem.split("_run")[0]
            learned = OptionsController.load(path, sim.layout, learning=False)
            frozen = freeze(learned)
            rates = [success_rate(sim, c, args.episodes, args.seed)
                     for c in (learned, frozen, SampledController(frozen))]
            for way, rate in zip(ways, rates):
                table.setdefault(algo, {}).setdefault(way, []).append(rate)
            print(f"{path.name}: " + ", ".join(f"{w} {r:.0f} %" for w, r in zip(ways, rates)), flush=True)
    print(f"\n| algorithm (runs) | {' | '.join(ways)} |\n|---|" + "---|" * len(ways))
    for algo, per_way in table.items():
        cells = [f"{statistics.median(v):.0f} % ({min(v):.0f}-{max(v):.0f})" for v in per_way.values()]
        print(f"| {algo} ({len(per_way[ways[0]])}) | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
