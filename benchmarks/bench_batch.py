"""Many runs in lockstep: the batched plant and learning loops against one run, measured side by side.

Usage::

    python benchmarks/bench_batch.py [--batch 32] [--repeat 3] [--experiments]

(a) The plant alone: the surface FMU on valve patterns recorded from a SOaN learner, the
    start state restored every 50 periods, detectors read every period (the scenario of
    ``bench_all.py``): the C FMI harness (one instance, FMI 2.0 calls from C), one
    ``co_sim.Plant``, and ``co_sim.core.batch.BatchPlant`` with R instances (one crossing into C
    per period for all of them).  Time per plant step.
(b) The learning loops: FMU + 96 SOaN agents with options (conveying-local) and FMU + 96
    Q(lambda) agents with the bias (conveying): the single-run master
    (``Simulation.run``), a batch of one, and a batch of R runs on one core; steps of all
    runs per second of wall time.  Each run plays the same number of episodes; the runs of a
    batch end at different periods, and the batch's figure includes its tail, when fewer
    and fewer runs are left.
(c) With ``--experiments``: wall time of ``airjet table1`` (the paper's settings, 3
    algorithms x 5 runs x 400 episodes) and ``airjet reproduce`` on all cores.
(d) With ``--baseline REV``: the single-run loops of (b) of the code at git revision REV
    (checked out and built in a temporary worktree, its ``benchmarks/bench_loop.py``),
    interleaved with this tree's, each repetition in a fresh process.  The two trees draw
    their episodes differently (REV may predate the counter-based draws), so they run
    different episodes of the same task; many episodes make the comparison fair.

Medians over ``--repeat`` interleaved repetitions, with min .. max.  Prints a Markdown
table (``--out FILE`` writes it).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_fmu import EPISODE, START, build_harness, run_c

from airjet_ctrl.randomness import CounterStream, episode_key
from co_sim import (
    BatchPlant,
    BatchSimulation,
    Plant,
    Simulation,
    TrainConfig,
    get_task,
    make_learning_controller,
    make_local_controller,
)

ROOT = Path(__file__).resolve().parent.parent


def learner_patterns(n: int = 2000) -> np.ndarray:
    """Valve patterns of a SOaN learner at work (conveying-local, learning on)."""
    with Simulation(get_task("conveying-local")) as sim:
        ctl = make_local_controller("soan", sim.layout)
        out, k = [], 0
        while sum(len(p) for p in out) < n:
            out.append(sim.run(ctl, rng=CounterStream(episode_key(3, k)), learn=True).valves)
            k += 1
    return np.concatenate(out)[:n]


def plant_single(pats: np.ndarray, steps: int) -> float:
    """Seconds per step of one co_sim.Plant (step + detectors)."""
    with Plant("surface") as plant:
        plant.reset(x0=START[0], y0=START[1])
        saved = plant.save_state()
        t0 = time.perf_counter()
        for k in range(steps):
            if k and k % EPISODE == 0:
                plant.restore_state(saved)
            plant.step(pats[k % len(pats)])
            plant.sensors  # noqa: B018
        return (time.perf_counter() - t0) / steps


def plant_batch(pats: np.ndarray, steps: int, R: int) -> float:
    """Seconds per plant step of a BatchPlant of R instances (all step every period, detectors read)."""
    n = len(pats)
    with BatchPlant("surface", R) as batch:
        saved = []
        for r in range(R):
            batch.reset(r, x0=START[0], y0=START[1])
            saved.append(batch.save_state(r))
        offsets = (np.arange(R) * 37) % n
        periods = max(1, steps // R)
        valves = np.empty((R, pats.shape[1]), dtype=np.int8)
        t0 = time.perf_counter()
        for k in range(periods):
            if k and k % EPISODE == 0:
                for r in range(R):
                    batch.restore_state(r, saved[r])
            np.take(pats, (offsets + k) % n, axis=0, out=valves)
            batch.step(valves, sensors=True)
        return (time.perf_counter() - t0) / (periods * R)


def _controller(kind: str, sim, R: int):
    if kind == "soan":
        return make_local_controller("soan", sim.layout, n_runs=R)
    return make_learning_controller(TrainConfig.paper("conveying", trials=1), sim, n_runs=R)


def _task(kind: str):
    return get_task("conveying-local" if kind == "soan" else "conveying")


def loop_single(kind: str, episodes: int, *, with_steps: bool = False):
    """Steps per second of the single-run master (Simulation.run, one episode after the other), on the episodes
    of run 0 of :func:`loop_batch` (so a batch of one plays the same episodes)."""
    with Simulation(_task(kind)) as sim:
        ctl = _controller(kind, sim, 1)
        steps, t0 = 0, time.perf_counter()
        for k in range(episodes):
            steps += len(sim.run(ctl, rng=CounterStream(episode_key(1, 0, k)), learn=True).reward)
        rate = steps / (time.perf_counter() - t0)
        return (rate, steps) if with_steps else rate


def loop_batch(kind: str, episodes: int, R: int) -> float:
    """Steps per second (all runs) of a BatchSimulation of R runs of ``episodes`` episodes each."""
    with BatchSimulation(_task(kind), R) as bsim:
        ctl = _controller(kind, bsim, R)
        keys = [[episode_key(1, r, k) for k in range(episodes)] for r in range(R)]
        t0 = time.perf_counter()
        res = bsim.run(ctl, keys, learn=True)
        return sum(e.steps for run in res for e in run) / (time.perf_counter() - t0)


#: both trees' single-run loops, with the time inside Plant.step summed apart: steps/s, and the master's and
#: controller's own microseconds per period (the plant excluded: the two trees draw different episodes, and an
#: episode's plant cost depends on how many jets it opens, 6 to 70 us per period)
_TIMED = """
import sys, time
sys.path[:0] = [sys.argv[3], sys.argv[3] + "/benchmarks"]
import co_sim.core.plant
inside = [0.0]
step = co_sim.core.plant.Plant.step
def timed(self, *a, **k):
    t0 = time.perf_counter()
    step(self, *a, **k)
    inside[0] += time.perf_counter() - t0
co_sim.core.plant.Plant.step = timed
t0 = time.perf_counter()
"""
_OLD_LOOP = _TIMED + """
from bench_loop import loop_rate
rate, steps = loop_rate(sys.argv[1], int(sys.argv[2]))
print(rate, (steps / rate - inside[0]) / steps * 1e6)
"""
_NEW_LOOP = _TIMED + """
from bench_batch import loop_single
rate, steps = loop_single(sys.argv[1], int(sys.argv[2]), with_steps=True)
print(rate, (steps / rate - inside[0]) / steps * 1e6)
"""


class Baseline:
    """Revision ``rev`` checked out and built in a temporary worktree, for side-by-side measurements."""

    def __init__(self, rev: str) -> None:
        self.rev = rev
        self._tmp = tempfile.TemporaryDirectory()
        self.tree = Path(self._tmp.name) / "baseline"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(self.tree), rev], check=True,
                       capture_output=True)
        subprocess.run([sys.executable, str(self.tree / "fmu_build" / "build.py"), "--out", str(self.tree / "build")],
                       cwd=self.tree, check=True, capture_output=True)

    def close(self) -> None:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(self.tree)], capture_output=True)
        self._tmp.cleanup()


def _env(build: Path) -> dict:
    import os

    return {**os.environ, "AIRJET_FMU_DIR": str(build)}


def loops_against(base: Baseline, kind: str, episodes: int, repeat: int) -> tuple[list, list]:
    """Single-run (steps/s, us per period outside the plant) of the baseline and of this tree, interleaved, each
    in a fresh process."""
    old, new = [], []
    for _ in range(repeat):
        for code, where, out in ((_OLD_LOOP, base.tree, old), (_NEW_LOOP, ROOT, new)):
            r = subprocess.run([sys.executable, "-c", code, kind, str(episodes), str(where)], env=_env(where / "build"),
                               check=True, capture_output=True, text=True)
            rate, outside = r.stdout.split()[-2:]
            out.append((float(rate), float(outside)))
    return old, new


def time_command(tree: Path, args: list[str]) -> float:
    """Wall time of ``python -m co_sim.cli ARGS --out TMP --force`` run in ``tree`` (its own FMUs)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "co_sim.cli", *args, "--out", tmp, "--force"], cwd=tree,
                       env=_env(tree / "build"), check=True, capture_output=True)
        return time.perf_counter() - t0


def spread(values):
    return statistics.median(values), min(values), max(values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=32, help="batch size R (default 32)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--steps", type=int, default=20000, help="plant steps of (a) per repetition")
    parser.add_argument("--episodes", type=int, default=30, help="episodes per run of (b)")
    parser.add_argument("--experiments", action="store_true", help="also time table1 and reproduce")
    parser.add_argument("--baseline", default=None, help="a git revision to compare the single-run loops with")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    R = args.batch
    pats = learner_patterns()
    rows: dict[str, tuple] = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        exe = build_harness(work)
        t_c, t_p, t_b = [], [], []
        with Plant("surface") as plant:
            for _ in range(args.repeat):
                t_c.append(run_c(exe, plant, work, pats.astype(np.int32), args.steps)[0])
                t_p.append(plant_single(pats, args.steps))
                t_b.append(plant_batch(pats, args.steps, R))
    rows["(a) plant: C FMI harness, one instance (us/step)"] = spread([t * 1e6 for t in t_c])
    rows["(a) plant: co_sim.Plant, one instance (us/step)"] = spread([t * 1e6 for t in t_p])
    rows[f"(a) plant: BatchPlant, R = {R} (us/plant step)"] = spread([t * 1e6 for t in t_b])
    ratios = {"(a) BatchPlant / C harness, time per step": statistics.median(b / c for b, c in zip(t_b, t_c)),
              "(a) co_sim.Plant / C harness, time per step": statistics.median(p / c for p, c in zip(t_p, t_c))}
    for kind, label in (("soan", "FMU + 96 SOaN agents, options (conveying-local)"),
                        ("qlambda", "FMU + 96 Q(lambda) agents, bias (conveying)")):
        single, one, many = [], [], []
        for _ in range(args.repeat):
            single.append(loop_single(kind, args.episodes))
            one.append(loop_batch(kind, args.episodes, 1))
            many.append(loop_batch(kind, args.episodes, R))
        rows[f"(b) {label}: Simulation.run (steps/s)"] = spread(single)
        rows[f"(b) {label}: batch of 1 (steps/s)"] = spread(one)
        rows[f"(b) {label}: batch of {R} (steps/s)"] = spread(many)
        ratios[f"(b) {label}: batch of {R} / Simulation.run"] = statistics.median(m / s for m, s in zip(many, single))
    experiments = {}
    base = Baseline(args.baseline) if args.baseline else None
    try:
        if base is not None:
            for kind, label in (("soan", "SOaN + options"), ("qlambda", "Q(lambda) + bias")):
                old, new = loops_against(base, kind, max(args.episodes, 60), args.repeat)
                rows[f"(d) single run, {label}: {args.baseline} (steps/s)"] = spread([r for r, _ in old])
                rows[f"(d) single run, {label}: this tree (steps/s)"] = spread([r for r, _ in new])
                rows[f"(d) single run, {label}: {args.baseline}, us per period outside the plant"] = spread(
                    [u for _, u in old])
                rows[f"(d) single run, {label}: this tree, us per period outside the plant"] = spread(
                    [u for _, u in new])
                ratios[f"(d) single run, {label}: time outside the plant, this tree / {args.baseline}"] = \
                    statistics.median(n[1] / o[1] for n, o in zip(new, old))
        if args.experiments:
            for name, cmd in (("airjet table1 (3 x 5 runs x 400 episodes)", ["table1", "--no-progress"]),
                              ("airjet reproduce", ["reproduce"])):
                if base is not None:
                    experiments[f"{name}, {args.baseline}"] = time_command(base.tree, cmd)
                experiments[f"{name}, this tree"] = time_command(ROOT, cmd)
    finally:
        if base is not None:
            base.close()
    lines = [f"Command: `python benchmarks/bench_batch.py --batch {R} --repeat {args.repeat}"
             f"{' --experiments' if args.experiments else ''}"
             f"{f' --baseline {args.baseline}' if args.baseline else ''}`",
             "",
             f"Machine: {platform.machine()}, Python {platform.python_version()}; one core per loop; median of "
             f"{args.repeat} interleaved repetitions (min .. max).", "",
             "| measure | median | min .. max |", "|---|---|---|"]
    lines += [f"| {k} | {m:,.2f} | {lo:,.2f} .. {hi:,.2f} |" if m < 100
              else f"| {k} | {m:,.0f} | {lo:,.0f} .. {hi:,.0f} |" for k, (m, lo, hi) in rows.items()]
    lines += ["", "| ratio | value |", "|---|---|"] + [f"| {k} | {v:.2f} |" for k, v in ratios.items()]
    if experiments:
        lines += ["", "| experiment (all cores) | wall time (s) |", "|---|---|"]
        lines += [f"| {k} | {v:.1f} |" for k, v in experiments.items()]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
