"""Training of the semi-decentralized learners through the co-simulation master.

``train`` runs the paper's learning experiments (sections 4.5 and 4.6): episode k draws its
start, its failure seed and every exploratory choice from the episode key
``episode_key(seed, k)`` alone (:mod:`airjet_ctrl.randomness`), and the only state carried
from one episode to the next is the agents' tables.  A checkpoint (the tables, the history
and the settings, with a checksum) is written atomically every ``checkpoint_every``
episodes; resuming from it therefore ends with the same tables as an uninterrupted run.

``train_batch`` trains several seeds of one setting together, in lockstep on R plant
instances (:class:`~co_sim.core.batch.BatchSimulation`); each seed's tables, history and
checkpoints are exactly those of its training alone (``train`` is the batch of one).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from airjet_ctrl import N_ACTIONS, actions_of_valves
from airjet_ctrl.controller import COMMAND_DELAYS
from airjet_ctrl.errors import InputError
from airjet_ctrl.learners import HystereticQ, LearnerConfig, QLearners, SOaN, field_bias
from airjet_ctrl.local import N_LOCAL_OBS, OptionsController
from airjet_ctrl.randomness import episode_key
from airjet_ctrl.readers import finite_number
from airjet_ctrl.tabular import LEARNERS, PolicyFileError, TabularController
from co_sim.core.batch import BatchSimulation
from co_sim.core.learner_path import progress_note, put_on_path
from co_sim.core.tasks import TASKS, Task

from .aggregate import recent_mean, success_percent
from .readings import Reading, choices_of, default_reading, numerics_of

__all__ = ["TrainConfig", "make_learning_controller", "make_local_controller", "ALGORITHMS", "HYSTERETIC_BETA",
           "SOAN_CHOICES", "LOCAL_CHOICES", "soan_options", "train", "train_batch", "TrainResult"]


#: the most learning episodes of one training: the history is kept in memory and a checkpoint
#: holds it; 10^6 episodes are days of computing (the paper trains 300 or 1000)
MAX_TRIALS = 1_000_000


@dataclass(frozen=True)
class TrainConfig:
    """Settings of a training run (defaults: the paper's, per task, by :meth:`paper`)."""

    task: str
    """``stabilization`` or ``conveying``."""
    algo: str
    """``q`` (Q-learning, eq. 10) or ``qlambda`` (Watkins's Q(lambda), eq. 11)."""
    trials: int
    """Number of learning episodes."""
    seed: int = 1
    """Seed of every random draw of the run."""
    alpha: float = 0.1
    gamma: float = 0.9
    epsilon: float = 0.01
    lam: float = 0.0
    trace_threshold: float = 1e-3
    """Q(lambda)'s sparse traces: dropped below this (:class:`airjet_ctrl.learners.LearnerConfig`)."""
    bias: float = 0.0
    """Transient bias (initial Q of the vector field's action); 0: learn from scratch."""
    tiling_step_mm: float = 0.6
    """Half range of the tiling's displacement axes, mm per period (the reading's ``stabilization_dy_mm`` or
    ``conveying_step_mm``, :data:`co_sim.studies.readings.CHOICES`)."""
    checkpoint_every: int = 50
    """Episodes between checkpoints."""

    @classmethod
    def paper(cls, task: str, algo: str | None = None, trials: int | None = None, seed: int = 1, **kw) -> TrainConfig:
        """The paper's settings (:attr:`~co_sim.core.tasks.Task.paper_training`): stabilization Q-learning 300
        trials; conveying Q(0.7) 1000 trials with bias.  ``algo`` other than the paper's: Q-learning without
        traces, Q(lambda) with lambda 0.7."""
        known = [t.name for t in TASKS.values() if t.paper_training is not None]
        paper = TASKS[task].paper_training if task in TASKS else None
        if paper is None:
            raise InputError(f"train: task must be one of {', '.join(map(repr, known))}, got {task!r}")
        base = dict(paper)
        if algo is not None and algo != base["algo"]:
            base["algo"] = algo
            base["lam"] = 0.0 if algo == "q" else 0.7
        if trials is not None:
            base["trials"] = trials
        base.update(kw)
        return cls(task=task, seed=seed, **base)

    def learner_config(self) -> LearnerConfig:
        return LearnerConfig(alpha=self.alpha, gamma=self.gamma, epsilon=self.epsilon, lam=self.lam,
                             trace_threshold=self.trace_threshold)

    def check(self) -> None:
        if self.algo not in LEARNERS:
            raise InputError(f"--algo {self.algo!r}: expected one of {', '.join(LEARNERS)}")
        if self.trials < 1:
            raise InputError(f"--trials {self.trials}: expected a positive number of episodes")
        if self.trials > MAX_TRIALS:
            raise InputError(f"--trials {self.trials}: at most {MAX_TRIALS} episodes (the paper trains 300 or 1000)")
        if self.checkpoint_every < 1:
            raise InputError(f"--checkpoint-every {self.checkpoint_every}: expected a positive number")
        if not 0.0 < self.tiling_step_mm < float("inf"):
            raise InputError(f"tiling_step_mm {self.tiling_step_mm}: expected a positive number of mm (the "
                             "displacement axes' half range)")
        self.learner_config()  # checks the hyper-parameters


#: algorithm -> (label, factory(n_agents, config, n_runs=1))
ALGORITHMS = {
    "q": ("Q-learning", lambda n, cfg, n_runs=1: QLearners(n, N_LOCAL_OBS, N_ACTIONS, cfg, n_runs=n_runs)),
    "hysteretic": ("Hysteretic Q-learning",
                   lambda n, cfg, n_runs=1, beta=None: HystereticQ(n, N_LOCAL_OBS, N_ACTIONS, cfg,
                                                                  beta=HYSTERETIC_BETA if beta is None else beta,
                                                                  n_runs=n_runs)),
    "soan": ("SOaN", lambda n, cfg, n_runs=1, **rule: SOaN(n, N_LOCAL_OBS, N_ACTIONS, cfg, n_runs=n_runs, **rule)),
}
#: hysteretic Q-learning's rate of the decreases (the paper's reference [13] and this project's default)
HYSTERETIC_BETA = 0.01
CONFIG = LearnerConfig(alpha=0.1, gamma=0.9, epsilon=0.01)


#: SOaN's parts (:class:`airjet_ctrl.learners.SOaNRule`) and the reading's choices that set them
SOAN_CHOICES = {"alpha_f": "soan_alpha_f", "frequency": "soan_frequency", "target": "soan_bootstrap",
                "new_max": "soan_new_max", "evaluation": "soan_evaluation", "swing_threshold": "soan_swing_threshold",
                "option": "soan_option", "f0": "soan_f0", "qmax_init": "soan_qmax_init", "tol": "soan_tol"}
#: the choices every fully decentralized learner's runs depend on (besides its own)
LOCAL_CHOICES = ("decision_rule", "command_delay")


def soan_options(choices: dict | None) -> dict:
    """SOaN's parts (:class:`~airjet_ctrl.learners.SOaNRule` keyword arguments) from a reading's choices
    (:data:`SOAN_CHOICES`; the defaults for None)."""
    ch = choices_of({"choices": choices})
    return {part: ch[name] for part, name in SOAN_CHOICES.items()}


def make_local_controller(algo: str, layout, config: LearnerConfig = CONFIG, n_runs: int = 1,
                          choices: dict | None = None, beta: float | None = None,
                          diagnostics: bool = False, path: str | None = None) -> OptionsController:
    """One agent per nozzle on its five detectors, learning with ``algo`` (``n_runs`` runs in a batch).

    ``choices``: the reading's open choices (SOaN's parts, :func:`soan_options`; the decision
    rule of every learner; the command delay, recorded); ``beta``: hysteretic Q-learning's rate
    of the decreases (default 0.01, the paper's reference [13]); ``diagnostics``: the
    controller's counts (:meth:`~airjet_ctrl.local.OptionsController.take_counts`); ``path``: the learner
    path (:func:`co_sim.core.learner_path.put_on_path`; the one that ran is ``meta["learner_path"]``)."""
    if algo not in ALGORITHMS:
        raise InputError(f"unknown algorithm {algo!r}: expected one of {', '.join(ALGORITHMS)}")
    ch = choices_of({"choices": choices})
    kw = soan_options(choices) if algo == "soan" else {}
    if beta is not None:
        if algo != "hysteretic":
            raise InputError(f"beta = {beta!r}: a setting of hysteretic Q-learning, not of {algo!r}")
        kw["beta"] = float(beta)
    label = "soan" if algo == "soan" else "hysteretic"
    ctl = OptionsController(ALGORITHMS[algo][1](layout.n_nozzles, config, n_runs, **kw), layout,
                            decide=ch["decision_rule"], diagnostics=diagnostics,
                            meta={"algo": algo, **({label: kw} if kw else {}), "decision_rule": ch["decision_rule"],
                                  "command_delay": int(ch["command_delay"])})
    ctl.meta["learner_path"] = put_on_path(ctl, path)
    return ctl


def make_learning_controller(cfg: TrainConfig, sim, n_runs: int = 1, path: str | None = None) -> TabularController:
    """The agents of the task: the strip's 10 columns (state y) or the surface's 96 nozzles (state x, y).

    ``sim``: anything with the task's ``layout`` (a Simulation or a BatchSimulation);
    ``n_runs``: the batch size (every run starts from the same tables); ``path``: the learner path
    (:func:`co_sim.core.learner_path.put_on_path`; the one that ran is ``meta["learner_path"]``).
    """
    lay, task = sim.layout, TASKS[cfg.task]
    tiling, agents, features = task.learning_tiling(lay, cfg.tiling_step_mm)
    q0 = None
    if cfg.bias > 0:  # the transient bias towards the task's static field (the paper's conveying)
        q0 = field_bias(actions_of_valves(task.static_field(lay)), tiling.n_states, N_ACTIONS, cfg.bias)
    n_agents = int(agents.max()) + 1
    learners = LEARNERS[cfg.algo](n_agents, tiling.n_states, N_ACTIONS, cfg.learner_config(), q0, n_runs=n_runs)
    ctl = TabularController(learners, tiling, agents, features,
                            meta={"task": cfg.task, "layout": lay.name, "train_config": asdict(cfg)})
    ctl.meta["learner_path"] = put_on_path(ctl, path)
    return ctl


@dataclass
class TrainResult:
    controller: TabularController
    history: dict
    wall_seconds: float
    steps: int


def _write_checkpoint(path: Path, ctl: TabularController, cfg: TrainConfig, episode: int, history: dict,
                      run: int = 0, parameters: dict | None = None, command_delay: int = 0) -> None:
    """Atomically, through a temporary name unique to this process (two trainings never share one)."""
    _save_atomic(ctl, path, run=run, train_config=asdict(cfg), checkpoint_episode=episode,
                 fmu_parameters=dict(parameters or {}), command_delay=int(command_delay),
                 history={k: list(map(float, v)) for k, v in history.items()})


def _save_atomic(ctl: TabularController, path: Path, run: int = 0, **meta) -> None:
    from co_sim.runs.lifecycle import unique_temp

    tmp = unique_temp(path)
    try:
        ctl.save(tmp, run=run, **meta)
        tmp.replace(path)
    finally:
        for left in (tmp, tmp.with_name(tmp.name + ".part")):
            left.unlink(missing_ok=True)


#: what a training's history records, one value per episode: its return, its periods, its success (0 or 1; nan
#: where the task does not judge an episode)
HISTORY = ("return", "steps", "success")


def read_checkpoint(path: Path, cfg: TrainConfig | None = None, *, parameters: dict | None = None,
                    command_delay: int | None = None) -> tuple[TabularController, int, dict]:
    """A checkpoint of :func:`train` checked whole: (its controller, the episodes it holds, their history).

    The checks: a policy file (:func:`airjet_ctrl.policies.load_policy`'s), that records a checkpoint
    (``checkpoint_episode``, a whole number in [0, the trials]), a history of that many numbers per
    series, its training settings, FMU parameters and ``command_delay`` of the right types, and, when
    given, equal to ``cfg``, ``parameters`` and ``command_delay`` (the run it is to resume).

    Raises
    ------
    PolicyFileError
        The message names the file and the field.
    """
    from airjet_ctrl.policies import load_policy
    from co_sim.core.tasks import REWARD_BOUNDS

    saved = load_policy(path, task=None if cfg is None else cfg.task, learning=True, reward_bound=REWARD_BOUNDS)
    if not isinstance(saved, TabularController):
        raise PolicyFileError(f"{path}: a fully decentralized policy, not a checkpoint of airjet train")
    meta = saved.meta
    theirs = meta.get("train_config")
    if "checkpoint_episode" not in meta:  # a policy file copied in as a checkpoint: no episode count, no history
        raise PolicyFileError(f"{path}: a policy file, not a checkpoint (it records no checkpoint_episode); "
                              "train writes its checkpoint as DIR/checkpoint.npz: run without --resume")
    if not isinstance(theirs, dict) or set(theirs) - {f.name for f in dataclasses.fields(TrainConfig)}:
        raise PolicyFileError(f"{path}: train_config: expected the record of airjet train's settings, got "
                              f"{str(theirs)[:60]}")
    # a checkpoint written before TrainConfig had trace_threshold used its default
    theirs = {"trace_threshold": TrainConfig.trace_threshold, **theirs}
    trials = theirs.get("trials")
    episode = meta["checkpoint_episode"]
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 0:
        raise PolicyFileError(f"{path}: train_config trials = {trials!r}: expected a whole number >= 0")
    if isinstance(episode, bool) or not isinstance(episode, int) or not 0 <= episode <= trials:
        raise PolicyFileError(f"{path}: checkpoint_episode = {episode!r}: expected a whole number in "
                              f"[0, {trials}] (the trials)")
    history = meta.get("history", {})
    if not isinstance(history, dict) or set(history) != set(HISTORY) or any(
            not isinstance(v, list) or len(v) != episode
            or not all(finite_number(x) or (isinstance(x, float) and math.isnan(x)) for x in v)
            for v in history.values()):
        raise PolicyFileError(f"{path}: history: expected {', '.join(HISTORY)}: lists of {episode} numbers (finite, "
                              "or nan where an episode is not judged), one per episode trained")
    theirs_p = meta.get("fmu_parameters", {})
    if not isinstance(theirs_p, dict) or not all(finite_number(v) for v in theirs_p.values()):
        raise PolicyFileError(f"{path}: fmu_parameters: expected a table of parameter values, got {str(theirs_p)[:60]}")
    theirs_d = meta.get("command_delay", 0)  # a checkpoint written before the choice: AirJet's loop
    if theirs_d not in COMMAND_DELAYS or isinstance(theirs_d, bool):
        raise PolicyFileError(f"{path}: command_delay = {theirs_d!r}: expected one of {COMMAND_DELAYS} periods")
    if parameters is not None and numerics_of(theirs_p) != numerics_of(parameters):
        raise PolicyFileError(f"{path}: checkpoint trained under numerics {numerics_of(theirs_p)}, not "
                              f"{numerics_of(parameters)}; resume with --choice numerics={numerics_of(theirs_p)}")
    if parameters is not None and theirs_p != dict(parameters):
        raise PolicyFileError(f"{path}: checkpoint of other FMU parameters ({theirs_p} vs {dict(parameters)}); "
                              "resume with the same --reading and --param")
    if command_delay is not None and theirs_d != int(command_delay):
        raise PolicyFileError(f"{path}: checkpoint trained with command_delay = {theirs_d}, not {command_delay}; "
                              f"resume with --choice command_delay={theirs_d}")
    if cfg is not None and theirs != asdict(cfg):
        diff = sorted(k for k in set(theirs) | set(asdict(cfg)) if theirs.get(k) != asdict(cfg).get(k))
        raise PolicyFileError(f"{path}: checkpoint of other settings ({', '.join(diff)} differ); "
                              "run without --resume or with the same settings")
    return saved, episode, {k: list(v) for k, v in history.items()}


def why_refused_checkpoint(path: Path, cfg: TrainConfig | None = None, *, parameters: dict | None = None,
                           command_delay: int | None = None) -> str | None:
    """Why :func:`read_checkpoint` refuses ``path`` (for the run of ``cfg``, ``parameters``, ``command_delay``
    when given), or None if it accepts it."""
    from airjet_ctrl.readers import refusal

    return refusal(read_checkpoint, path, cfg, parameters=parameters, command_delay=command_delay)


def _load_checkpoint(path: Path, cfg: TrainConfig, ctl: TabularController, run: int = 0,
                     parameters: dict | None = None, command_delay: int = 0) -> tuple[int, dict]:
    """Run ``run`` of ``ctl`` from the checkpoint at ``path`` (:func:`read_checkpoint`): the episodes and history."""
    saved, episode, history = read_checkpoint(path, cfg, parameters=dict(parameters or {}),
                                              command_delay=command_delay)
    if not np.array_equal(saved.agent_of_nozzle, ctl.agent_of_nozzle):
        raise PolicyFileError(f"{path}: its agents are not the ones this training maps the nozzles to "
                              "(another layout or tiling)")
    ctl.learners.load_state_dict(saved.learners.state_dict(), run=run)
    return episode, history


def train(task: Task, cfg: TrainConfig, out: Path, *, resume: bool = False, progress: bool = True,
          final: Path | None = None, reading: Reading | None = None) -> TrainResult:
    """Train the task's agents for ``cfg.trials`` episodes; write the policy, the checkpoint and the history.

    The checkpoint goes to ``out``; the policy and the history to ``final`` (default ``out``;
    ``airjet train`` passes its staging folder).  On SIGINT / SIGTERM the
    :class:`~co_sim.runs.lifecycle.Interrupted` raised says which episode the checkpoint holds.
    """
    return train_batch(task, [cfg], [out], resume=resume, progress=progress,
                       finals=None if final is None else [final], reading=reading)[0]


def train_batch(task: Task, cfgs: list[TrainConfig], outs: list[Path], *, resume: bool = False,
                progress: bool = True, finals: list[Path] | None = None,
                reading: Reading | None = None) -> list[TrainResult]:
    """Train several seeds of one setting in one batch; as :func:`train` for each (``outs[r]``, ``finals[r]``).

    ``reading``: the reading in force (:class:`co_sim.studies.readings.Reading`; the default reading when
    None): its FMU parameters go to the plants, its ``command_delay`` sets the loop's timing
    (:class:`co_sim.core.master.Simulation`), and its record is kept in each policy file, the parameters
    and the delay also in the checkpoints.

    The configurations may differ in their seed only.  Each run's result (tables, history,
    checkpoints, policy) is exactly its result alone.
    """
    from co_sim.runs.lifecycle import Interrupted

    _check_batch(cfgs, outs, finals)
    reading = reading or default_reading()
    parameters = reading.parameters_in_force
    R = len(cfgs)
    finals = list(outs) if finals is None else list(finals)
    ckpts = [Path(o) / "checkpoint.npz" for o in outs]
    for o in outs:
        Path(o).mkdir(parents=True, exist_ok=True)
    delay = reading.command_delay
    with BatchSimulation(task, R, parameters, command_delay=delay) as sim:
        log = _TrainingLog(cfgs, ckpts, make_learning_controller(cfgs[0], sim, n_runs=R), parameters, delay)
        if resume:
            log.resume()
        log.open_bar(progress)
        keys = [[episode_key(c.seed, k) for k in range(log.first[r], c.trials)] for r, c in enumerate(cfgs)]
        try:
            sim.run(log.ctl, keys, learn=True, on_episode=log.on_episode)
        except Interrupted as exc:
            log.close_bar()
            exc.detail = log.stop_detail()
            raise
        log.close_bar()
        wall = time.perf_counter() - log.t0
    log.ctl.learning = False
    return _write_results(log, finals, wall, reading)


def _check_batch(cfgs: list[TrainConfig], outs: list[Path], finals: list[Path] | None) -> None:
    """:func:`train_batch`'s arguments: one output (and final) folder per configuration, seeds the only difference."""
    if not cfgs or len(cfgs) != len(outs) or (finals is not None and len(finals) != len(cfgs)):
        raise InputError("train_batch: expected one output folder (and final folder) per configuration")
    for cfg in cfgs:
        cfg.check()
        if dataclasses.replace(cfg, seed=0) != dataclasses.replace(cfgs[0], seed=0):
            raise InputError("train_batch: the configurations of one batch may differ in their seed only")


class _TrainingLog:
    """What :func:`train_batch` keeps of each run while it learns: its history, its checkpoints, the progress bar.

    ``first[r]``: the episodes run r had done before (0, or its checkpoint's when resuming);
    ``saved_at[r]``: the episodes its checkpoint holds (None before the first).
    """

    def __init__(self, cfgs: list[TrainConfig], ckpts: list[Path], ctl: TabularController,
                 parameters: dict | None, delay: int) -> None:
        R = len(cfgs)
        self.cfgs, self.ckpts, self.ctl, self.parameters, self.delay = cfgs, ckpts, ctl, parameters, delay
        self.histories: list[dict] = [{k: [] for k in HISTORY} for _ in range(R)]
        self.first = [0] * R
        self.saved_at: list[int | None] = [None] * R
        self.bar = None
        self.t0 = 0.0
        self.steps = 0  # periods of this session, every run (for the bar's rate)
        self.recent: list[float] = []  # the bar's last 50 successes

    def resume(self) -> None:
        """Every run's tables and history from its checkpoint (a PolicyFileError when one is missing or differs)."""
        for r in range(len(self.cfgs)):
            if not self.ckpts[r].exists():
                raise PolicyFileError(f"--resume: no checkpoint at {self.ckpts[r]}")
            self.first[r], self.histories[r] = _load_checkpoint(self.ckpts[r], self.cfgs[r], self.ctl, r,
                                                                self.parameters, self.delay)
            self.saved_at[r] = self.first[r]

    def open_bar(self, progress: bool) -> None:
        """The progress bar (None when off) over every run's episodes; the wall clock starts."""
        from co_sim.runs.progress import progress_bar

        cfgs, R = self.cfgs, len(self.cfgs)
        total = sum(c.trials for c in cfgs)
        label = f"{cfgs[0].task} {cfgs[0].algo}" + (f" x {R} seeds" if R > 1 else "") + progress_note(self.ctl.path)
        self.bar = progress_bar(total, label, "ep", enabled=progress, initial=sum(self.first))
        self.t0 = time.perf_counter()

    def close_bar(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def on_episode(self, r: int, index: int, ep) -> None:
        """Run r's episode ``index`` of this session ended: its history, its checkpoint when due, the bar."""
        cfg = self.cfgs[r]
        k = self.first[r] + index
        h = self.histories[r]
        self.steps += ep.steps
        h["return"].append(ep.total_reward)
        h["steps"].append(ep.steps)
        h["success"].append(float(bool(ep.success)) if ep.success is not None else float("nan"))
        if (k + 1) % cfg.checkpoint_every == 0 or k + 1 == cfg.trials:
            from co_sim.runs.lifecycle import signals_held

            with signals_held():  # a signal now would leave a checkpoint the stop message does not name
                _write_checkpoint(self.ckpts[r], self.ctl, cfg, k + 1, h, r, self.parameters, self.delay)
                self.saved_at[r] = k + 1
        if self.bar is not None:
            self._show(h)

    def _show(self, h: dict) -> None:
        """The bar one episode on, with the last 50 episodes' mean return and success and the steps per second."""
        self.recent.append(h["success"][-1])
        del self.recent[:-50]
        post = {"return": f"{recent_mean(h['return'], 50):.1f}",
                "steps/s": f"{self.steps / max(time.perf_counter() - self.t0, 1e-9):.0f}"}
        pct = success_percent(self.recent)
        if pct is not None:
            post["success"] = f"{pct:.0f}%"
        self.bar.set_postfix(post, refresh=False)
        self.bar.update(1)

    def stop_detail(self) -> str:
        """The stop message of an interrupted training: per run, the episode it stopped in and what is saved."""
        R = len(self.cfgs)
        done = [len(h["return"]) for h in self.histories]  # episodes finished, checkpointed or not
        parts = []
        for r, c in enumerate(self.cfgs):
            where = f"seed {c.seed}: " if R > 1 else ""
            if self.saved_at[r]:
                parts.append(f"{where}training stopped in episode {done[r] + 1} of {c.trials}; {self.ckpts[r]} holds "
                             f"episodes 1 to {self.saved_at[r]}")
            else:
                parts.append(f"{where}training stopped in episode {done[r] + 1} of {c.trials}, before the first "
                             f"checkpoint (episode {min(c.checkpoint_every, c.trials)}); nothing saved")
        resumable = any(self.saved_at)
        return "; ".join(parts) + ("; run the same command with --resume to go on" if resumable else "")


def _write_results(log: _TrainingLog, finals: list[Path], wall: float, reading: Reading) -> list[TrainResult]:
    """Each run's policy and history into ``finals[r]``; its :class:`TrainResult` (``wall``: the batch's, s)."""
    results = []
    reading_rec, parameters = reading.record(), reading.parameters_in_force
    for r, cfg in enumerate(log.cfgs):
        h = log.histories[r]
        _save_atomic(log.ctl, Path(finals[r]) / "policy.npz", run=r, train_config=asdict(cfg), episodes=cfg.trials,
                     fmu_parameters=parameters, reading=reading_rec, command_delay=log.delay,
                     history={k: list(map(float, v)) for k, v in h.items()})
        _write_history(Path(finals[r]) / "history.csv", h)
        run_steps = int(sum(h["steps"][log.first[r]:]))  # the steps of this session
        results.append(TrainResult(log.ctl.run_controller(r), h, wall, run_steps))
    return results


def _write_history(path: Path, h: dict) -> None:
    """``history.csv``: episode, return, steps, success (empty for a task without one), atomically."""
    from co_sim.runs.lifecycle import unique_temp

    tmp = unique_temp(path)
    try:
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["episode", "return", "steps", "success"])
            for k, (ret, n, s) in enumerate(zip(h["return"], h["steps"], h["success"])):
                w.writerow([k + 1, f"{ret:.6g}", int(n), "" if np.isnan(s) else int(s)])
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
