"""``airjet sweep CONFIG --out DIR [--scheduler ADDRESS]``: grids of runs, locally or on a Dask cluster.

CONFIG is TOML.  Its ``[sweep]`` table gives the settings of every run; a list value is
swept, and the runs are the grid of all lists.  An optional ``[[run]]`` array of tables
adds explicit runs (each merged over ``[sweep]``'s scalars).  ``[[grid]]`` tables make
several grids in one file: each is merged over all of ``[sweep]`` (its lists included) and
may hold lists of its own, and the runs are then the union of those grids (``[sweep]``'s
grid is not run alone), e.g. SOaN over ``alpha_f`` and hysteretic Q-learning over ``beta``,
both over ``[sweep]``'s seeds (``examples/sweep_hyper.toml``).  Keys:

=================================  ===============================================================
``task``                           ``conveying-local`` (learners ``q``, ``hysteretic``, ``soan``) or
                                   ``stabilization`` / ``conveying`` (``q``, ``qlambda``, ``pvf``, ``dvf``)
``controller``                     as above
``episodes``                       learning episodes (ignored by pvf and dvf)
``seed``                           seed of every draw of the run
``alpha``, ``gamma``, ``epsilon``  learner hyper-parameters of every learner (defaults: the paper's)
``lam``, ``trace_threshold``       Watkins's Q(lambda) (``qlambda``): lambda in [0, 1], the sparse
                                   traces' cut in ]0, 1[
``bias``                           the conveying task's transient bias (``q``, ``qlambda``), in
                                   [0, 100]; 0 learns from scratch (default: the paper's, 1)
``beta``                           hysteretic Q-learning's rate of the decreases, in ]0, alpha]
``alpha_f``, ``soan_bootstrap``    SOaN's frequency rate, in [1e-4, 1], and its optimistic target,
                                   ``swung`` or ``optimistic`` (the reading's ``soan_alpha_f`` and
                                   ``soan_bootstrap``, :data:`co_sim.studies.readings.CHOICES`)
``reading``                        a reading of the paper's open choices (:mod:`co_sim.studies.readings`;
                                   default ``weak-damping``)
``fmu.NAME``                       FMU parameter NAME (SI) on top of the reading, e.g. ``fmu.K``
                                   (TOML: ``fmu.K = [2.75e-3, 0.275]``); checked against the FMU
``choice.NAME``                    an open choice of the reading (:data:`co_sim.studies.readings.CHOICES`),
                                   e.g. ``choice.kick_mm_s = [10, 20]``; checked against its range;
                                   SOaN's other parts (``choice.soan_frequency``, ...) apply to
                                   ``soan``, ``choice.decision_rule`` to the ``conveying-local``
                                   learners, ``choice.command_delay`` to every run
=================================  ===============================================================

A learner's key given to a run whose controller does not have it (``beta`` with ``soan``)
is refused, and so is a key given twice under two names (``alpha_f`` and
``choice.soan_alpha_f``): a run never ignores a setting silently.

Every run is a pure function of its settings, so the table is the same whichever executor
ran it.  A run that raises (or whose worker is lost) is tried once more; if it fails again
its row says so (``status``), it is never dropped.
"""

from __future__ import annotations

import csv
import itertools
import math
import time
from pathlib import Path

import numpy as np

from co_sim.core.learner_path import default_path, progress_note

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser, from PyPI
    import tomli as tomllib

from airjet_ctrl.errors import FileFormatError, InputError
from airjet_ctrl.learners import LearnerConfig
from airjet_ctrl.randomness import MAX_SEED, episode_key
from airjet_ctrl.readers import finite_number, read_text, refusal, show
from co_sim.core.tasks import TASKS
from co_sim.runs.outputs import require_parquet, typed_cell, write_parquet

from .aggregate import mean_or_none, success_percent, sweep_key_means
from .training import SOAN_CHOICES

#: every controller a sweep may run: the tasks' built-in controllers and learners
CONTROLLER_NAMES = {name for t in TASKS.values() for name in (*t.classical, *t.learners)}

__all__ = ["load_sweep", "run_setting", "sweep", "read_results", "column_types", "require_parquet", "run_choices",
           "write_parquet", "learner_value"]

#: the learners' hyper-parameters a sweep may set, and the controllers that have each
LEARNER_KEYS = {"alpha": {"q", "qlambda", "hysteretic", "soan"}, "gamma": {"q", "qlambda", "hysteretic", "soan"},
                "epsilon": {"q", "qlambda", "hysteretic", "soan"}, "lam": {"qlambda"}, "trace_threshold": {"qlambda"},
                "bias": {"q", "qlambda"}, "beta": {"hysteretic"}, "alpha_f": {"soan"}, "soan_bootstrap": {"soan"}}
#: the keys that are a reading's open choice under a learner's name
CHOICE_ALIASES = {"alpha_f": "soan_alpha_f", "soan_bootstrap": "soan_bootstrap"}
KEYS = {"task", "controller", "episodes", "seed", *LEARNER_KEYS}
#: the open choices a run uses: choice -> (its tasks, its controllers; None: every controller of those tasks).
#: The layout and detector choices (one option each) apply to every run.
CHOICE_USERS = {"stabilization_dy_mm": ({"stabilization"}, {"q", "qlambda"}),
                "stabilization_vy0_mm_s": ({"stabilization"}, {"q", "qlambda"}),
                "conveying_step_mm": ({"conveying"}, {"q", "qlambda"}),
                "kick_mm_s": ({"stabilization"}, None),
                **{name: ({"conveying-local"}, {"soan"}) for name in SOAN_CHOICES.values()},
                "decision_rule": ({"conveying-local"}, None)}
BIAS_MAX = 100.0
METRICS = ["success_pct", "mean_return", "steps"]
#: the largest sweep accepted: the table is held in memory and every run loads an FMU (at least
#: about 0.1 s): 10^5 runs are hours on a cluster; a larger grid is almost surely a mistake
MAX_RUNS = 100_000
#: the most episodes of one run (the paper trains 300 to 1000; 10^5 is hours for one run)
MAX_EPISODES = 100_000
HYPER = ("alpha", "gamma", "epsilon", "lam", "trace_threshold")  #: LearnerConfig's fields


class SweepConfigError(FileFormatError):
    """The sweep file is unreadable or names an unknown key or value."""


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check_value(path, where: str, key: str, v) -> None:
    """One value of one key: its type and range, or a SweepConfigError naming key, value and form."""
    def bad(expected):
        raise SweepConfigError(f"{path}: {where}{key} = {v!r}: expected {expected}")

    if key.startswith("fmu."):
        if isinstance(v, (str, list, dict)) or not (isinstance(v, bool) or _is_int(v) or isinstance(v, float)):
            bad("a number (or true/false): an FMU parameter's value in SI units")
        return  # its name and range are checked against the FMU of the run's task, in load_sweep
    if key == "reading":
        from .readings import READINGS

        if not isinstance(v, str) or v not in READINGS:
            bad(f"one of {', '.join(READINGS)}")
        return
    if key.startswith("choice.") or key in CHOICE_ALIASES:
        from .readings import CHOICES

        name = CHOICE_ALIASES.get(key, key[len("choice."):])
        if name not in CHOICES:
            raise SweepConfigError(f"{path}: {where}unknown open choice {key!r}; known: "
                                   + ", ".join(f"choice.{c}" for c in CHOICES))
        c = CHOICES[name]
        if isinstance(v, (list, dict)) or (not c.options and isinstance(v, bool)):
            bad(f"one of {', '.join(c.options)}" if c.options else f"a number in [{c.low:g}, {c.high:g}] {c.unit}")
        try:
            c.check(v, f"{where}{key}:")
        except InputError as exc:
            raise SweepConfigError(f"{path}: {exc}") from None
        return
    if key not in KEYS:
        raise SweepConfigError(f"{path}: {where}unknown key {key!r} (= {v!r}); known: {', '.join(sorted(KEYS))}")
    if key == "task":
        if not isinstance(v, str) or v not in TASKS:
            bad(f"one of {', '.join(TASKS)}")
    elif key == "controller":
        if not isinstance(v, str) or v not in CONTROLLER_NAMES:
            bad(f"one of {', '.join(sorted(CONTROLLER_NAMES))}")
    elif key == "episodes":
        if not _is_int(v) or not 1 <= v <= MAX_EPISODES:
            bad(f"a whole number of episodes in [1, {MAX_EPISODES}]")
    elif key == "seed":
        if not _is_int(v) or not 0 <= v <= MAX_SEED:
            bad("a whole number in [0, 2**63 - 1]")  # MAX_SEED
    elif key in NUMERIC_LEARNER_KEYS:
        try:
            learner_value(key, v)
        except InputError as exc:
            raise SweepConfigError(f"{path}: {where}{exc}") from None


#: the learners' numeric hyper-parameters (SOaN's alpha_f and variant are open choices of the readings)
NUMERIC_LEARNER_KEYS = (*HYPER, "bias", "beta")


def learner_value(key: str, v) -> float:
    """A learner hyper-parameter's value, checked: the float, or an InputError naming the key and its range.

    ``alpha``, ``gamma``, ``epsilon``, ``lam``, ``trace_threshold`` are checked by the learners' own
    :class:`~airjet_ctrl.learners.LearnerConfig`; ``bias`` in [0, 100]; ``beta`` in ]0, 1] (and at
    most the run's alpha, checked with the run).
    """
    if not finite_number(v):
        raise InputError(f"{key} = {show(v)}: expected a finite number")
    if key in HYPER:
        LearnerConfig(**{key: float(v)})  # the learners' own range checks, not a copy of them
    elif key == "bias":
        if not 0 <= v <= BIAS_MAX:
            raise InputError(f"{key} = {v!r}: expected a number in [0, {BIAS_MAX:g}] (the initial Q of the "
                             "conveying field's action; 0: from scratch)")
    elif key == "beta":
        if not 0 < v <= 1:
            raise InputError(f"{key} = {v!r}: expected a number in ]0, 1] (and at most the run's alpha)")
    else:
        raise InputError(f"{key!r}: not a learner hyper-parameter; expected one of {', '.join(NUMERIC_LEARNER_KEYS)}")
    return float(v)


def _check_table(path, where: str, table, allow_lists: bool) -> None:
    if not isinstance(table, dict):
        raise SweepConfigError(f"{path}: {where.rstrip(': ') or 'the file'}: expected a table of keys")
    for key, value in table.items():
        if isinstance(value, list):
            if not allow_lists:
                raise SweepConfigError(f"{path}: {where}{key} = {value!r}: expected one value in a [[run]] table "
                                       "(lists are swept in [sweep] only)")
            if not value:
                raise SweepConfigError(f"{path}: {where}{key} = []: an empty list gives no runs; give at least "
                                       "one value")
            for v in value:
                _check_value(path, where, key, v)
        else:
            _check_value(path, where, key, value)


def why_refused(path: Path) -> str | None:
    """Why :func:`load_sweep` refuses the sweep file ``path`` (its error's message), or None if it accepts it."""
    return refusal(load_sweep, path)


def load_sweep(path: Path) -> tuple[list[dict], list[str]]:
    """The runs of a sweep file and the names of the swept keys.

    Every value of every key is checked (type and range) before any run is built; so are
    the grid's size (at most :data:`MAX_RUNS`) and each run's task / controller pair.
    """
    base, extras, grids = _read_tables(path)
    runs, swept = _expand(path, base, extras, grids)
    for r in runs:
        _check_run(path, r)
        r.setdefault("seed", 1)
        r.setdefault("episodes", 50)
        r.setdefault("reading", "weak-damping")
    _check_fmu_parameters(path, runs)
    return runs, swept


def _read_tables(path: Path) -> tuple[dict, list, list]:
    """The file's [sweep] table, its [[run]] tables and its [[grid]] tables, each value checked."""
    text = read_text(path, SweepConfigError, "a sweep file (TOML)")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepConfigError(f"{path}: not valid TOML ({exc})") from None
    except (ValueError, RecursionError) as exc:  # an integer of 5000 digits; nesting deeper than Python's stack
        raise SweepConfigError(f"{path}: not a sweep file AirJet reads ({exc.__class__.__name__}: "
                               f"{str(exc)[:100]})") from None
    unknown_tables = sorted(set(data) - {"sweep", "run", "grid"})
    if unknown_tables:
        raise SweepConfigError(f"{path}: unknown top-level key(s) {', '.join(unknown_tables)}; expected a [sweep] "
                               "table and optionally [[run]] and [[grid]] tables")
    base = data.get("sweep", {})
    extras = data.get("run", [])
    grids = data.get("grid", [])
    if not isinstance(base, dict) or (not base and "run" not in data and "grid" not in data):
        raise SweepConfigError(f"{path}: expected a [sweep] table (and optionally [[run]] and [[grid]] tables)")
    for name, tables in (("run", extras), ("grid", grids)):
        if not isinstance(tables, list):
            raise SweepConfigError(f"{path}: {name} = {tables!r}: expected [[{name}]] tables")
    base = _flatten_fmu(path, "[sweep] ", base)
    extras = [_flatten_fmu(path, f"[[run]] {i}: ", e) if isinstance(e, dict) else e for i, e in enumerate(extras, 1)]
    grids = [_flatten_fmu(path, f"[[grid]] {i}: ", g) if isinstance(g, dict) else g for i, g in enumerate(grids, 1)]
    _check_table(path, "[sweep] ", base, allow_lists=True)
    for i, extra in enumerate(extras, 1):
        _check_table(path, f"[[run]] {i}: ", extra, allow_lists=False)
    for i, g in enumerate(grids, 1):
        _check_table(path, f"[[grid]] {i}: ", g, allow_lists=True)
    return base, extras, grids


def _expand(path: Path, base: dict, extras: list, grids: list) -> tuple[list[dict], list[str]]:
    """Every run of the grids (their size checked first) and the extra runs; the swept keys."""
    fixed = {k: v for k, v in base.items() if not isinstance(v, list)}
    tables = [{**base, **g} for g in grids] if grids else [base]
    swept = list(dict.fromkeys(k for t in tables for k, v in t.items() if isinstance(v, list)))
    sizes = [math.prod(len(v) for v in t.values() if isinstance(v, list)) for t in tables]
    sizes = [n if any(isinstance(v, list) for v in t.values()) or grids else (0 if extras else 1)
             for n, t in zip(sizes, tables)]
    n_runs = sum(sizes) + len(extras)
    if n_runs > MAX_RUNS:
        raise SweepConfigError(f"{path}: the grid has {n_runs} runs; at most {MAX_RUNS} are accepted (split the "
                               "sweep into several files)")
    runs = []
    for t, size in zip(tables, sizes):
        if not size:
            continue
        keys = [k for k, v in t.items() if isinstance(v, list)]
        scalars = {k: v for k, v in t.items() if not isinstance(v, list)}
        runs += [dict(scalars, **dict(zip(keys, combo))) for combo in itertools.product(*(t[k] for k in keys))]
    for extra in extras:
        runs.append({**fixed, **extra})
        swept += [k for k in extra if k not in swept and k not in fixed]
    if not runs:
        raise SweepConfigError(f"{path}: the sweep has no runs")
    return runs, swept


def _check_run(path: Path, r: dict) -> None:
    """One run: its task and controller go together, its keys apply to them, its hyper-parameters hold."""
    if "task" not in r:
        raise SweepConfigError(f"{path}: task missing: expected one of {', '.join(TASKS)}")
    task = TASKS[r["task"]]  # a decentralized task's runs are its learners' (the fields are the broadcast tasks')
    allowed = set(task.learners) if task.decentralized else {*task.classical, *task.learners}
    if r.get("controller") not in allowed:
        raise SweepConfigError(f"{path}: controller {r.get('controller')!r} for {r['task']}: expected one of "
                               f"{', '.join(sorted(allowed))}")
    _check_applies(path, r)
    hyper = {k: float(r[k]) for k in HYPER if k in r}
    try:
        LearnerConfig(**hyper)
    except InputError as exc:
        raise SweepConfigError(f"{path}: {exc}") from None
    if r["controller"] == "hysteretic":  # beta (given or the default) at most alpha (given or the default)
        from .training import HYSTERETIC_BETA

        beta, alpha = r.get("beta", HYSTERETIC_BETA), hyper.get("alpha", LearnerConfig().alpha)
        if not beta <= alpha:
            said = "beta" if "beta" in r else f"the default beta ({HYSTERETIC_BETA:g})"
            raise SweepConfigError(f"{path}: {said} = {beta!r}: expected a value in ]0, alpha] (alpha = {alpha:g} "
                                   "in this run" + ("" if "alpha" in r else ", the default") + ")")


def _check_applies(path, r: dict) -> None:
    """Every learner key of a run belongs to its controller; no choice is given under two names."""
    kind = r["controller"]
    for key, owners in LEARNER_KEYS.items():
        if key in r and kind not in owners:
            raise SweepConfigError(f"{path}: {key} = {r[key]!r} does not apply to controller {kind!r} (it is a "
                                   f"setting of {', '.join(sorted(owners))}); sweep it in [[run]] tables of those "
                                   "controllers")
    if "bias" in r and not (TASKS[r["task"]].paper_training or {}).get("bias"):
        with_bias = [t.name for t in TASKS.values() if (t.paper_training or {}).get("bias")]
        raise SweepConfigError(f"{path}: bias = {r['bias']!r}: only the {' and '.join(with_bias)} task starts from a "
                               f"bias (this run's task is {r['task']})")
    for key, name in CHOICE_ALIASES.items():
        if key in r and f"choice.{name}" in r and key != f"choice.{name}":
            raise SweepConfigError(f"{path}: {key} and choice.{name} are the same setting: give one of them")
    for key in [k for k in r if k.startswith("choice.")]:
        tasks, controllers = CHOICE_USERS.get(key[len("choice."):], (None, None))
        if tasks is not None and (r["task"] not in tasks or (controllers and kind not in controllers)):
            users = "/".join(sorted(tasks)) + (f" with {', '.join(sorted(controllers))}" if controllers else "")
            raise SweepConfigError(f"{path}: {key} = {r[key]!r} does not apply to task {r['task']!r} with controller "
                                   f"{kind!r} (it is used by {users}); give it to those runs only")


def run_choices(setting: dict) -> dict:
    """Every open choice of a run: its reading's, with its ``choice.NAME`` and SOaN keys on top."""
    from .readings import READINGS

    choices = READINGS[setting.get("reading", "weak-damping")].all_choices()
    for k, v in setting.items():
        if k.startswith("choice."):
            choices[k[len("choice."):]] = v
        elif k in CHOICE_ALIASES:
            choices[CHOICE_ALIASES[k]] = v
    from .readings import CHOICES

    return {k: (v if CHOICES[k].options else int(v) if CHOICES[k].integer else float(v)) for k, v in choices.items()}


def _flatten_fmu(path, where: str, table):
    """``fmu = {K = ...}`` and ``choice = {...}`` (TOML's ``fmu.K = ...``) as the keys ``"fmu.K"``, ``"choice.X"``."""
    if not isinstance(table, dict):
        return table
    for group, what in (("fmu", "FMU parameters as fmu.NAME = value"), ("choice", "open choices as choice.NAME = "
                                                                                   "value")):
        if group not in table:
            continue
        inner = table[group]
        if not isinstance(inner, dict) or not inner:
            raise SweepConfigError(f"{path}: {where}{group} = {inner!r}: expected {what}")
        table = {**{k: v for k, v in table.items() if k != group}, **{f"{group}.{k}": v for k, v in inner.items()}}
    return table


def run_parameters(setting: dict) -> dict:
    """The FMU parameters (SI) of a run: its reading's values with its ``fmu.NAME`` keys on top."""
    from .readings import READINGS

    reading = READINGS[setting.get("reading", "weak-damping")]
    return {**reading.parameters, **{k[4:]: v for k, v in setting.items() if k.startswith("fmu.")}}


def run_reading(setting: dict):
    """The reading in force of a run (:class:`~co_sim.studies.readings.Reading`): its reading with the run's
    FMU parameters (:func:`run_parameters`) and open choices (:func:`run_choices`)."""
    from .readings import READINGS

    return READINGS[setting.get("reading", "weak-damping")].applied(run_parameters(setting), run_choices(setting))


def _reading_values(setting: dict) -> str:
    """The run's reading in full, as JSON for its row: FMU parameters in force and every open choice."""
    import json


    return json.dumps({"parameters": run_parameters(setting), "choices": run_choices(setting)}, sort_keys=True)


def _check_fmu_parameters(path, runs: list[dict]) -> None:
    """Every fmu.NAME of every run: a parameter of its task's FMU, its value in the declared range."""
    from co_sim.core.plant import check_parameters, probe_parameters
    from co_sim.core.tasks import get_task

    seen, probed = set(), set()
    for r in runs:
        fmu = get_task(r["task"]).fmu
        params = run_parameters(r)
        for name, value in params.items():
            if (fmu, name, value) in seen:
                continue
            seen.add((fmu, name, value))
            try:
                check_parameters(fmu, {name: value})
            except InputError as exc:
                raise SweepConfigError(f"{path}: fmu.{name}: {exc} ({fmu} FMU)") from None
        key = (fmu, tuple(sorted(params.items())))
        if key not in probed:  # the FMU's own checks of the run's whole set (a rule the XML cannot state)
            probed.add(key)
            try:
                probe_parameters(fmu, params)
            except InputError as exc:
                raise SweepConfigError(f"{path}: {exc}") from None


def run_setting(setting: dict) -> dict:
    """One run: its metrics (success %, mean return, steps)."""
    return run_settings([setting])[0]


def batch_key(setting: dict) -> tuple:
    """What runs of one batch share: every key but the seed (task, controller, hyper-parameters, episodes)."""
    return tuple(sorted((k, v) for k, v in setting.items() if k != "seed"))


def run_settings(settings: list[dict]) -> list[dict]:
    """Runs that differ in their seed only, trained in one batch; each run's metrics, as :func:`run_setting`'s."""
    from airjet_ctrl.learners import LearnerConfig
    from co_sim.core.batch import BatchSimulation
    from co_sim.core.controllers import make_controller
    from co_sim.core.master import Simulation

    from .experiments import evaluate
    from .training import TrainConfig, make_learning_controller, make_local_controller

    if len({batch_key(s) for s in settings}) != 1:
        raise InputError("run_settings: the settings of one batch may differ in their seed only")
    first = settings[0]
    reading = run_reading(first)
    parameters, delay = reading.parameters_in_force, reading.command_delay
    hyper = {k: float(first[k]) for k in HYPER if k in first}
    seeds = [int(s["seed"]) for s in settings]
    episodes, kind = int(first["episodes"]), first["controller"]
    R = len(settings)
    task = reading.task(first["task"])
    path = "-"  # a fixed controller learns on no path
    if kind in task.classical:
        histories, steps, controllers = [[] for _ in settings], [0] * R, None
    else:
        with BatchSimulation(task, R, parameters, command_delay=delay) as bsim:
            if task.decentralized:
                extra = {"beta": float(first["beta"])} if "beta" in first else {}
                ctl = make_local_controller(kind, bsim.layout, LearnerConfig(**hyper), R, reading.choices, **extra)
            else:
                extra = {"bias": float(first["bias"])} if "bias" in first else {}
                ctl = make_learning_controller(TrainConfig.paper(task.name, kind, episodes, seeds[0],
                                                                 tiling_step_mm=reading.tiling_step(task), **hyper,
                                                                 **extra), bsim, R)
            keys = [[episode_key(seed, k) for k in range(episodes)] for seed in seeds]
            histories = bsim.run(ctl, keys, learn=True)
            path = ctl.path
        steps = [sum(e.steps for e in h) for h in histories]
        controllers = None if task.decentralized else [ctl.run_controller(r) for r in range(R)]
    out = []
    for r, seed in enumerate(seeds):
        returns = [e.total_reward for e in histories[r]]
        successes = [bool(e.success) for e in histories[r]]
        if not task.decentralized:  # the greedy (or fixed) controller on the paper's evaluation
            with Simulation(task, parameters, command_delay=delay) as sim:
                ctl = make_controller(kind, sim) if controllers is None else controllers[r]
                ev = evaluate(sim, ctl, seed, kick=reading.choice("kick_mm_s"))
                returns, successes = ev.returns, ev.successes
        out.append({"success_pct": success_percent(successes), "mean_return": mean_or_none(returns),
                    "steps": steps[r], "learner_path": path})
    return out


#: the most runs of one sweep batch
BATCH_MAX = 32


def sweep_batches(runs: list[dict], workers: int, batch: int | None = None) -> list[tuple[int, ...]]:
    """The sweep's work items: runs that differ in their seed only, in batches of at most ``batch``
    (default :data:`BATCH_MAX`), split further so that there are at least ``workers`` items when the runs
    allow it."""
    most = BATCH_MAX if batch is None else batch
    groups: dict[tuple, list[int]] = {}
    for i, s in enumerate(runs):
        groups.setdefault(batch_key(s), []).append(i)
    per_group = max(1, -(-workers // max(1, len(groups))))
    out = []
    for g in groups.values():
        parts = min(len(g), max(per_group, -(-len(g) // most)))
        out += [tuple(int(i) for i in c) for c in np.array_split(np.array(g), parts)]
    return out


def sweep(config: Path, out: Path, scheduler: str | None = None, jobs: int | None = None, *,
          connect_timeout: float = 10.0, window: int | None = None, batch: int | None = None,
          formats: tuple = ("csv",), progress: bool = True) -> list[dict]:
    """Run every setting of the sweep file; write ``results.csv`` and one plot per swept key.

    ``formats``: also ``"parquet"``: ``results.parquet``, the same columns with the types of
    :func:`column_types` (needs pyarrow).  ``progress``: a bar of the finished runs on a terminal.

    The file is checked whole before any run starts.  At most ``window`` runs (default twice
    the workers) are queued at a time.  On SIGINT / SIGTERM the finished runs' rows are
    written, the others marked ``not run``, and :class:`~co_sim.runs.lifecycle.Interrupted` is
    raised with that said.
    """
    from co_sim.runs.executor import Executor, Job
    from co_sim.runs.lifecycle import Interrupted, OutputFolder, graceful_stop

    runs, swept = load_sweep(config)
    formats = tuple(dict.fromkeys(formats))
    if set(formats) - {"csv", "parquet"}:
        raise InputError(f"formats {formats!r}: expected csv and optionally parquet")
    if "parquet" in formats:
        require_parquet()
    from co_sim.runs.progress import progress_bar

    bar = progress_bar(len(runs), "sweep runs" + progress_note(default_path()), "run", enabled=progress)
    rows: list[dict | None] = [None] * len(runs)
    fmu_keys = sorted({k for r in runs for k in r if k.startswith("fmu.")})
    choice_keys = sorted({k for r in runs for k in r if k.startswith("choice.")})
    keys = sorted(KEYS | {"reading"}) + fmu_keys + choice_keys
    columns = keys + ["reading_values"] + METRICS + ["learner_path", "status", "attempts"]

    def row_of(i: int, result: dict, attempts: int) -> dict:
        return {**{k: runs[i].get(k) for k in keys}, "reading_values": _reading_values(runs[i]),
                "learner_path": "-", **result, "status": result.get("status", "ok"), "attempts": attempts}

    def job(group: tuple[int, ...]) -> Job:
        return Job(group, run_settings, ([runs[i] for i in group],))

    t0 = time.perf_counter()
    with graceful_stop(), OutputFolder(out, "sweep") as folder:
        try:
            with Executor(jobs, len(runs), scheduler, connect_timeout, window) as ex:
                attempts = [0] * len(runs)
                where = ex.where
                work = [job(g) for g in sweep_batches(runs, ex.workers, batch)]
                split = lambda j: [job((i,)) for i in j.key]  # noqa: E731 (a failed batch: each run alone)
                for outcome in ex.run(work, retries=1, split=split):
                    g = outcome.job.key
                    for i in g:
                        attempts[i] += 1 + outcome.lost  # Dask's own reruns of the batch counted
                    if outcome.retried:
                        continue
                    results = outcome.value if outcome.ok else [
                        {**{m: math.nan for m in METRICS},
                         "status": f"failed twice: {outcome.error.__class__.__name__}: {outcome.error}"[:200]}
                        for _ in g]
                    for i, res in zip(g, results):
                        rows[i] = row_of(i, res, attempts[i])
                    bar.update(len(g))
        except Interrupted as exc:
            done = sum(r is not None for r in rows)
            for i, r in enumerate(rows):
                if r is None:
                    rows[i] = row_of(i, {**{m: math.nan for m in METRICS}, "status": "not run"}, 0)
            _write_results(folder.stage, rows, columns, formats)
            folder.commit()
            exc.detail = (f"{done} of {len(runs)} runs finished, written to {out / 'results.csv'}; the other "
                          f"{len(runs) - done} are marked 'not run' (run the sweep again for them)")
            raise
        finally:
            bar.close()
        wall = time.perf_counter() - t0
        _write_results(folder.stage, rows, columns, formats)
        (folder.stage / "timing.txt").write_text(
            f"{len(rows)} runs in {wall:.2f} s ({where})\n")
        _plots(rows, swept, folder.stage)
        folder.commit()
    return rows


def _write_rows(path: Path, rows, columns) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in columns})


def column_types(columns: list[str], rows: list[dict] | None = None) -> dict[str, str]:
    """The type of each results column: ``int64``, ``float64``, ``bool`` or ``string``.

    ``fmu.NAME`` columns take the type of their values (bool, whole numbers, else float64);
    ``choice.NAME`` columns the type of the choice (a name or a number).
    """
    from .readings import CHOICES

    fixed = {"task": "string", "controller": "string", "reading": "string", "reading_values": "string",
             "learner_path": "string", "status": "string", "soan_bootstrap": "string", "episodes": "int64",
             "seed": "int64", "steps": "int64",
             "attempts": "int64"}
    out = {}
    for c in columns:
        if c in fixed:
            out[c] = fixed[c]
        elif c.startswith("choice."):
            known = CHOICES.get(c[len("choice."):])
            out[c] = "float64" if known is not None and not known.options else "string"
        elif c.startswith("fmu."):
            values = [r.get(c) for r in rows or [] if r.get(c) is not None]
            out[c] = ("bool" if values and all(isinstance(v, bool) for v in values) else
                      "int64" if values and all(_is_int(v) for v in values) else
                      "float64" if all(isinstance(v, (int, float)) for v in values) else "string")
        else:
            out[c] = "float64"
    return out


def read_results(path: Path) -> list[dict]:
    """``results.csv`` back as typed rows (the types of :func:`column_types`; what ``results.parquet`` holds)."""
    with open(path, newline="") as f:
        raw = list(csv.DictReader(f))
    columns = list(raw[0]) if raw else []
    types = column_types(columns, [{c: _guess(r[c]) for c in columns if c.startswith("fmu.")} for r in raw])
    return [{c: typed_cell(r[c], types[c]) for c in columns} for r in raw]


def _guess(text: str):
    """A value of an ``fmu.NAME`` cell as written (bool, int or float), to type its column."""
    if text in ("True", "False"):
        return text == "True"
    if text == "":
        return None
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text  # not a number: the column is read as text


def _write_results(stage: Path, rows, columns, formats) -> None:
    _write_rows(stage / "results.csv", rows, columns)
    if "parquet" in formats:
        write_parquet(stage / "results.parquet", rows, columns, column_types(columns, rows))


def _plots(rows, swept, out: Path) -> None:
    from .plots import pyplot, save_figure

    plt = pyplot()
    for key in swept:
        values, means = sweep_key_means(rows, key, "success_pct")
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(range(len(values)), [math.nan if m is None else m for m in means], "o-")
        ax.set_xticks(range(len(values)), [str(v) for v in values])
        ax.set(xlabel=key, ylabel="success (%), mean over the other settings", ylim=(0, 100),
               title=f"Sweep over {key}")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        save_figure(fig, out / f"sweep_{key}.png")
        plt.close(fig)
