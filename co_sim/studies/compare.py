"""``airjet compare`` and ``airjet reproduce``: every controller on every task, one report.

Stabilization: static PVF, dynamic VF, Q-learning.  Conveying: static PVF, dynamic VF,
Q(lambda) with the transient bias.  Conveying-local: Q-learning, hysteretic Q-learning,
SOaN.  Same seeds for all; training where needed; then ``DIR/REPORT.md`` with one table
per task, the paper's figures 6, 8, 11, 12 and 15 redrawn from these runs, one overlay
per task, and a "paper vs ours" table.  The metric tables are also written alone to
``DIR/tables.md``: they hold no wall time, so two runs with the same arguments give the
same bytes.  Wall times go to the report's timing section.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

import airjet_ctrl
from airjet_ctrl.randomness import CounterStream, episode_key
from co_sim.core.controllers import make_controller
from co_sim.core.learner_path import default_path, on_path, progress_note
from co_sim.core.master import Simulation
from co_sim.core.tasks import get_task

from .aggregate import (
    conveying_summary,
    learning_curve,
    per_speed_outcome,
    recent_mean,
    stabilization_vs_paper,
    table1_rows,
)
from .experiments import FIG11_PUSHES, FIG12_SPEEDS, evaluate_conveying, evaluate_stabilization, write_json
from .plots import plot_figure15, plot_stabilization, plot_trajectories, pyplot, save_figure
from .readings import Reading, choices_of, default_reading
from .table1 import ALGORITHMS, EVALUATION_EPISODES, PAPER_TABLE1, batches, percent_text, run_group
from .training import TrainConfig, train

__all__ = ["FULL", "QUICK", "Budget", "aggregate_results", "compare", "render_tables"]


@dataclass(frozen=True)
class Budget:
    """Trial counts of a comparison."""

    name: str
    stabilization_trials: int
    conveying_trials: int
    local_runs: int
    local_episodes: int
    eval_seeds: int  #: seeds per x-speed in the conveying evaluation
    local_eval: int = EVALUATION_EPISODES  #: fixed starts of the local learners' final greedy policies


QUICK = Budget("quick", 200, 500, 3, 300, 2)
FULL = Budget("full", 300, 1000, 5, 400, 5)  # the paper's counts
TINY = Budget("tiny", 3, 3, 2, 3, 1, 3)  # tests only


def _ep_data(ep, full: bool = False):
    """What the parent needs of an episode: the path, and all of it (for the animation) when ``full``."""
    data = {"t": ep.t, "state": ep.state[:, :2], "success": ep.success, "terminated": ep.terminated}
    if full:
        data["episode"] = ep
    return data


class _Ep:  # a light episode for plotting in the parent process
    def __init__(self, d):
        self.t, self.success = d["t"], d["success"]
        self.state = np.c_[d["state"], np.zeros((len(d["t"]), 4))]


#: the conveying run animated for every controller (same start and seed): figure 12's vx0 = -30 mm/s, seed 0
ANIMATED_CONVEYING = (-30.0, 0)


def _conveying_eval(sim, ctl, seed: int, n_seeds: int) -> dict:
    runs = {}
    for s in range(n_seeds):
        for v, (ep, m) in evaluate_conveying(sim, ctl, seed + s, record_sensors=s == 0).items():
            runs[(v, s)] = (_ep_data(ep, full=(v, s) == ANIMATED_CONVEYING), m)
    return runs


def job_classical(task_name: str, kind: str, seed: int, n_seeds: int, reading: Reading) -> dict:
    task = get_task(task_name)
    kick = reading.choice("kick_mm_s")
    with Simulation(task, reading.parameters_in_force, command_delay=reading.command_delay) as sim:
        ctl = make_controller(kind, sim)
        if task.figure == 11:
            ep, m = evaluate_stabilization(sim, ctl, seed, kick=kick, record_sensors=True)
            out = {"fig11": (_ep_data(ep, full=True), m)}
            if kind == "pvf":  # figure 6: 15 s, pushes at 0, 5, 10 s
                ep6 = sim.run(ctl, rng=CounterStream(episode_key(seed, 6)), start={"y0": 6.0}, duration=15.0,
                              perturbations=sim.perturbations([0, 5, 10], kick=kick))
                from co_sim.core.metrics import stabilization_metrics

                out["fig6"] = (_ep_data(ep6), stabilization_metrics(ep6, task.y_g, task.band, [0, 5, 10]))
            return out
        return {"conveying": _conveying_eval(sim, ctl, seed, n_seeds)}


def job_learned(task_name: str, trials: int, seed: int, n_seeds: int, out: str, reading: Reading) -> dict:
    task = reading.task(task_name)
    cfg = TrainConfig.paper(task_name, trials=trials, seed=seed, checkpoint_every=max(trials, 1),
                            tiling_step_mm=reading.tiling_step(task))
    res = train(task, cfg, Path(out), progress=False, reading=reading)
    ctl = res.controller
    with Simulation(task, reading.parameters_in_force, command_delay=reading.command_delay) as sim:
        if task.figure == 11:
            ep, m = evaluate_stabilization(sim, ctl, seed, kick=reading.choice("kick_mm_s"), record_sensors=True)
            data = {"fig11": (_ep_data(ep, full=True), m)}
        else:
            data = {"conveying": _conveying_eval(sim, ctl, seed, n_seeds)}
    data.update({"wall": res.wall_seconds, "trials": trials, "steps": res.steps,
                 "last_return": recent_mean(res.history["return"], 50),
                 "learner_path": ctl.meta.get("learner_path", "python")})
    return data


def _fmt(v, digits=3, unit=""):
    if v is None:
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "never"
    return f"{v:.{digits}f}{unit}"


def _stab_row(name, m, trials="-"):
    rec = m["recovery_times"]
    rec_rho = m["recovery_times_rho"]
    return (f"| {name} | {_fmt(m['settling_time'], 2)} | {_fmt(m['settling_time_rho'], 2)} | "
            f"{_fmt(m['oscillation_range'])} | {_fmt(m['steady_error'])} | "
            f"{', '.join(_fmt(r, 2) for r in rec)} | {', '.join(_fmt(r, 2) for r in rec_rho)} | "
            f"{'yes' if m['left_area'] else 'no'} | {trials} |")


#: the paper's figure 11 (Q-learning after 300 trials): "about 0.2 s" to regulate, oscillations of 0.1 mm
PAPER_FIGURE11 = {"settling_time": 0.2, "oscillation_range": 0.1}
STABILIZATION_CONTROLLERS = {"static PVF": ("stabilization", "pvf"), "dynamic VF": ("stabilization", "dvf"),
                             "Q-learning": "stab_learned"}
CONVEYING_CONTROLLERS = {"static PVF": ("conveying", "pvf"), "dynamic VF": ("conveying", "dvf"),
                         "Q(lambda) + bias": "conv_learned"}


def aggregate_results(results: dict, budget: Budget) -> dict:
    """The report's numbers from the jobs' results (pure: :mod:`co_sim.studies.aggregate` does every count and mean).

    Returns
    -------
    dict
        ``stabilization``: controller -> figure-11 metrics; ``stabilization_vs_paper``: the
        Q-learning run's differences to figure 11; ``conveying``: controller -> conveying
        summary; ``per_speed``: figure 12's outcome per x-speed for Q(lambda);
        ``table1``: table 1's rows of the local learners.
    """
    st = {name: results[key]["fig11"][1] for name, key in STABILIZATION_CONTROLLERS.items()}
    conv = {name: conveying_summary(m for _, m in results[key]["conveying"].values())
            for name, key in CONVEYING_CONTROLLERS.items()}
    learned = {k: m for k, (_, m) in results["conv_learned"]["conveying"].items()}
    local = {algo: [results[("local", algo, r)]["success"] for r in range(budget.local_runs)] for algo in ALGORITHMS}
    greedy = {algo: [results[("local", algo, r)]["greedy_success"] for r in range(budget.local_runs)]
              for algo in ALGORITHMS}
    return {"stabilization": st,
            "stabilization_vs_paper": stabilization_vs_paper(st["Q-learning"], PAPER_FIGURE11["settling_time"],
                                                             PAPER_FIGURE11["oscillation_range"]),
            "conveying": conv,
            "per_speed": per_speed_outcome(learned, FIG12_SPEEDS, budget.eval_seeds),
            "table1": table1_rows(local, {a: label for a, (label, _) in ALGORITHMS.items()}, PAPER_TABLE1, greedy)}


def render_tables(agg: dict, budget: Budget) -> str:
    """The metric tables and the "paper vs ours" table (``tables.md``) from :func:`aggregate_results`' numbers."""
    lines = ["## Stabilization (strip, y_g = 9.5 mm; from y0 = 6 mm, pushes of 20 mm/s at 0, 2, 4 s; 6 s)", "",
             "| controller | settling +/- 0.1 mm (s) | settling +/- 0.5 mm (s) | oscillation range, last 1 s (mm) "
             "| steady error (mm) | recovery +/- 0.1 mm (s) | recovery +/- 0.5 mm (s) | left the strip | "
             "training episodes |", "|---|---|---|---|---|---|---|---|---|"]
    for name, m in agg["stabilization"].items():
        lines.append(_stab_row(name, m, budget.stabilization_trials if name == "Q-learning" else "-"))
    speeds = ", ".join(f"{v:g}" for v in FIG12_SPEEDS)
    lines += ["", f"## Conveying (surface, from (7.5, 1.5) mm at vx0 = {speeds} mm/s, {budget.eval_seeds} seed(s) "
                  "each)",
              "", "| controller | success | mean crossing error (mm) | mean duration of successes (s) | "
              "training episodes |", "|---|---|---|---|---|"]
    for name, c in agg["conveying"].items():
        lines.append(f"| {name} | {c['success']}/{c['n']} | {_fmt(c['crossing_error'])} | {_fmt(c['duration'], 2)} | "
                     f"{budget.conveying_trials if 'lambda' in name else '-'} |")
    lines += ["", f"## Conveying with local sensors (fully decentralized; {budget.local_runs} runs x "
              f"{budget.local_episodes} learning episodes)", "",
              "| learner | successful learning episodes: mean | std over runs | runs (%) | last 100 episodes: median "
              f"| final greedy policy, {budget.local_eval} fixed starts: median | training episodes |",
              "|---|---|---|---|---|---|---|"]
    for row in agg["table1"]:
        lines.append(f"| {row['algorithm']} | {percent_text(row['mean'])} | {percent_text(row['std'])} | "
                     f"{', '.join(f'{p:.1f}' for p in row['runs'])} | {percent_text(row['last_median'])} | "
                     f"{percent_text(row.get('greedy_median'))} | {budget.local_episodes} |")

    pv = ["", "## Paper vs ours", "", "| quantity | paper | ours | difference |", "|---|---|---|---|"]
    pv += [f"| {q} | {paper} | {ours} | {diff} |" for q, paper, ours, diff in paper_vs_ours(agg, budget)]
    return "\n".join(lines + pv) + "\n"


def paper_vs_ours(agg: dict, budget: Budget) -> list[tuple[str, str, str, str]]:
    """The "paper vs ours" rows, (quantity, paper, ours, difference), from :func:`aggregate_results`' numbers.

    Figure 11's times are given within the paper's band (+/- 0.1 mm) and within the reward's
    margin (+/- rho = 0.5 mm), with the hold's offset (the distance of the mean y from y_g) over the last second.
    """
    q, d = agg["stabilization"]["Q-learning"], agg["stabilization_vs_paper"]
    trials = budget.stabilization_trials
    rows = [
        (f"figure 11: time to regulate (s), Q-learning, {trials} trials", "about 0.2",
         f"{_fmt(q['settling_time_rho'], 2)} (within +/- 0.5 mm), {_fmt(q['settling_time'], 2)} (within +/- 0.1 mm)",
         _fmt(d["settling_difference"], 2) if d["settling_difference"] is not None else "not regulated"),
        ("figure 11: oscillation range (mm)", "0.1", _fmt(q["oscillation_range"]),
         _fmt(d["range_difference"]) if d["range_difference"] is not None else "left the strip"),
        ("figure 11: hold offset, mean y - y_g in absolute value (mm)", "0 (held at 9.5 mm)", _fmt(q["steady_error"]),
         "-"),
        ("figure 11: pushes at 2 and 4 s", "quickly rejected",
         f"recovery within +/- 0.5 mm: {', '.join(_fmt(r, 2) for r in q['recovery_times_rho'])} s; within "
         f"+/- 0.1 mm: {', '.join(_fmt(r, 2) for r in q['recovery_times'])} s", "-")]
    for o in agg["per_speed"]:
        shown = ", ".join(_fmt(x, 2) if not isinstance(x, str) else x for x in o["outcomes"])
        rows.append((f"figure 12: vx0 = {o['vx0']:g} mm/s, Q(lambda) {budget.conveying_trials} trials",
                     "conveyed near the target (7.5 mm)", f"{o['conveyed']}/{o['n']} conveyed; crossing x: {shown}",
                     f"{o['difference']:+d} runs"))
    for row in agg["table1"]:
        ours = (f"{row['mean']:.1f} +/- {row['std']:.1f} %" if row["std"] is not None
                else f"{row['mean']:.1f} % (one run: no std)")
        rows.append((f"table 1: {row['algorithm']}", f"{row['paper_mean']:.0f} +/- {row['paper_std']:.0f} %", ours,
                     f"{row['difference']:+.1f} points"))
    for row in agg["table1"]:
        if "greedy_median" in row:
            rows.append((f"table 1, after learning: {row['algorithm']}, final greedy policy "
                         f"({budget.local_eval} fixed starts)", "not measured (figure 15d: the last 100 "
                         "learning episodes all successful, SOaN)",
                         f"{row['greedy_median']:.1f} % median of runs (" + ", ".join(f"{p:.0f}" for p in
                                                                           row["greedy_runs"]) + ")", "-"))
    return rows


def render_side_by_side(columns: dict[str, list[tuple]]) -> str:
    """One "paper vs ours" table with a column per reading: ``columns`` maps a reading's name to
    :func:`paper_vs_ours`' rows (the same quantities in the same order for each)."""
    names = list(columns)
    first = columns[names[0]]
    for n in names[1:]:
        if [r[0] for r in columns[n]] != [r[0] for r in first]:
            raise ValueError("render_side_by_side: the readings' rows differ")
    lines = ["| quantity | paper | " + " | ".join(f"ours, `{n}`" for n in names) + " |",
             "|---|---|" + "---|" * len(names)]
    for k, (quantity, paper, _, _) in enumerate(first):
        lines.append(f"| {quantity} | {paper} | " + " | ".join(columns[n][k][2] for n in names) + " |")
    return "\n".join(lines) + "\n"


def compare(out: Path, budget: Budget = QUICK, jobs: int | None = None, seed: int = 1,
            reading: Reading | None = None, also: list[Reading] = (), *, animations: bool = True,
            progress: bool = True) -> dict:
    """Run the comparison and write ``REPORT.md``, ``tables.md``, the figures and ``summary.json``.

    ``animations``: also one animation per controller and task (``out/animations/*.gif``, the
    same start and seed for every controller of a task), linked from the report.
    ``progress``: a progress bar on a terminal (:func:`co_sim.runs.progress.progress_bar`).

    ``reading``: the reading in force (:class:`~co_sim.studies.readings.Reading`; the default one when None).
    ``also``: other readings, each compared in full into ``out/readings/<name>/``; the report then shows the
    "paper vs ours" table of every reading side by side (also ``out/paper_vs_ours.md``).

    The files appear together when everything has run (:class:`~co_sim.runs.lifecycle.OutputFolder`);
    on SIGINT / SIGTERM the workers are killed and ``out`` keeps its earlier files.
    """
    from co_sim.runs.lifecycle import Interrupted, OutputFolder, graceful_stop

    with graceful_stop(), OutputFolder(out, "compare") as folder:
        try:
            summary = _compare(folder.stage, budget, jobs, seed, reading or default_reading(),
                               animations=animations, progress=progress)
            if also:
                summary = _side_by_side(folder.stage, summary, budget, jobs, seed, also, progress)
        except Interrupted as exc:
            exc.detail = (f"nothing written (the report needs every run), the earlier files in {out} are "
                          "unchanged; run the same command again")
            raise
        folder.commit()
    return summary


def _side_by_side(out: Path, summary: dict, budget: Budget, jobs, seed: int, also, progress: bool = True) -> dict:
    """Compare the other readings into ``out/readings/<name>/`` and put every "paper vs ours" side by side."""
    columns = {summary["reading"]["reading"]: summary["paper_vs_ours"]}
    folders = {}
    for other in also:
        name = other.name
        while name in columns:
            name += "'"
        sub = out / "readings" / name
        sub.mkdir(parents=True)
        columns[name] = _compare(sub, budget, jobs, seed, other, animations=False,
                                 progress=progress)["paper_vs_ours"]
        folders[name] = f"readings/{name}/REPORT.md"
    table = render_side_by_side(columns)
    (out / "paper_vs_ours.md").write_text(f"# Paper vs ours under each reading ({budget.name} budget, seed {seed})\n\n"
                                          + table)
    text = (out / "REPORT.md").read_text()
    section = ["## Paper vs ours under each reading", "",
               "The same runs (seeds, starts, pushes) under each reading; the other readings' full reports: "
               + ", ".join(f"[{n}]({f})" for n, f in folders.items()) + ".", "", table]
    head, sep, rest = text.partition("## Figures")
    (out / "REPORT.md").write_text(head + "\n".join(section) + "\n" + sep + rest)
    summary = {**summary, "side_by_side": {n: [list(r) for r in rows] for n, rows in columns.items()}}
    write_json(out / "summary.json", summary)
    return summary


class _LearnedArgs(NamedTuple):
    """:func:`job_learned`'s arguments, in its order."""

    task_name: str
    trials: int
    seed: int
    n_seeds: int  #: seeds per x-speed in the conveying evaluation
    out: str  #: the training's folder
    reading: Reading  #: the reading in force


class _ClassicalArgs(NamedTuple):
    """:func:`job_classical`'s arguments, in its order."""

    task_name: str
    kind: str  #: ``pvf`` or ``dvf``
    seed: int
    n_seeds: int  #: seeds per x-speed in the conveying evaluation
    reading: Reading


class _LocalArgs(NamedTuple):
    """:func:`co_sim.studies.table1.run_group`'s arguments, in its order."""

    work: list  #: the (algorithm, run) pairs of the batch
    episodes: int  #: learning episodes of each run
    seed: int
    keep_trajectories: list  #: the (algorithm, run) pairs whose paths are kept (figure 15)
    reading: Reading
    hyper: dict | None
    evaluate: int  #: fixed starts of each run's final greedy policy


class _Job(NamedTuple):
    """One unit of the comparison's work, as :meth:`~co_sim.runs.lifecycle.WorkerPool.run` takes it."""

    key: object  #: where the result goes: ``"conv_learned"``, ``"stab_learned"``, (task, kind), ("local", pairs)
    fn: Callable  #: the worker's function
    args: tuple  #: its positional arguments (one of the named records above)


class _Fmus(NamedTuple):
    """The FMUs' identities for the report, and the surface's layout for the figures."""

    guid_strip: str
    guid_surface: str
    layout_surface: object


def _fmus() -> _Fmus:
    with Simulation(get_task("conveying")) as sim:
        guid_surface, layout_surface = sim.plant.model_description.guid, sim.layout
    with Simulation(get_task("stabilization")) as sim:
        guid_strip = sim.plant.model_description.guid
    return _Fmus(guid_strip, guid_surface, layout_surface)


def _learned_jobs(out: Path, budget: Budget, seed: int, reading: Reading) -> list[_Job]:
    """The two trainings (the longest first, so that every core stays busy)."""
    return [_Job("conv_learned", job_learned, _LearnedArgs("conveying", budget.conveying_trials, seed,
                                                           budget.eval_seeds, str(out / "policies" / "conveying"),
                                                           reading)),
            _Job("stab_learned", job_learned, _LearnedArgs("stabilization", budget.stabilization_trials, seed,
                                                           budget.eval_seeds, str(out / "policies" / "stabilization"),
                                                           reading))]


def _local_jobs(budget: Budget, jobs: int, seed: int, reading: Reading) -> list[_Job]:
    """The local runs in lockstep batches (as table 1), one per worker; SOaN's run 0 keeps its paths."""
    return [_Job(("local", tuple(group)), run_group,
                 _LocalArgs(group, budget.local_episodes, seed, [("soan", 0)], reading, None, budget.local_eval))
            for group in batches(budget.local_runs, jobs)]


def _classical_jobs(budget: Budget, seed: int, reading: Reading) -> list[_Job]:
    """Static PVF and dynamic VF on stabilization and conveying."""
    return [_Job((task_name, kind), job_classical,
                 _ClassicalArgs(task_name, kind, seed, budget.eval_seeds, reading))
            for task_name in ("stabilization", "conveying") for kind in ("pvf", "dvf")]


def _run_jobs(work: list[_Job], jobs: int, reading: Reading, progress: bool) -> dict:
    """Every job on ``jobs`` workers; the results by key, a local batch's runs as ``("local", algo, run)``."""
    from co_sim.runs.lifecycle import WorkerPool
    from co_sim.runs.progress import progress_bar

    results = {}
    name = reading.name
    with WorkerPool(min(jobs, len(work))) as pool, \
            progress_bar(len(work), "compare runs" + (f" ({name})" if name else "") + progress_note(default_path()),
                         "job", enabled=progress) as bar:
        for key, f in pool.run(iter(work)):
            if key[0] == "local":
                for run in f.result():
                    results[("local", run["algo"], run["run"])] = run
            else:
                results[key] = f.result()
            bar.update(1)
    return results


def _compare(out: Path, budget: Budget, jobs: int | None, seed: int, reading: Reading, *, animations: bool = True,
             progress: bool = True) -> dict:
    """One reading's comparison into ``out``: the runs, the animations, ``tables.md``, the figures, the report."""
    from co_sim.runs.lifecycle import worker_count

    t_start = time.perf_counter()
    (out / "policies").mkdir(exist_ok=True)
    fmus = _fmus()
    work = _learned_jobs(out, budget, seed, reading)
    jobs = worker_count(jobs, len(work) + 3 * budget.local_runs + 4)
    work += _local_jobs(budget, jobs, seed, reading)
    work += _classical_jobs(budget, seed, reading)
    results = _run_jobs(work, jobs, reading, progress)
    wall_runs = time.perf_counter() - t_start
    t_anim = time.perf_counter()
    animated = _animations(out, results, budget, seed, reading, jobs, progress) if animations else []
    wall_animations = time.perf_counter() - t_anim

    agg = aggregate_results(results, budget)
    tables = render_tables(agg, budget)
    (out / "tables.md").write_text(tables)
    _figures(out, results, budget, fmus.layout_surface)

    wall = time.perf_counter() - t_start
    timing = _timing(results, budget, jobs, wall, wall_runs, animated, wall_animations)
    rec = reading.record()
    _write_report(out, budget, seed, fmus, rec, tables, animated, timing)
    # the learner path of every learning job (a trained controller's, or a table-1 run's policy record)
    paths = sorted({v["learner_path"] if "learner_path" in v else v["policy"][0].get("learner_path", "python")
                    for v in results.values() if isinstance(v, dict) and ("learner_path" in v or "policy" in v)})
    summary = {"budget": budget.name, "seed": seed, "jobs": jobs, "wall_s": wall, "reading": rec, "learner_path": paths,
               "paper_vs_ours": [list(r) for r in paper_vs_ours(agg, budget)],
               "fmu_guid": {"strip": fmus.guid_strip, "surface": fmus.guid_surface},
               "animations": [{k: v for k, v in a.items() if k != "episode"} for a in animated],
               "stabilization": agg["stabilization"], "conveying": agg["conveying"],
               "conveying_local": {r["key"]: {"mean": r["mean"], "std": r["std"], "runs": r["runs"]}
                                   for r in agg["table1"]}}
    write_json(out / "summary.json", summary)
    return summary


def _figures(out: Path, results: dict, budget: Budget, layout_surface) -> None:
    """The paper's figures 6, 8, 11, 12 and 15 and the three overlays, from the jobs' results."""
    learned_conv = results["conv_learned"]["conveying"]
    e6 = _Ep(results[("stabilization", "pvf")]["fig6"][0])
    plot_stabilization({"static PVF": e6}, 9.5, 0.1, [0, 5, 10], out / "figure6.png",
                       "Static programmable vector field (cf. the paper's figure 6)")
    e8 = {f"vx0 = {v:g} mm/s": _Ep(results[("conveying", "pvf")]["conveying"][(v, 0)][0]) for v in FIG12_SPEEDS}
    plot_trajectories(e8, layout_surface, out / "figure8.png", "Static PVF, conveying (cf. the paper's figure 8)")
    plot_stabilization({"Q-learning": _Ep(results["stab_learned"]["fig11"][0])}, 9.5, 0.1, list(FIG11_PUSHES),
                       out / "figure11.png",
                       f"Q-learning, {budget.stabilization_trials} trials (cf. the paper's figure 11)")
    e12 = {f"vx0 = {v:g} mm/s": _Ep(learned_conv[(v, 0)][0]) for v in FIG12_SPEEDS}
    plot_trajectories(e12, layout_surface, out / "figure12.png",
                      f"Q(lambda) + bias, {budget.conveying_trials} trials (cf. the paper's figure 12)")
    plot_figure15(results[("local", "soan", 0)]["paths"], get_task("conveying-local"), out / "figure15.png")
    plot_stabilization({"static PVF": _Ep(results[("stabilization", "pvf")]["fig11"][0]),
                        "dynamic VF": _Ep(results[("stabilization", "dvf")]["fig11"][0]),
                        "Q-learning": _Ep(results["stab_learned"]["fig11"][0])}, 9.5, 0.1, list(FIG11_PUSHES),
                       out / "overlay_stabilization.png", "Stabilization: all controllers, same start and pushes")
    plot_trajectories({name: _Ep(results[key]["conveying"][(-30.0, 0)][0])
                       for name, key in CONVEYING_CONTROLLERS.items()}, layout_surface,
                      out / "overlay_conveying.png", "Conveying at vx0 = -30 mm/s: all controllers")
    _plot_learning_curves({label: [results[("local", a, r)]["success"] for r in range(budget.local_runs)]
                           for a, (label, _) in ALGORITHMS.items()}, out / "overlay_conveying_local.png")


def _timing(results: dict, budget: Budget, jobs: int, wall: float, wall_runs: float, animated: list[dict],
            wall_animations: float) -> list[str]:
    """The report's timing section (this machine's wall times, s)."""
    timing = ["## Timing (this machine)", "", f"- jobs: {jobs} process(es); total wall time {wall:.1f} s "
              f"(runs {wall_runs:.1f} s)",
              f"- stabilization Q-learning: {budget.stabilization_trials} episodes, "
              f"{results['stab_learned']['steps']} steps, {results['stab_learned']['wall']:.1f} s",
              f"- conveying Q(lambda): {budget.conveying_trials} episodes, {results['conv_learned']['steps']} steps, "
              f"{results['conv_learned']['wall']:.1f} s"]
    for algo, (label, _) in ALGORITHMS.items():
        w = sum(results[("local", algo, r)]["wall"] for r in range(budget.local_runs))
        timing.append(f"- {label} (local): {budget.local_runs} x {budget.local_episodes} episodes, {w:.1f} s in all")
    if animated:
        timing.append(f"- animations: {len(animated)} in {wall_animations:.1f} s")
    return timing


def _write_report(out: Path, budget: Budget, seed: int, fmus: _Fmus, rec: dict, tables: str, animated: list[dict],
                  timing: list[str]) -> None:
    """``REPORT.md``: the budget, seed, FMUs and reading, the tables, the figures, the animations, the timing."""
    report = [f"# AirJet: learned vs classical controllers ({budget.name})", "",
              f"Budget `{budget.name}`: stabilization Q-learning {budget.stabilization_trials} trials (paper: 300), "
              f"conveying Q(lambda) {budget.conveying_trials} trials (paper: 1000), local learners "
              f"{budget.local_runs} runs x {budget.local_episodes} episodes (paper: 5 x 400), conveying "
              f"evaluation {budget.eval_seeds} seed(s) per speed."
              + (" Reduced counts: use `airjet compare --full` (or `airjet reproduce`) for the paper's."
                 if budget is not FULL else ""),
              "", f"Seed {seed}. FMUs: AirJetStrip {fmus.guid_strip}, AirJetSurface {fmus.guid_surface}. "
              f"airjet {airjet_ctrl.__version__}.", "",
              f"Reading `{rec['reading']}` (`--reading`; the paper's open choices): FMU parameters "
              + ", ".join(f"{k} = {v:g}" for k, v in sorted(rec["fmu_parameters"].items())) + "; open choices "
              + ", ".join(f"{k} = {v}" for k, v in sorted(choices_of(rec).items())) + ".", "",
              tables, "## Figures", "",
              "- ![figure 6](figure6.png) static PVF, stabilization (cf. the paper's figure 6)",
              "- ![figure 8](figure8.png) static PVF, conveying (figure 8)",
              "- ![figure 11](figure11.png) Q-learning after training (figure 11)",
              "- ![figure 12](figure12.png) Q(lambda) with bias after training (figure 12)",
              "- ![figure 15](figure15.png) SOaN learning from scratch, one run (figure 15)",
              "- ![overlay](overlay_stabilization.png) stabilization, all controllers",
              "- ![overlay](overlay_conveying.png) conveying, all controllers",
              "- ![overlay](overlay_conveying_local.png) local learners: success during learning", "",
              *_animation_section(animated), *timing, ""]
    (out / "REPORT.md").write_text("\n".join(report))


def _slug(text: str) -> str:
    return "-".join("".join(c if c.isalnum() else " " for c in text.lower()).split())


def _render(run, path: str) -> dict:
    """One animation (a worker's job)."""
    from .animate import write_animation

    return write_animation(run, Path(path))


def _animations(out: Path, results: dict, budget: Budget, seed: int, reading: Reading, jobs: int,
                progress: bool) -> list[dict]:
    """One animation per controller and task, the same start and seed for the controllers of a task.

    Stabilization: figure 11's run (y0 = 6 mm, pushes at 0, 2, 4 s).  Conveying: figure 12's
    vx0 = -30 mm/s.  Conveying-local: each algorithm's greedy policy after learning (run 1),
    from the task's start, its detectors shown.  The local policies are also written to
    ``policies/local/<algo>_run0.npz`` (for ``airjet animate``'s runs, ``airjet export``).
    """
    from airjet_ctrl.local import OptionsController
    from airjet_ctrl.policy_files import write_policy
    from co_sim.runs.lifecycle import WorkerPool

    from .animate import plant_geometry, run_from_episode

    todo = []  # (task, controller label, episode)
    for label, key in STABILIZATION_CONTROLLERS.items():
        todo.append(("stabilization", label, results[key]["fig11"][0]["episode"]))
    for label, key in CONVEYING_CONTROLLERS.items():
        todo.append(("conveying", label, results[key]["conveying"][ANIMATED_CONVEYING][0]["episode"]))
    local = reading.task("conveying-local")
    (out / "policies" / "local").mkdir(parents=True, exist_ok=True)
    with Simulation(local, reading.parameters_in_force, command_delay=reading.command_delay) as sim:
        for algo, (label, _) in ALGORITHMS.items():
            meta, arrays = results[("local", algo, 0)]["policy"]
            path = out / "policies" / "local" / f"{algo}_run0.npz"
            write_policy(path, {**meta, "task": "conveying-local", "run": 0, "episodes": budget.local_episodes,
                                "seed": seed}, arrays)
            ctl = on_path(OptionsController.load(path, sim.layout))
            todo.append(("conveying-local", f"{label} (greedy, after learning)",
                         sim.run(ctl, rng=CounterStream(episode_key(seed, 15)), record_sensors=True)))
    (out / "animations").mkdir(exist_ok=True)
    geometry = {}
    work = []
    outcomes = {}
    for task_name, label, ep in todo:
        task = get_task(task_name)
        if task.fmu not in geometry:
            geometry[task.fmu] = plant_geometry(task, reading.parameters_in_force)
        run = run_from_episode(ep, task, label, geometry=geometry[task.fmu])
        name = f"animations/{task_name}_{_slug(label.split(' (greedy')[0])}.gif"
        work.append(((task_name, label, name), _render, (run, str(out / name))))
        outcomes[name] = get_task(task_name).outcome(ep)
    done = []
    from co_sim.runs.progress import progress_bar

    with WorkerPool(min(jobs, len(work))) as pool, progress_bar(len(work), "animations", "file",
                                                                 enabled=progress) as bar:
        for (task_name, label, name), f in pool.run(iter(work)):
            done.append({"task": task_name, "controller": label, "file": name, "outcome": outcomes[name],
                         **{k: v for k, v in f.result().items() if k != "file"}})
            bar.update(1)
    order = [w[0][2] for w in work]
    return sorted(done, key=lambda a: order.index(a["file"]))


def _animation_section(animated: list[dict]) -> list[str]:
    if not animated:
        return []
    lines = ["## Animations", "",
             "Each controller on the same run, in real time (one frame every "
             f"{animated[0]['every']} periods): stabilization on figure 11's run (y0 = 6 mm, pushes at 0, 2, 4 s), "
             "conveying at vx0 = -30 mm/s, conveying-local with each learner's greedy policy after learning (run 1) "
             "from the task's start. Grey squares: closed nozzles; red triangles: jets, pointing where they blow; "
             "yellow: detectors covered (conveying-local).", ""]
    for task_name in dict.fromkeys(a["task"] for a in animated):
        links = "; ".join(f"[{a['controller']}]({a['file']}): {a['outcome']}" for a in animated
                          if a["task"] == task_name)
        lines.append(f"- {task_name}: {links}")
    return [*lines, ""]


def _plot_learning_curves(curves: dict, path: Path, window: int = 25) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for k, (label, runs) in enumerate(curves.items()):
        episode, percent = learning_curve(runs, window)
        ax.plot(episode, percent, f"C{k}-", label=f"{label} (mean of {len(runs)} runs)")
    ax.set(xlabel="learning episode", ylabel=f"successful episodes, moving mean over {window} (%)",
           ylim=(0, 100), title="Fully decentralized conveying: success during learning")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
