"""The paper's table 1 and figure 15: fully decentralized conveying, Q-learning vs hysteretic vs SOaN.

Each run learns the ``conveying-local`` task from scratch (no bias) for ``episodes``
episodes (each capped at 10 s; the cap counts as a failure); its score is the percentage
of those learning episodes, exploration included, whose part crossed the north border
within the middle +/- 2.5 mm, as in the paper's table.  Episode k of run r of every
algorithm draws from the episode key (seed, r, k), so the algorithms meet the same episode
starts and failure seeds.  The 3 x runs runs are trained in lockstep batches
(:class:`~co_sim.core.batch.BatchSimulation`, one controller per algorithm side by side in a
:class:`~co_sim.core.batch.ControllerGroup`), as many batches as there are worker processes; a
run's result does not depend on its batch.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import numpy as np

from airjet_ctrl.learners import LearnerConfig
from airjet_ctrl.local import OptionsController
from airjet_ctrl.randomness import episode_key
from co_sim.core.batch import BatchSimulation
from co_sim.core.errors import InputError
from co_sim.core.tasks import get_task

from .aggregate import table1_rows
from .readings import Reading, default_reading
from .training import ALGORITHMS, CONFIG, make_local_controller

__all__ = ["ALGORITHMS", "PAPER_TABLE1", "make_local_controller", "render_table1", "check_size", "run_one", "run_batch",
           "run_group", "batches", "table1"]

#: the paper's table 1: mean and standard deviation of the success percentage over five runs
PAPER_TABLE1 = {"q": (63.0, 24.0), "hysteretic": (19.0, 31.0), "soan": (81.0, 6.0)}


def run_batch(algo: str, runs: list[int], episodes: int, seed: int = 1, keep_trajectories: tuple = (),
              reading: Reading | None = None) -> list[dict]:
    """Learning runs of one algorithm in one batch; per run its per-episode successes (and trajectories when asked).

    ``keep_trajectories``: the runs whose episode paths are kept (figure 15).
    """
    return run_group([(algo, r) for r in runs], episodes, seed, [(algo, r) for r in keep_trajectories], reading)


#: the final greedy policies' evaluation: this many episodes, the same starts and failure seeds for every
#: run, algorithm, table seed and reading (keys (EVALUATION_WORD, k): no learning run draws them)
EVALUATION_EPISODES, EVALUATION_WORD = 100, 0xE7A1
#: episodes per block of the diagnostics (:func:`block_diagnostics`)
DIAGNOSTIC_BLOCK = 100


def evaluation_keys(n: int = EVALUATION_EPISODES) -> list[int]:
    """The keys of the fixed evaluation starts."""
    return [episode_key(EVALUATION_WORD, k) for k in range(n)]


def block_diagnostics(member: OptionsController, run: int, successes: list[bool]) -> dict:
    """What the learners of run ``run`` of ``member`` look like at the end of a block of episodes.

    ``success_pct`` of the block's episodes, ``decisions_per_period`` (agents deciding per
    period, mean), ``self_transition_share`` (updates whose observation did not change) and,
    for learners with swung values, ``e_differs_share`` (decisions where the first action of
    largest E is not the first of largest Q), the frequency F over the visited pairs (``F_mean``, ``F_p10``, ``F_p50``,
    ``F_p90``, ``F_below_half``) and the optimism gap Qmax - Q there (``gap_mean``, ``gap_p50``).
    """
    c = member.take_counts(run)
    out = {"success_pct": 100.0 * float(np.mean(successes)) if successes else None,
           "decisions_per_period": c["decisions"] / c["periods"] if c["periods"] else None,
           "self_transition_share": c["self_transitions"] / c["updates"] if c["updates"] else None}
    L = member.learners
    if hasattr(L, "F"):
        rows = slice(run * L.n_agents, (run + 1) * L.n_agents)
        seen = L.visited[rows]
        f, gap = L.F[rows][seen], (L.Qmax[rows] - L.Q[rows])[seen]
        out["e_differs_share"] = c["e_differs_from_q"] / c["decisions"] if c["decisions"] else None
        if len(f):
            p10, p50, p90 = (float(v) for v in np.percentile(f, [10, 50, 90]))
            out |= {"visited_pairs": int(len(f)), "F_mean": float(f.mean()), "F_p10": p10, "F_p50": p50,
                    "F_p90": p90, "F_below_half": float(np.mean(f < 0.5)), "gap_mean": float(gap.mean()),
                    "gap_p50": float(np.median(gap))}
    return out


def run_group(work: list[tuple[str, int]], episodes: int, seed: int = 1, keep_trajectories=(),
              reading: Reading | None = None, hyper: dict | None = None,
              evaluate: int = 0, diagnostics: bool = False) -> list[dict]:
    """Learning runs of any algorithms, (algo, run) pairs, in one batch (one controller per algorithm side by
    side); per run its per-episode successes (and trajectories for the pairs in ``keep_trajectories``).
    ``reading``: the reading in force (:class:`~co_sim.studies.readings.Reading`; the default one when None):
    its FMU parameters and its open choices (SOaN's parts, the decision rule, the command delay);
    ``hyper``: hyper-parameters on top of the paper's
    (``alpha``, ``gamma``, ``epsilon`` of every learner, ``beta`` of hysteretic Q-learning).

    ``evaluate``: also each run's final greedy policy on this many of the fixed starts
    (:func:`evaluation_keys`; :data:`EVALUATION_EPISODES` for the paper's table): ``greedy_success``
    per episode; the policy is taken before, so the evaluation does not touch it; ``diagnostics``:
    :func:`block_diagnostics` every :data:`DIAGNOSTIC_BLOCK` episodes (``diagnostics``, a list of blocks)."""
    from co_sim.core.batch import ControllerGroup

    reading = reading or default_reading()
    hyper = dict(hyper or {})
    beta = hyper.pop("beta", None)
    config = LearnerConfig(**{**CONFIG.to_dict(), **hyper}) if hyper else CONFIG

    task = get_task("conveying-local")
    t0 = time.perf_counter()
    keep = {tuple(k) for k in keep_trajectories}
    order = sorted(work, key=lambda ar: list(ALGORITHMS).index(ar[0]))  # each algorithm's runs side by side
    with BatchSimulation(task, len(order), reading.parameters_in_force, command_delay=reading.command_delay) as sim:
        algos = list(dict.fromkeys(a for a, _ in order))
        ctl = ControllerGroup([make_local_controller(a, sim.layout, config, n_runs=sum(x == a for x, _ in order),
                                                     choices=reading.choices,
                                                     beta=beta if a == "hysteretic" else None,
                                                     diagnostics=diagnostics)
                               for a in algos])
        # slot -> (its algorithm's controller, the run's index there)
        where = [(ctl.controllers[algos.index(a)], sum(1 for x, _ in order[:slot] if x == a))
                 for slot, (a, _) in enumerate(order)]
        paths: list[list] = [[] for _ in order]
        blocks: list[list] = [[] for _ in order]
        block_success: list[list] = [[] for _ in order]

        def on_episode(slot: int, k: int, ep) -> None:
            if order[slot] in keep:
                paths[slot].append(ep.state[:, :2].astype(np.float32))
            if diagnostics:
                block_success[slot].append(bool(ep.success))
                if (k + 1) % DIAGNOSTIC_BLOCK == 0 or k + 1 == episodes:
                    blocks[slot].append({"episodes": k + 1, **block_diagnostics(*where[slot], block_success[slot])})
                    block_success[slot] = []

        keys = [[episode_key(seed, run, k) for k in range(episodes)] for _, run in order]
        results = sim.run(ctl, keys, learn=True, keep="episode" if keep else "summary",
                          on_episode=on_episode if keep or diagnostics else None)
        policies = [member.policy(within) for member, within in where]
        greedy = [None] * len(order)
        if evaluate:
            for c in ctl.controllers:
                c.learning = False
            done = sim.run(ctl, [evaluation_keys(int(evaluate))] * len(order))
            greedy = [[bool(e.success) for e in eps] for eps in done]
    wall = time.perf_counter() - t0
    out = []
    for slot, (algo, run) in enumerate(order):
        eps = results[slot]
        out.append({"algo": algo, "run": run, "success": [bool(e.success) for e in eps],
                    "steps": int(sum(len(e.reward) if hasattr(e, "reward") else e.steps for e in eps)),
                    "wall": wall, "paths": paths[slot], "policy": policies[slot],
                    **({"greedy_success": greedy[slot]} if evaluate else {}),
                    **({"diagnostics": blocks[slot]} if diagnostics else {})})
    return out


def run_one(algo: str, run: int, episodes: int, seed: int = 1, keep_trajectories: bool = False,
            reading: Reading | None = None) -> dict:
    """One learning run (a batch of one); returns per-episode successes (and trajectories when asked)."""
    return run_batch(algo, [run], episodes, seed, (run,) if keep_trajectories else (), reading)[0]


def batches(runs: int, jobs: int, batch: int | None = None) -> list[list[tuple[str, int]]]:
    """The work of table 1: the 3 x ``runs`` (algorithm, run) pairs in ``jobs`` batches of nearly equal size (or
    in batches of at most ``batch`` runs), dealt round-robin so that every batch holds a like mix of the
    algorithms (their runs cost differently: one batch of Q-learning runs and one of SOaN runs would leave
    a core idle for a third of the time; an idle slot of a batch costs next to nothing in the C lockstep)."""
    pairs = [(algo, r) for algo in ALGORITHMS for r in range(runs)]
    parts = min(jobs, len(pairs)) if batch is None else -(-len(pairs) // batch)
    return [part for part in (pairs[i::parts] for i in range(parts)) if part]


def percent_text(v) -> str:
    return "-" if v is None else f"{v:.1f} %"


def render_table1(rows: list[dict], *, runs: int, episodes: int, seed: int, wall: float, jobs: int,
                  evaluation: int = EVALUATION_EPISODES) -> str:
    """``table1.md`` from :func:`co_sim.studies.aggregate.table1_rows`' rows (a std of None, one run, shows as
    ``-``)."""
    lines = [f"# Table 1: fully decentralized conveying ({runs} runs x {episodes} episodes, seed {seed})", "",
             "| algorithm | ours: mean | ours: std | paper: mean | paper: std | ours - paper (mean) | runs (%) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['algorithm']} | {percent_text(r['mean'])} | {percent_text(r['std'])} | "
                     f"{r['paper_mean']:.0f} % | {r['paper_std']:.0f} % | {r['difference']:+.1f} | "
                     + ", ".join(f"{p:.1f}" for p in r["runs"]) + " |")
    lines += ["", "Percentage of the learning episodes (exploration included) whose part crossed the north "
              "border within the middle +/- 2.5 mm; standard deviation over the runs (n - 1)."]
    if any("greedy_median" in r for r in rows):
        lines += ["", f"## After learning ({evaluation} fixed evaluation starts, the same for every run)", "",
                  "| algorithm | final greedy policy: median (%) | runs (%) | last 100 learning episodes: median (%) "
                  "| runs (%) |", "|---|---|---|---|---|"]
    for r in rows:
        if "greedy_median" in r:
            lines.append(f"| {r['algorithm']} | {r['greedy_median']:.1f} | "
                         + ", ".join(f"{p:.0f}" for p in r["greedy_runs"]) + f" | {r['last_median']:.1f} | "
                         + ", ".join(f"{p:.0f}" for p in r["last_runs"]) + " |")
    lines += ["", f"Wall time {wall:.1f} s on {jobs} process(es)."]
    return "\n".join(lines) + "\n"


#: the most runs per algorithm and episodes per run: the paper has 5 x 400; a run of 400
#: episodes takes tens of seconds, so 1000 runs are days of computing.  Every episode's
#: success is kept in memory and in table1.csv (one line each), hence the bound on their
#: product, 3 x runs x episodes <= 10^7 (about 200 MB of CSV).
MAX_RUNS, MAX_EPISODES, MAX_EPISODES_IN_ALL = 1000, 100_000, 10_000_000


def check_size(runs: int, episodes: int) -> None:
    """Refuse absurd sizes before anything starts (the bound is in the message)."""
    if not (isinstance(runs, int) and isinstance(episodes, int)) or runs < 1 or episodes < 1:
        raise InputError("--runs and --episodes: expected positive numbers")
    if runs > MAX_RUNS:
        raise InputError(f"--runs {runs}: at most {MAX_RUNS} runs per algorithm (the paper has 5)")
    if episodes > MAX_EPISODES:
        raise InputError(f"--episodes {episodes}: at most {MAX_EPISODES} episodes per run (the paper has 400)")
    if len(ALGORITHMS) * runs * episodes > MAX_EPISODES_IN_ALL:
        raise InputError(f"--runs {runs} x --episodes {episodes}: {len(ALGORITHMS) * runs * episodes} episodes in "
                         f"all; at most {MAX_EPISODES_IN_ALL} (each is a line of table1.csv)")


def table1(out: Path, runs: int = 5, episodes: int = 400, jobs: int | None = None, seed: int = 1,
           progress: bool = True, batch: int | None = None, reading: Reading | None = None,
           evaluation: int = EVALUATION_EPISODES) -> dict:
    """Run every algorithm ``runs`` times in parallel processes; write the table and figure 15.

    ``reading``: the reading in force (the default one when None), recorded; ``evaluation``: the fixed
    starts on which each run's final greedy policy is evaluated (0: none).

    The files appear together when every run has finished (:class:`~co_sim.runs.lifecycle.OutputFolder`);
    on SIGINT / SIGTERM the workers are killed and ``out`` keeps its earlier files.
    """
    from co_sim.runs.lifecycle import Interrupted, OutputFolder, WorkerPool, graceful_stop, worker_count

    check_size(runs, episodes)
    reading = reading or default_reading()
    with graceful_stop(), OutputFolder(out, "table1") as folder:
        jobs = worker_count(jobs, 3 * runs)
        work = batches(runs, jobs, batch)
        t0 = time.perf_counter()
        results = []
        bar = None
        try:
            with WorkerPool(min(jobs, len(work))) as pool:
                from co_sim.core.learner_path import default_path, progress_note
                from co_sim.runs.progress import progress_bar

                bar = progress_bar(3 * runs, "table 1 runs" + progress_note(default_path()), "run", enabled=progress)
                tasks = ((tuple(group), run_group, (group, episodes, seed, [("soan", 0)], reading, None, evaluation))
                         for group in work)
                for _, f in pool.run(tasks):
                    done = f.result()
                    results.extend(done)
                    if bar is not None:
                        bar.update(len(done))
        except Interrupted as exc:
            exc.detail = (f"{len(results)} of {3 * runs} runs had finished; nothing written (table 1 needs every "
                          f"run), the earlier files in {out} are unchanged; run the same command again")
            raise
        finally:
            if bar is not None:
                bar.close()
        summary = _write_table1(folder.stage, results, runs, episodes, seed, jobs, time.perf_counter() - t0,
                                reading.record(), evaluation)
        folder.commit()
    return summary


def _write_table1(out: Path, results: list, runs: int, episodes: int, seed: int, jobs: int, wall: float,
                  reading: dict | None = None, evaluation: int = EVALUATION_EPISODES) -> dict:
    from co_sim.runs.outputs import write_json

    from .plots import plot_figure15

    results.sort(key=lambda r: (list(ALGORITHMS).index(r["algo"]), r["run"]))
    rows = table1_rows({algo: [r["success"] for r in results if r["algo"] == algo] for algo in ALGORITHMS},
                       {algo: label for algo, (label, _) in ALGORITHMS.items()}, PAPER_TABLE1,
                       {algo: [r["greedy_success"] for r in results if r["algo"] == algo] for algo in ALGORITHMS}
                       if evaluation else None)
    text = render_table1(rows, runs=runs, episodes=episodes, seed=seed, wall=wall, jobs=jobs, evaluation=evaluation)
    (out / "table1.md").write_text(text)
    with open(out / "table1.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["algorithm", "run", "episode", "success"])
        for r in results:
            for k, s in enumerate(r["success"]):
                w.writerow([r["algo"], r["run"], k + 1, int(s)])
    from airjet_ctrl.policy_files import write_policy

    (out / "policies").mkdir()
    for r in results:  # every run's learned tables, for `airjet export` / `airjet bundle`
        meta, arrays = r["policy"]
        write_policy(out / "policies" / f"{r['algo']}_run{r['run']}.npz", {
            **meta, "task": "conveying-local", "run": r["run"], "episodes": episodes, "seed": seed,
            "reading": reading, "success_percent": 100.0 * float(np.mean(r["success"]))}, arrays)
    soan0 = next(r for r in results if r["algo"] == "soan" and r["run"] == 0)
    plot_figure15(soan0["paths"], get_task("conveying-local"), out / "figure15.png")
    summary = {"runs": runs, "episodes": episodes, "seed": seed, "jobs": jobs, "wall_s": wall, "reading": reading,
               "evaluation_episodes": evaluation,
               "learner_path": sorted({r["policy"][0].get("learner_path", "python") for r in results}),
               "steps": int(sum(r["steps"] for r in results)),
               "table": [{k: v for k, v in r.items() if k != "difference"} for r in rows]}
    write_json(out / "summary.json", summary)
    return summary
