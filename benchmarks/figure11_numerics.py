"""Figure 11 under each numerics and damping reading: pass counts over training x evaluation seeds.

Usage::

    python benchmarks/figure11_numerics.py [--seeds 5] [--evaluations 5] [--readings R ...] [--numerics N ...]
                                           [--out DIR]

For each reading and numerics: Q-learning with the paper's settings (300 trials) on training seeds
1..``--seeds`` (one lockstep batch), then each greedy policy on ``--evaluations`` evaluation seeds
(101, 102, ...: the start's failure seed and the controller's randomness) from y0 = 6 mm with
figure 11's pushes at 0, 2 and 4 s (the reading's ``kick_mm_s``), 6 s.  Per row: evaluations
that held the part (it never left the strip), that settled within +/- 0.5 mm of y_g (over the
last second), that met the paper's band (range over the last second <= 0.15 mm), the median range
over the last second (mm) and the training wall time.  ``--out`` keeps the per-evaluation CSV
and, per row, the greedy actions of the agents over the (y, dy) tiles (``greedy_<row>.npz``).
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from airjet_ctrl.frozen import greedy_actions  # noqa: E402
from co_sim.core.master import Simulation  # noqa: E402
from co_sim.studies.experiments import evaluate_stabilization  # noqa: E402
from co_sim.studies.readings import NUMERICS, resolve  # noqa: E402
from co_sim.studies.training import TrainConfig, train_batch  # noqa: E402


def row(reading_name: str, numerics: str, seeds: int, evaluations: int, out: Path | None) -> dict:
    reading = resolve(reading_name, None, [f"numerics={numerics}"])
    task = reading.task("stabilization")
    cfgs = [TrainConfig.paper("stabilization", seed=s) for s in range(1, seeds + 1)]
    with tempfile.TemporaryDirectory(prefix="airjet-fig11-") as tmp:
        outs = [Path(tmp) / f"s{s}" for s in range(1, seeds + 1)]
        t0 = time.perf_counter()
        results = train_batch(task, cfgs, outs, progress=False, reading=reading)
        wall = time.perf_counter() - t0
    evals = []
    with Simulation(task, reading.parameters_in_force, command_delay=reading.command_delay) as sim:
        for cfg, result in zip(cfgs, results):
            for e in range(101, 101 + evaluations):
                ep, m = evaluate_stabilization(sim, result.controller, e, kick=reading.choice("kick_mm_s"))
                y = ep.state[:, 1]
                last = y[ep.t >= ep.t[-1] - 1.0]
                evals.append({"reading": reading_name, "numerics": numerics, "train_seed": cfg.seed,
                              "evaluation_seed": e, "held": not m["left_area"],
                              "settled_0_5mm": (not m["left_area"]) and float(np.abs(last - task.y_g).max()) <= 0.5,
                              "range_mm": m["oscillation_range"], "steady_error_mm": m["steady_error"]})
    if out is not None:
        label = f"{reading_name}_{numerics}"
        np.savez(out / f"greedy_{label}.npz", **{f"seed{c.seed}": greedy_actions(r.controller.learners)
                                                for c, r in zip(cfgs, results)},
                 **{f"return_seed{c.seed}": np.array(r.history["return"]) for c, r in zip(cfgs, results)})
    n = len(evals)
    ranges = [r["range_mm"] for r in evals if r["held"]]
    return {"reading": reading_name, "numerics": numerics, "n": n,
            "held": sum(r["held"] for r in evals), "settled": sum(r["settled_0_5mm"] for r in evals),
            "band": sum(r["held"] and r["range_mm"] <= 0.15 for r in evals),
            "median_range": statistics.median(ranges) if ranges else float("nan"),
            "train_wall_s": wall, "evals": evals}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--evaluations", type=int, default=5)
    p.add_argument("--readings", nargs="+", default=["weak-damping", "strong-damping-2mm-v20"])
    p.add_argument("--numerics", nargs="+", default=list(NUMERICS), choices=NUMERICS)
    p.add_argument("--out", type=Path)
    args = p.parse_args()
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
    print("| reading | numerics | held the part | settled within +/- 0.5 mm | range <= 0.15 mm "
          "| median range (mm) | training wall time (s) |")
    print("|---|---|---|---|---|---|---|", flush=True)
    rows = []
    for reading in args.readings:
        for numerics in args.numerics:
            r = row(reading, numerics, args.seeds, args.evaluations, args.out)
            rows.append(r)
            print(f"| {reading} | {numerics} | {r['held']}/{r['n']} | {r['settled']}/{r['n']} | {r['band']}/{r['n']} "
                  f"| {r['median_range']:.3g} | {r['train_wall_s']:.0f} |", flush=True)
    if args.out:
        with open(args.out / "figure11_evaluations.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]["evals"][0]))
            w.writeheader()
            for r in rows:
                w.writerows(r["evals"])


if __name__ == "__main__":
    main()
