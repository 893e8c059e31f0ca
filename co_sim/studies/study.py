"""``airjet readings``: every claim of the paper measured under each reading and over a grid of K.

For each reading of :data:`co_sim.studies.readings.READINGS` and each value of a log grid of the
viscosity coefficient K (the weak-damping reading with ``K`` set, 2.75e-3 .. 2.75 m), and for
each of N training seeds, the study runs the paper's experiments with the paper's trial
counts and checks each claim against a stated criterion (:data:`CLAIMS`):

=============  ===========================================================================
claim          criterion (per training seed)
=============  ===========================================================================
figure 6       static field, 15 s from y0 = 6 mm, pushes at 0, 5, 10 s: oscillation range
               over the last second > 0.5 mm; two oscillating phases (in some 5 s phase the
               swing over its first 2 s is at least twice that over its last 2 s, which
               still exceeds 0.2 mm); after a push, the part holds at another position
               (over the last second of the phase after 5 or 10 s, the mean of y lies
               further than max(range / 2, 0.1 mm) from y_g)
figure 8       static field, five speeds: at least one not conveyed
figure 11      Q-learning, 300 trials: within +/- 0.1 mm in <= 0.5 s, range over the last
               second <= 0.15 mm, each later push recovered (+/- 0.1 mm) in <= 0.5 s
figure 12      Q(lambda) with bias, 1000 trials: all five speeds conveyed
table 1        5 runs x 400 episodes: SOaN mean >= 81 %, std <= 6 %, ahead of Q-learning and
               hysteretic Q-learning
figure 15      SOaN, run 0: >= 90 of the last 100 learning episodes successful
dynamic VF     (this project's target) all five speeds conveyed and settling <= 0.4 s
=============  ===========================================================================

Every run draws from its episode keys, so the study's tables are a pure function of its
arguments, whichever process (or Dask worker) ran which part.  Outputs in ``--out``:
``claims.md`` and ``claims.csv`` (claims x readings: seeds passing / seeds), ``per_seed.csv``
(every number of every seed), ``claims_vs_K.png`` and ``summary.json``.
"""

from __future__ import annotations

import csv
import math
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

import airjet_ctrl
from airjet_ctrl import scratch
from airjet_ctrl.errors import InputError
from airjet_ctrl.randomness import CounterStream, episode_key
from co_sim.core.learner_path import default_path, progress_note
from co_sim.runs.executor import Job

from .claims import CLAIMS, JOB_OF_CLAIM, claims_table, fig6_criteria, fig11_criteria, seed_claims, table1_criteria
from .readings import CHOICES, READINGS, Reading, record
from .training import LOCAL_CHOICES, SOAN_CHOICES

__all__ = ["k_grid", "parse_vary", "JOB_OF_CLAIM", "StudyBudget", "STUDY_FULL", "STUDY_QUICK", "STUDY_TINY", "K_GRID",
           "StudyRow", "study_rows", "CLAIMS", "fig6_criteria", "fig11_criteria", "seed_claims", "claims_table",
           "study"]


@dataclass(frozen=True)
class StudyBudget:
    """Trial counts of a study (:data:`STUDY_FULL` is the paper's)."""

    name: str
    stabilization_trials: int
    conveying_trials: int
    local_runs: int
    local_episodes: int
    local_eval: int = 100
    """Fixed starts of table 1's final greedy policies (:func:`co_sim.studies.table1.evaluation_keys`)."""


STUDY_FULL = StudyBudget("full", 300, 1000, 5, 400)
STUDY_QUICK = StudyBudget("quick", 100, 300, 3, 150)
STUDY_TINY = StudyBudget("tiny", 3, 3, 2, 3, 3)  # tests only
#: the log grid of K, m: appendix A's 2.75 read from mm to m in 8 steps
def k_grid(n: int) -> tuple[float, ...]:
    """``n`` values of K (m) on a log grid from 2.75e-3 to 2.75 (4 significant digits; n = 1: 2.75e-3)."""
    return tuple(float(f"{k:.4g}") for k in np.geomspace(2.75e-3, 2.75, n))


K_GRID = k_grid(8)

@dataclass(frozen=True)
class StudyRow:
    """One column of the claims table: a reading, or the weak-damping reading at one K of the grid."""

    label: str
    reading: str
    parameters: dict = field(default_factory=dict)
    choices: dict = field(default_factory=dict)
    K: float = math.nan

    def key(self) -> tuple:
        """What the runs depend on: two rows of the same key share their runs."""
        return (tuple(sorted(self.parameters.items())), tuple(sorted(self.choices.items())))

    def in_force(self) -> Reading:
        """The row as the reading in force its jobs run under: its reading with the row's FMU parameters,
        choices and learner settings (``--vary``)."""
        return replace(READINGS[self.reading], choices=dict(self.choices), fmu_parameters=dict(self.parameters))


#: the learners' hyper-parameters ``--vary`` takes, and the jobs whose learners have each: ``alpha``,
#: ``gamma``, ``epsilon`` are every learner's (one value for all of them), ``lam``, ``trace_threshold``
#: and ``bias`` the conveying Q(lambda)'s (figure 12), ``beta`` hysteretic Q-learning's (table 1).
#: SOaN's ``soan_alpha_f`` and ``soan_bootstrap`` are open choices (:data:`co_sim.studies.readings.CHOICES`).
LEARNER_VARY = {"alpha": ("fig11", "fig12", "table1"), "gamma": ("fig11", "fig12", "table1"),
                "epsilon": ("fig11", "fig12", "table1"), "lam": ("fig12",), "trace_threshold": ("fig12",),
                "bias": ("fig12",), "beta": ("table1",)}


def parse_vary(items: list[str] | None) -> dict[str, list]:
    """``["soan_alpha_f=0.01,0.2", "beta=0.005"]`` as {name: [values]}, each value checked: an open choice
    (:data:`co_sim.studies.readings.CHOICES`) or a learner's hyper-parameter (:data:`LEARNER_VARY`)."""
    from .sweep import learner_value

    known = [*CHOICES, *LEARNER_VARY]
    out: dict[str, list] = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not (name in known or name.startswith("fmu.")) or not text.strip():
            raise InputError(f"--vary {item!r}: expected NAME=V1,V2,... with NAME an open choice "
                             f"({', '.join(CHOICES)}), a learner's hyper-parameter ({', '.join(LEARNER_VARY)}) or "
                             "fmu.PARAMETER (an FMU parameter, SI)")
        if name in out:
            raise InputError(f"--vary {name}: given twice")
        if name.startswith("fmu."):  # an FMU parameter: checked against both FMUs, as --param is
            from .readings import _value, check_against_fmus

            values = [_value(v, item, "--vary") for v in text.split(",")]
            for v in values:
                try:
                    check_against_fmus({name[4:]: v}, ["strip", "surface"])
                except InputError as exc:
                    raise InputError(f"--vary {name}: {exc}") from None
            out[name] = values
            continue
        c = CHOICES.get(name)
        values = []
        for v in text.split(","):
            v = v.strip()
            if c is None or not c.options:
                try:
                    v = float(v)
                except ValueError:
                    raise InputError(f"--vary {name}: value {v!r} is not a number") from None
            if c is not None:
                values.append(c.check(v, "--vary"))
            else:
                try:
                    values.append(learner_value(name, v))
                except InputError as exc:
                    raise InputError(f"--vary {exc}") from None
        _check_hysteretic(name, values)
        out[name] = values
    return out


def _check_hysteretic(name: str, values: list) -> None:
    """Hysteretic Q-learning needs beta <= alpha; one of them is varied at a time, the other keeps table 1's."""
    from .training import CONFIG, HYSTERETIC_BETA

    for v in values:
        if name == "beta" and not v <= CONFIG.alpha:
            raise InputError(f"--vary beta = {v:g}: expected a value in ]0, alpha], alpha = {CONFIG.alpha:g} (table "
                             "1's, which stays when beta is varied)")
        if name == "alpha" and not v >= HYSTERETIC_BETA:
            raise InputError(f"--vary alpha = {v:g}: hysteretic Q-learning needs alpha >= beta = {HYSTERETIC_BETA:g} "
                             "(its default, which stays when alpha is varied)")


def _shown(choice: str, v) -> str:
    return f"{choice} = {v:g}" if isinstance(v, float) else f"{choice} = {v}"


def _label(name: str, choices: dict | None) -> str:
    """A row's label: the reading's name, and the ``--choice`` values set on it."""
    return name + "".join(f" + {_shown(c, v)}" for c, v in (choices or {}).items())


def _with_choices(name: str, choices: dict | None):
    """Reading ``name`` with ``choices`` (``--choice``) on top of its own."""
    from dataclasses import replace

    r = READINGS[name]
    return replace(r, choices={**r.choices, **choices}) if choices else r


def _crossed_rows(name: str, vary: dict, choices: dict | None = None) -> list[StudyRow]:
    """Reading ``name`` with every combination of the values of ``vary`` (``--cross``), its own values left out."""
    import itertools

    from .readings import check_against_fmus

    r = _with_choices(name, choices)
    prefix = _label(name, choices)
    rows, seen = [], {StudyRow(prefix, name, dict(r.parameters), r.all_choices()).key()}
    for combo in itertools.product(*([(c, v) for v in values] for c, values in vary.items())):
        params, choices = dict(r.parameters), r.all_choices()
        for c, v in combo:
            if c.startswith("fmu."):
                params[c[4:]] = v
            else:
                choices[c] = v
        row = StudyRow(f"{prefix}, " + ", ".join(_shown(c, v) for c, v in combo), name, params, choices,
                       float(params.get("K", math.nan)))
        if row.key() in seen:
            continue
        seen.add(row.key())
        if params != r.parameters:
            try:
                check_against_fmus(params, ["strip", "surface"])
            except InputError as exc:
                raise InputError(f"--vary (crossed) {row.label}: {exc}") from None
        rows.append(row)
    return rows


def study_rows(readings: list[str] | None = None, k_grid=K_GRID, vary: dict | None = None,
               cross: bool = False, choices: dict | None = None) -> list[StudyRow]:
    """The readings (default all), each also with every value of ``vary`` ({choice: [values]}, one
    choice changed at a time; ``cross``: every combination of them), and the K grid (weak-damping's
    choices, K set) as rows; ``choices`` (``--choice``, checked) on top of every row's reading."""
    names = list(READINGS) if readings is None else list(readings)
    for n in names:
        if n not in READINGS:
            raise InputError(f"--readings {n!r}: expected names among {', '.join(READINGS)}")
    rows = []
    for n in names:
        r = _with_choices(n, choices)
        rows.append(StudyRow(_label(n, choices), n, dict(r.parameters), r.all_choices(),
                             float(r.parameters.get("K", math.nan))))
        if cross and vary:
            rows += _crossed_rows(n, vary, choices)
            continue
        for choice, values in (vary or {}).items():
            for v in values:
                shown = f"{_label(n, choices)}, {_shown(choice, v)}"
                if choice.startswith("fmu."):  # an FMU parameter on top of the reading's
                    if r.parameters.get(choice[4:]) == v:
                        continue
                    params = {**r.parameters, choice[4:]: v}
                    from .readings import check_against_fmus

                    try:  # the whole set, as the runs will set it (a value may be refused only with others)
                        check_against_fmus(params, ["strip", "surface"])
                    except InputError as exc:
                        raise InputError(f"--vary {choice}={v:g} on reading {n}: {exc}") from None
                    rows.append(StudyRow(shown, n, params, r.all_choices(), float(params.get("K", math.nan))))
                    continue
                if v == r.all_choices().get(choice):  # the reading's own value: its row is there already
                    continue
                rows.append(StudyRow(shown, n, dict(r.parameters), {**r.all_choices(), choice: v},
                                     float(r.parameters.get("K", math.nan))))
    base = _with_choices("weak-damping", choices)
    for k in k_grid:
        if not (isinstance(k, (int, float)) and math.isfinite(k) and k > 0):
            raise InputError(f"K grid value {k!r}: expected a positive number of m")
        rows.append(StudyRow(f"K = {k:.4g} m", "weak-damping", {**base.parameters, "K": float(k)},
                             base.all_choices(), float(k)))
    return rows


# --- the jobs (each a pure function of its arguments, run in a worker) ----------------------
def job_classical(reading: Reading, seed: int) -> dict:
    """Figures 6 and 8 (static field) and the dynamic field on both tasks, for one seed."""
    from co_sim.core.controllers import make_controller
    from co_sim.core.master import Simulation
    from co_sim.core.tasks import get_task

    from .experiments import evaluate_conveying, evaluate_stabilization

    out = {}
    parameters, delay, kick = reading.parameters_in_force, reading.command_delay, reading.choice("kick_mm_s")
    with Simulation(get_task("stabilization"), parameters, command_delay=delay) as sim:
        pvf = make_controller("pvf", sim)
        ep = sim.run(pvf, rng=CounterStream(episode_key(seed, 6)), start={"y0": 6.0}, duration=15.0,
                     perturbations=sim.perturbations([0, 5, 10], kick=kick))
        out["fig6"] = fig6_criteria(ep.t, ep.state[:, 1], sim.task.y_g)
        _, m = evaluate_stabilization(sim, make_controller("dvf", sim), seed, kick=kick)
        out["dvf_settling"] = m["settling_time"]
    with Simulation(get_task("conveying"), parameters, command_delay=delay) as sim:
        out["fig8_conveyed"] = sum(m["success"] for _, m in evaluate_conveying(sim, make_controller("pvf", sim),
                                                                              seed).values())
        out["dvf_conveyed"] = sum(m["success"] for _, m in evaluate_conveying(sim, make_controller("dvf", sim),
                                                                             seed).values())
    return out


def job_learned(task_name: str, reading: Reading, seeds: list[int], trials: int) -> dict:
    """Train the seeds of one task in one batch, evaluate each greedy policy: {seed: numbers}."""
    from co_sim.core.master import Simulation

    from .experiments import evaluate
    from .training import TrainConfig, train_batch

    task = reading.task(task_name)
    hyper = _hyper(reading.choices, f"fig{task.figure}")
    cfgs = [TrainConfig.paper(task_name, trials=trials, seed=s, checkpoint_every=trials,
                              tiling_step_mm=reading.tiling_step(task), **hyper) for s in seeds]
    with tempfile.TemporaryDirectory(prefix="study-", dir=scratch.root()) as tmp:
        outs = [Path(tmp) / f"seed-{s}" for s in seeds]
        results = train_batch(task, cfgs, outs, progress=False, reading=reading)
    out = {}
    with Simulation(task, reading.parameters_in_force, command_delay=reading.command_delay) as sim:
        for s, res in zip(seeds, results):
            ev = evaluate(sim, res.controller, s, kick=reading.choice("kick_mm_s"))
            if task.figure == 11:
                out[s] = {"fig11": fig11_criteria(ev.runs["fig11"][1])}
            else:
                out[s] = {"fig12_conveyed": int(sum(ev.successes))}
    return out


def job_table1(reading: Reading, seed: int, runs: int, episodes: int, algo: str | None = None,
               evaluation: int = 100) -> dict:
    """Table 1 for one seed: the runs of one algorithm (``algo``; None: all three) in one batch, each with its
    final greedy evaluation and its diagnostics (:func:`co_sim.studies.table1.run_group`):
    ``{"table1_runs": {algo: [per-run numbers]}}``."""
    from .table1 import ALGORITHMS, run_group

    algos = list(ALGORITHMS) if algo is None else [algo]
    hyper = _hyper(reading.choices, "table1")
    if "hysteretic" not in algos:
        hyper.pop("beta", None)
    done = run_group([(a, r) for a in algos for r in range(runs)], episodes, seed, (), reading,
                     hyper=hyper, evaluate=evaluation, diagnostics=True)
    return {"table1_runs": {a: [{k: d[k] for k in ("success", "greedy_success", "diagnostics")}
                                for r in range(runs) for d in done if d["algo"] == a and d["run"] == r]
                            for a in algos}}


def table1_numbers(per_algo: dict) -> dict:
    """Table 1's numbers of one seed from its algorithms' runs (:func:`job_table1`): the criteria, and SOaN's
    last block of diagnostics (median over the runs of each quantity, ``diagnostics``)."""
    from .table1 import ALGORITHMS

    if any(a not in per_algo for a in ALGORITHMS):
        return {}
    success = {a: [r["success"] for r in per_algo[a]] for a in ALGORITHMS}
    greedy = {a: [r["greedy_success"] for r in per_algo[a]] for a in ALGORITHMS}
    out = table1_criteria(success, greedy=greedy)
    diag = {}
    for a in ALGORITHMS:
        last = [r["diagnostics"][-1] for r in per_algo[a] if r.get("diagnostics")]
        names = sorted({k for d in last for k in d if k != "episodes"})
        diag[a] = {k: float(np.median(v)) for k in names
                   if (v := [d[k] for d in last if d.get(k) is not None])}
    out["diagnostics"] = diag
    return out


#: the choices each job depends on: rows that agree on them (and on the FMU parameters) share the job.
#: Table 1's algorithms are one job each, so rows that differ in a SOaN part share the other two.
_LOCAL = LOCAL_CHOICES
_SOAN = tuple(SOAN_CHOICES.values())
CHOICES_OF_JOB = {"classical": ("kick_mm_s", "command_delay"),
                  "fig11": ("stabilization_dy_mm", "stabilization_vy0_mm_s", "kick_mm_s", "command_delay"),
                  "fig12": ("conveying_step_mm", "command_delay"),
                  "table1:q": _LOCAL, "table1:hysteretic": _LOCAL, "table1:soan": _LOCAL + _SOAN}


def _job_key(row: StudyRow, kind: str) -> tuple:
    family = kind.split(":")[0]
    return (kind, tuple(sorted(row.parameters.items())),
            tuple((c, row.choices[c]) for c in CHOICES_OF_JOB[kind]),
            tuple((k, row.choices[k]) for k, jobs in LEARNER_VARY.items() if family in jobs and k in row.choices
                  and (k != "beta" or kind == "table1:hysteretic")))


def _hyper(choices: dict, job: str) -> dict:
    """The learner hyper-parameters a row sets (``--vary``) that the learners of ``job`` have."""
    return {k: float(choices[k]) for k, jobs in LEARNER_VARY.items() if job in jobs and k in choices}


def _work(rows: list[StudyRow], seeds: list[int], budget: StudyBudget, claims=tuple(CLAIMS)) -> list[Job]:
    """Every job (:class:`~co_sim.runs.executor.Job`: key, fn, args) the ``claims`` need, the longest first; rows
    that agree on what a job depends on (:data:`CHOICES_OF_JOB`) share it."""
    kinds = {JOB_OF_CLAIM[c] for c in claims}
    work, seen = [], set()

    def add(row, kind, items):
        key = _job_key(row, kind)
        if key not in seen:
            seen.add(key)
            work.extend(items(key))

    for row in rows:
        r = row.in_force()
        if "fig12" in kinds:
            add(row, "fig12", lambda k: [Job(k, job_learned, ("conveying", r, seeds, budget.conveying_trials))])
        if "table1" in kinds:
            for algo in ("q", "hysteretic", "soan"):
                add(row, f"table1:{algo}", lambda k, algo=algo: [
                    Job((k, s), job_table1, (r, s, budget.local_runs, budget.local_episodes, algo,
                                             budget.local_eval))
                    for s in seeds])
        if "fig11" in kinds:
            add(row, "fig11", lambda k: [Job(k, job_learned, ("stabilization", r, seeds,
                                                              budget.stabilization_trials))])
        if "classical" in kinds:
            add(row, "classical", lambda k: [Job((k, s), job_classical, (r, s)) for s in seeds])
    return work


def _run(work: list[Job], jobs: int | None, scheduler: str | None, progress: bool,
         connect_timeout: float = 10.0) -> dict:
    """Every job of ``work`` on the executor: {key: result}; a job that fails twice raises."""
    from co_sim.runs.executor import Executor
    from co_sim.runs.progress import progress_bar

    results = {}
    bar = progress_bar(len(work), "readings study jobs" + progress_note(default_path()), "job", enabled=progress)
    try:
        with Executor(jobs, len(work), scheduler, connect_timeout) as ex:
            for outcome in ex.run(work, retries=1):
                if outcome.retried:
                    continue
                if not outcome.ok:
                    raise outcome.error
                results[outcome.job.key] = outcome.value
                if bar is not None:
                    bar.update()
    finally:
        if bar is not None:
            bar.close()
    return results


def _per_seed(rows, seeds, results) -> dict:
    """row label -> seed -> every number of that seed (the jobs' results joined)."""
    out = {}
    for r in rows:
        def got(kind, s=None):
            k = _job_key(r, kind)
            return results.get((k, s), {}) if s is not None else results.get(k, {})
        out[r.label] = {}
        for s in seeds:
            runs = {a: got(f"table1:{a}", s).get("table1_runs", {}).get(a) for a in ("q", "hysteretic", "soan")}
            runs = {a: v for a, v in runs.items() if v is not None}
            t1 = table1_numbers(runs)
            compact = {a: [{"success_pct": 100.0 * float(np.mean(x["success"])),
                            "greedy_pct": 100.0 * float(np.mean(x["greedy_success"])),
                            "last100_pct": 100.0 * float(np.mean(x["success"][-100:])),
                            "diagnostics": x["diagnostics"]} for x in v] for a, v in runs.items()}
            out[r.label][s] = {**got("classical", s), **({"table1": t1, "table1_runs": compact} if t1 else {}),
                               **got("fig11").get(s, {}), **got("fig12").get(s, {})}
    return out


PER_SEED_COLUMNS = ["row", "reading", "K_m", "seed", "fig6_range_mm", "fig6_two_phases", "fig6_other_position",
                    "fig8_conveyed", "fig11_settling_s", "fig11_settling_rho_s", "fig11_recovery_max_s",
                    "fig11_recovery_max_rho_s", "fig11_range_mm", "fig11_offset_mm", "fig11_left",
                    "fig12_conveyed", "table1_q_pct", "table1_hysteretic_pct", "table1_soan_pct",
                    "table1_soan_std", "fig15_last100_pct", "dvf_conveyed", "dvf_settling_s",
                    "greedy_q_pct", "greedy_hysteretic_pct", "greedy_soan_pct", "last100_q_pct",
                    "last100_hysteretic_pct", "last100_soan_pct", "soan_F_p10", "soan_F_p50", "soan_F_below_half",
                    "soan_gap_mean", "soan_e_differs_share", "soan_decisions_per_period", "soan_self_transition_share",
                    "q_decisions_per_period", "q_self_transition_share"]


#: the type of each per_seed column in per_seed.parquet
PER_SEED_TYPES = {c: "float64" for c in PER_SEED_COLUMNS} | {
    "row": "string", "reading": "string", "seed": "int64", "fig6_two_phases": "bool", "fig6_other_position": "bool",
    "fig11_left": "bool", "fig8_conveyed": "int64", "fig12_conveyed": "int64", "dvf_conveyed": "int64"}


def _flat(row: StudyRow, seed: int, n: dict) -> list:
    """The per_seed.csv line of one seed (empty cells for the jobs ``--claims`` left out)."""
    f6, f11, t1 = n.get("fig6", {}), n.get("fig11", {}), n.get("table1", {"mean": {}, "std": {}})
    greedy, last, diag = t1.get("greedy_median", {}), t1.get("last100_median", {}), t1.get("diagnostics", {})
    sd, qd = diag.get("soan", {}), diag.get("q", {})
    return [row.label, row.reading, row.K, seed, f6.get("range_last_s"), f6.get("two_phases"),
            f6.get("other_position"), n.get("fig8_conveyed"), f11.get("settling_time"), f11.get("settling_time_rho"),
            f11.get("recovery_max"), f11.get("recovery_max_rho"), f11.get("oscillation_range"), f11.get("offset"),
            f11.get("left_area"), n.get("fig12_conveyed"), t1["mean"].get("q"), t1["mean"].get("hysteretic"),
            t1["mean"].get("soan"), t1["std"].get("soan"), t1.get("fig15_last_pct"), n.get("dvf_conveyed"),
            n.get("dvf_settling"), greedy.get("q"), greedy.get("hysteretic"), greedy.get("soan"), last.get("q"),
            last.get("hysteretic"), last.get("soan"), sd.get("F_p10"), sd.get("F_p50"), sd.get("F_below_half"),
            sd.get("gap_mean"), sd.get("e_differs_share"), sd.get("decisions_per_period"),
            sd.get("self_transition_share"), qd.get("decisions_per_period"), qd.get("self_transition_share")]


def _cell(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "never" if math.isinf(v) else f"{v:.4g}"
    return str(v)


def render_claims(rows: list[StudyRow], table: list[dict], per_row: dict, budget: StudyBudget, seeds) -> str:
    """``claims.md``: the claims x rows table of passing seeds, then the medians behind each claim."""
    labels = [r.label for r in rows]
    lines = [f"# The paper's claims under each reading ({budget.name} budget: stabilization "
             f"{budget.stabilization_trials} trials, conveying {budget.conveying_trials}, table 1 "
             f"{budget.local_runs} x {budget.local_episodes}; "
             f"seeds {', '.join(map(str, seeds))})", "",
             "Each cell: training seeds meeting the claim's criterion / seeds.", "",
             "| claim | criterion | " + " | ".join(labels) + " |", "|---|---|" + "---|" * len(labels)]
    for line in table:
        lines.append(f"| {line['claim']} | {CLAIMS[line['claim']]} | "
                     + " | ".join(f"{line[label][0]}/{line[label][1]}" for label in labels) + " |")

    def med(label, get):
        v = []
        for n in per_row[label].values():
            try:
                v.append(get(n))
            except KeyError:  # a job --claims left out
                pass
        v = [x for x in v if x is not None and not (isinstance(x, float) and math.isnan(x))]
        return _cell(float(np.median(v))) if v else "-"

    quantities = [
        ("figure 6: range over the last second (mm)", lambda n: n["fig6"]["range_last_s"]),
        ("figure 8: speeds conveyed (of 5)", lambda n: float(n["fig8_conveyed"])),
        ("figure 11: settling +/- 0.1 mm (s)", lambda n: n["fig11"]["settling_time"]),
        ("figure 11: settling +/- rho (s)", lambda n: n["fig11"]["settling_time_rho"]),
        ("figure 11: slowest recovery +/- 0.1 mm (s)", lambda n: n["fig11"]["recovery_max"]),
        ("figure 11: slowest recovery +/- rho (s)", lambda n: n["fig11"]["recovery_max_rho"]),
        ("figure 11: range over the last second (mm)", lambda n: n["fig11"]["oscillation_range"]),
        ("figure 11: hold offset, mean y - y_g in absolute value (mm)", lambda n: n["fig11"]["offset"]),
        ("figure 12: speeds conveyed (of 5)", lambda n: float(n["fig12_conveyed"])),
        ("table 1: SOaN mean (%)", lambda n: n["table1"]["mean"]["soan"]),
        ("table 1: SOaN std over runs (%)", lambda n: n["table1"]["std"]["soan"]),
        ("table 1: Q-learning mean (%)", lambda n: n["table1"]["mean"]["q"]),
        ("table 1: hysteretic mean (%)", lambda n: n["table1"]["mean"]["hysteretic"]),
        ("figure 15: SOaN run 0, last 100 episodes (%)", lambda n: n["table1"]["fig15_last_pct"]),
        ("table 1: last 100 episodes, SOaN, median of runs (%)", lambda n: n["table1"]["last100_median"]["soan"]),
        ("table 1: last 100 episodes, Q-learning (%)", lambda n: n["table1"]["last100_median"]["q"]),
        ("table 1: last 100 episodes, hysteretic (%)", lambda n: n["table1"]["last100_median"]["hysteretic"]),
        ("final greedy policy, SOaN, median of runs (%)", lambda n: n["table1"]["greedy_median"]["soan"]),
        ("final greedy policy, Q-learning (%)", lambda n: n["table1"]["greedy_median"]["q"]),
        ("final greedy policy, hysteretic (%)", lambda n: n["table1"]["greedy_median"]["hysteretic"]),
        ("SOaN: F over visited pairs, 10th percentile (last block)",
         lambda n: n["table1"]["diagnostics"]["soan"]["F_p10"]),
        ("SOaN: share of visited pairs with F < 0.5", lambda n: n["table1"]["diagnostics"]["soan"]["F_below_half"]),
        ("SOaN: optimism gap Qmax - Q, mean", lambda n: n["table1"]["diagnostics"]["soan"]["gap_mean"]),
        ("SOaN: decisions whose greedy action on E differs from Q's",
         lambda n: n["table1"]["diagnostics"]["soan"]["e_differs_share"]),
        ("SOaN: agents deciding per period", lambda n: n["table1"]["diagnostics"]["soan"]["decisions_per_period"]),
        ("SOaN: updates without a change of observation",
         lambda n: n["table1"]["diagnostics"]["soan"]["self_transition_share"]),
        ("dynamic VF: speeds conveyed (of 5)", lambda n: float(n["dvf_conveyed"])),
        ("dynamic VF: settling +/- 0.1 mm (s)", lambda n: n["dvf_settling"]),
    ]
    lines += ["", "## Medians over the seeds", "", "| quantity | " + " | ".join(labels) + " |",
              "|---|" + "---|" * len(labels)]
    for name, get in quantities:
        cells = [med(lab, get) for lab in labels]
        if any(c != "-" for c in cells):
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "## Readings", ""]
    for r in rows:
        changed = {k: v for k, v in r.choices.items() if k in CHOICES and v != CHOICES[k].default}
        learners = {k: v for k, v in r.choices.items() if k in LEARNER_VARY}
        lines.append(f"- `{r.label}`: reading `{r.reading}`, FMU parameters "
                     + ", ".join(f"{k} = {v:g}" for k, v in sorted(r.parameters.items()))
                     + (("; choices " + ", ".join(f"{k} = {v}" for k, v in sorted(changed.items()))) if changed else
                        "; choices at their defaults")
                     + ("; learners' " + ", ".join(f"{k} = {v:g}" for k, v in sorted(learners.items()))
                        if learners else ""))
    return "\n".join(lines) + "\n"


def _plot(rows: list[StudyRow], table: list[dict], path: Path) -> None:
    from .plots import pyplot, save_figure

    grid = [r for r in rows if r.label.startswith("K = ")]
    if not grid:
        return
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ks = [r.K for r in grid]
    for j, line in enumerate(table):
        frac = [line[r.label][0] / max(line[r.label][1], 1) for r in grid]
        ax.plot(ks, np.asarray(frac) + 0.012 * (j - 3), "o-", label=line["claim"])
    ax.set_xscale("log")
    ax.set(xlabel="viscosity coefficient K (m); appendix A's 2.75 read in mm at the left, in m at the right",
           ylabel="fraction of training seeds meeting the claim", ylim=(-0.08, 1.08),
           title="The paper's claims against K (weak-damping's other choices)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def _write_tables(stage: Path, rows: list[StudyRow], table: list[dict], per_row: dict, seed_list: list[int],
                  formats: tuple) -> None:
    """claims.csv and per_seed.csv (and their parquet twins when asked) into ``stage``."""
    with open(stage / "claims.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["claim", "criterion", *(r.label for r in rows)])
        for line in table:
            w.writerow([line["claim"], CLAIMS[line["claim"]],
                        *(f"{line[r.label][0]}/{line[r.label][1]}" for r in rows)])
    with open(stage / "per_seed.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(PER_SEED_COLUMNS)
        for r in rows:
            for s in seed_list:
                w.writerow([_cell(v) if isinstance(v, bool) else v for v in _flat(r, s, per_row[r.label][s])])
    if "parquet" in formats:
        from co_sim.runs.outputs import write_parquet

        lines = [dict(zip(PER_SEED_COLUMNS, _flat(r, s, per_row[r.label][s]))) for r in rows for s in seed_list]
        write_parquet(stage / "per_seed.parquet", lines, PER_SEED_COLUMNS, PER_SEED_TYPES)
        long = [{"claim": line["claim"], "criterion": CLAIMS[line["claim"]], "row": r.label,
                 "passing_seeds": line[r.label][0], "seeds": line[r.label][1]} for line in table for r in rows]
        write_parquet(stage / "claims.parquet", long, list(long[0]) if long else ["claim"],
                      {"claim": "string", "criterion": "string", "row": "string", "passing_seeds": "int64",
                       "seeds": "int64"})


def _summary(rows: list[StudyRow], table: list[dict], per_row: dict, budget: StudyBudget, seed_list: list[int],
             wall: float) -> dict:
    """What summary.json holds: the budget, the seeds, each row's reading and settings, the claims, the numbers."""
    summary = {"budget": budget.__dict__, "seeds": seed_list, "airjet_version": airjet_ctrl.__version__,
               "wall_s": wall,
               "rows": [{"label": r.label, "reading": record(READINGS[r.reading], r.parameters) | {
                   "choices": {k: v for k, v in r.choices.items() if k in CHOICES}}, "K": r.K,
                   "learner_settings": {k: v for k, v in r.choices.items() if k in LEARNER_VARY}}
                        for r in rows],
               "claims": {line["claim"]: {r.label: list(line[r.label]) for r in rows} for line in table},
               "per_seed": {r.label: {str(s): dict(n) for s, n in per_row[r.label].items()}
                            for r in rows}}
    return summary


def study(out: Path, *, seeds: int = 5, budget: StudyBudget = STUDY_FULL, readings: list[str] | None = None,
          k_grid=K_GRID, jobs: int | None = None, scheduler: str | None = None, progress: bool = True,
          first_seed: int = 1, vary: dict | None = None, claims=None, formats: tuple = ("csv",),
          cross: bool = False, choices: dict | None = None, connect_timeout: float = 10.0) -> dict:
    """Run the study and write its tables, figure and summary into ``out`` (all together, at the end).

    Parameters
    ----------
    seeds : int
        Training seeds per row (``first_seed`` .. ``first_seed + seeds - 1``).
    budget : StudyBudget
        Trial counts (:data:`STUDY_FULL`: the paper's).
    readings : list of str, optional
        Readings as columns (default all of :data:`co_sim.studies.readings.READINGS`).
    k_grid : sequence of float
        K values (m) of the grid (default :data:`K_GRID`, 8 values); empty for none.
    jobs, scheduler, connect_timeout
        Worker processes, or a Dask scheduler's address and the seconds to wait for it (as ``airjet sweep``;
        :class:`~co_sim.runs.executor.Executor`).
    vary : dict, optional
        {choice: [values]}: each reading also with each value (:func:`parse_vary`).
    cross : bool
        The readings with every combination of ``vary``'s values instead (``--cross``).
    choices : dict, optional
        Open choices set on every row (``--choice``, :func:`co_sim.studies.readings.parse_choices`).
    claims : list of str, optional
        Only these claims (and only the runs they need); default all of :data:`CLAIMS`.
    formats : tuple of str
        ``("csv", "parquet")``: also ``claims.parquet`` (one row per claim and row: passing seeds,
        seeds) and ``per_seed.parquet`` (per_seed.csv's columns, typed: :data:`PER_SEED_TYPES`).
    """
    from co_sim.runs.lifecycle import OutputFolder, graceful_stop
    from co_sim.runs.outputs import write_json

    if not (isinstance(seeds, int) and 1 <= seeds <= 100):
        raise InputError(f"--seeds {seeds}: expected 1 to 100 training seeds")
    rows = study_rows(readings, k_grid, vary, cross, choices)
    claims = list(CLAIMS) if claims is None else list(claims)
    for c in claims:
        if c not in CLAIMS:
            raise InputError(f"--claims {c!r}: expected names among {', '.join(CLAIMS)}")
    seed_list = list(range(first_seed, first_seed + seeds))
    t0 = time.perf_counter()
    with graceful_stop(), OutputFolder(out, "readings") as folder:
        results = _run(_work(rows, seed_list, budget, claims), jobs, scheduler, progress, connect_timeout)
        per_row = _per_seed(rows, seed_list, results)
        table = claims_table(rows, per_row, claims)
        stage = folder.stage
        (stage / "claims.md").write_text(render_claims(rows, table, per_row, budget, seed_list))
        _write_tables(stage, rows, table, per_row, seed_list, formats)
        _plot(rows, table, stage / "claims_vs_K.png")
        summary = _summary(rows, table, per_row, budget, seed_list, time.perf_counter() - t0)
        write_json(stage / "summary.json", summary)
        folder.commit()
    return summary
