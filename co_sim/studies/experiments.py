"""Experiments behind the ``airjet`` command: ``simulate`` (one controller on one task)."""

from __future__ import annotations

import csv
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

import airjet_ctrl
from airjet_ctrl.randomness import CounterStream, episode_key
from co_sim.core.controllers import make_controller
from co_sim.core.master import Episode, Simulation
from co_sim.core.metrics import conveying_metrics, stabilization_metrics
from co_sim.core.tasks import Task, get_task
from co_sim.runs.outputs import write_json

from .aggregate import per_speed_outcome, recent_mean
from .plots import plot_stabilization, plot_trajectories
from .readings import Reading, default_reading

__all__ = ["evaluate", "Evaluation", "simulate", "write_trajectories", "write_json", "train_and_evaluate",
           "train_and_evaluate_seeds",
           "seed_distribution"]


def write_trajectories(path: Path, runs: dict[str, Episode]) -> None:
    """One CSV with every period of every run: state (mm, mm/s, rad), reward, valves, detectors.

    ``valves``: the command applied over the period that starts at the row's instant, one
    character per nozzle (``+``, ``0``, ``-``; empty on a run's last row).  ``sensors``
    (when every run recorded them): the detectors' readings at the row's instant, one
    character per detector (``1`` covered, ``0`` not).
    """
    from co_sim.runs.lifecycle import unique_temp

    tmp = unique_temp(path)
    symbols = np.array(["-", "0", "+"])
    with_sensors = bool(runs) and all(ep.sensors is not None for ep in runs.values())
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["run", "t_s", "x_mm", "y_mm", "theta_rad", "vx_mm_s", "vy_mm_s", "omega_rad_s", "reward", "valves",
                    *(["sensors"] if with_sensors else [])])
        for label, ep in runs.items():
            for k in range(len(ep.t)):
                last = k == len(ep.t) - 1
                reward = "" if last else f"{ep.reward[k]:.6g}"
                valves = "" if last else "".join(symbols[ep.valves[k] + 1])
                extra = ["".join("1" if b else "0" for b in ep.sensors[k])] if with_sensors else []
                w.writerow([label, f"{ep.t[k]:.2f}", *(f"{v:.9g}" for v in ep.state[k]), reward, valves, *extra])
    tmp.replace(path)


def simulate(task: Task, controller: str, out: Path, *, seed: int = 1, duration: float | None = None,
             vx0: list[float] | None = None, y0: float | None = None, perturb: list[float] = (),
             policy: str | None = None, reading: Reading | None = None, animate: bool = False) -> dict:
    """Run one controller on one task and write ``trajectory.csv``, ``summary.json`` and a PNG.

    ``animate``: also an animation of each run (``animation.gif``; ``animation_<k>.gif`` for run
    k of several), drawn from the files written, as ``airjet animate`` draws them.

    For the conveying tasks, one run per x-speed of ``vx0`` (mm/s); for stabilization one
    run from ``y0`` (mm), with short pushes at the ``perturb`` times (s).  ``reading``: the reading in
    force (:class:`~co_sim.studies.readings.Reading`; the default one when None).  Returns the summary.
    The files appear together when the run is complete (:class:`~co_sim.runs.lifecycle.OutputFolder`):
    a failed run (a full disk) leaves the earlier files of ``out`` as they were.
    """
    from co_sim.runs.lifecycle import OutputFolder, graceful_stop

    with graceful_stop(), OutputFolder(out, "simulate") as folder:
        summary = _simulate(task, controller, folder.stage, seed=seed, duration=duration, vx0=vx0, y0=y0,
                            perturb=perturb, policy=policy, reading=reading or default_reading())
        if animate:
            from .animate import animate as draw

            done = draw(folder.stage, force=True)
            summary["animations"] = [Path(d["file"]).name for d in done]
            write_json(folder.stage / "summary.json", summary)
        folder.commit()
    return summary


def _simulate(task, controller, out, *, seed, duration, vx0, y0, perturb, policy, reading: Reading) -> dict:
    shown = controller
    if policy is not None:  # "learned (soan)": the learner of the policy file
        from airjet_ctrl.policy_files import read_policy

        meta = read_policy(policy)[0]
        algo = meta.get("algo") or (meta.get("train_config") or {}).get("algo") or meta.get("learner")
        shown = f"{controller} ({algo})" if algo else controller
    with Simulation(task, reading.parameters_in_force, command_delay=reading.command_delay) as sim:
        ctl = make_controller(controller, sim, policy)
        runs: dict[str, Episode] = {}
        metrics: dict[str, dict] = {}
        if task.figure == 11:
            start = {} if y0 is None else {"y0": y0}
            pushes = sim.perturbations(perturb, kick=reading.choice("kick_mm_s"))
            ep = sim.run(ctl, rng=CounterStream(episode_key(seed)), start=start, duration=duration,
                         perturbations=pushes, record_sensors=True)
            label = f"{shown}, y0 = {ep.start['y0'] * 1e3:.2f} mm"
            runs[label] = ep
            metrics[label] = stabilization_metrics(ep, task.y_g, task.band, perturb)
        else:
            for k, v in enumerate(vx0 or [None]):
                start = {} if v is None else {"vx0": v}
                ep = sim.run(ctl, rng=CounterStream(episode_key(seed, k)), start=start, duration=duration,
                             record_sensors=True)
                label = f"{shown}, vx0 = {ep.start['vx0'] * 1e3:g} mm/s"
                runs[label] = ep
                metrics[label] = conveying_metrics(ep, task.x_target(sim.layout))
        guid = sim.plant.model_description.guid
        layout = sim.layout
    write_trajectories(out / "trajectory.csv", runs)
    png = out / f"{task.name}_{controller}.png"
    if task.figure == 11:
        plot_stabilization(runs, task.y_g, task.band, list(perturb), png,
                           f"Stabilization on the strip, {controller} (cf. the paper's figure "
                           f"{6 if controller == 'pvf' else 11})")
    else:
        plot_trajectories(runs, layout, png, f"{task.name}, {controller} (cf. the paper's figure 8)",
                          task.x_target(layout), task.window)
    summary = {
        "task": task.name, "controller": controller, "seed": seed, "fmu_guid": guid,
        "airjet_version": airjet_ctrl.__version__, "perturbations_s": list(perturb),
        "reading": reading.record(),
        "runs": {label: {"start_SI": ep.start, "metrics": metrics[label]} for label, ep in runs.items()},
        "figure": png.name,
    }
    write_json(out / "summary.json", summary)
    return summary


FIG11_PUSHES = (0.0, 2.0, 4.0)
FIG12_SPEEDS = (-10.0, -20.0, -30.0, -40.0, -50.0)


def evaluate_stabilization(sim: Simulation, ctl, seed: int, y0: float = 6.0, duration: float = 6.0,
                           kick: float = 20.0, record_sensors: bool = False) -> tuple:
    """Figure 11's run: the greedy policy from y0 (mm) with pushes of ``kick`` mm/s at 0, 2 and 4 s; (episode,
    metrics)."""
    task = sim.task
    ep = sim.run(ctl, rng=CounterStream(episode_key(seed, 11)), start={"y0": y0}, duration=duration,
                 perturbations=sim.perturbations(FIG11_PUSHES, kick=kick), record_sensors=record_sensors)
    return ep, stabilization_metrics(ep, task.y_g, task.band, FIG11_PUSHES)


def evaluate_conveying(sim: Simulation, ctl, seed: int, speeds=FIG12_SPEEDS, record_sensors: bool = False) -> dict:
    """Figure 12's runs: the greedy policy for each x-speed; {vx0: (episode, metrics)}."""
    out = {}
    for k, v in enumerate(speeds):
        ep = sim.run(ctl, rng=CounterStream(episode_key(seed, 12, k)), start={"vx0": v}, record_sensors=record_sensors)
        out[v] = (ep, conveying_metrics(ep, sim.task.x_target(sim.layout)))
    return out


@dataclass(frozen=True)
class Evaluation:
    """A controller on its task's paper evaluation (:attr:`~co_sim.core.tasks.Task.figure`).

    Attributes
    ----------
    runs : dict
        {label: (episode, metrics)}: figure 11's one run (label ``"fig11"``) or figure 12's run per x-speed
        (label: vx0, mm/s).
    returns : list of float
        Each run's return.
    successes : list of bool
        Each run's success: stayed on the strip (figure 11) or conveyed within the window (figure 12).
    """

    runs: dict
    returns: list
    successes: list


def evaluate(sim: Simulation, ctl, seed: int, *, kick: float = 20.0) -> Evaluation:
    """The controller on its task's paper evaluation: figure 11's pushes (``kick`` mm/s) or figure 12's speeds."""
    if sim.task.figure == 11:
        ep, m = evaluate_stabilization(sim, ctl, seed, kick=kick)
        return Evaluation({"fig11": (ep, m)}, [ep.total_reward], [not m["left_area"]])
    runs = evaluate_conveying(sim, ctl, seed)
    return Evaluation(runs, [ep.total_reward for ep, _ in runs.values()], [m["success"] for _, m in runs.values()])


def train_and_evaluate(task: Task, cfg, out: Path, *, resume: bool = False, progress: bool = True,
                       reading: Reading | None = None) -> dict:
    """``airjet train``: train, save, run the greedy policy as in figure 11 or 12, write summary.json and the figure.

    ``reading``: the reading in force (:class:`~co_sim.studies.readings.Reading`; the default one when None),
    of the training and the evaluation, recorded in summary.json.
    """
    from co_sim.runs.lifecycle import OutputFolder, graceful_stop

    with graceful_stop(), OutputFolder(out, "train") as folder:
        summary = _train_and_evaluate(task, cfg, out, folder.stage, resume=resume, progress=progress,
                                      reading=reading or default_reading())
        folder.commit()
    return summary


def _train_and_evaluate(task: Task, cfg, out: Path, stage: Path, *, resume: bool, progress: bool,
                        reading: Reading) -> dict:
    from .training import train

    result = train(task, cfg, out, resume=resume, progress=progress, final=stage, reading=reading)
    return _evaluate_trained(task, cfg, result, stage, reading)


def train_and_evaluate_seeds(task: Task, cfgs: list, out: Path, *, resume: bool = False,
                             progress: bool = True, reading: Reading | None = None) -> dict:
    """``airjet train --seeds``: one setting, several seeds trained in one batch, each evaluated.

    Seed s goes to ``out/seed-<s>/`` (its policy, checkpoint, history, summary and figure,
    as ``airjet train`` writes them for one seed); ``out/summary.json`` gives the
    distribution over the seeds of the evaluation's numbers (median, min, max).
    """
    from co_sim.runs.lifecycle import OutputFolder, graceful_stop

    from .training import train_batch

    reading = reading or default_reading()
    with graceful_stop(), OutputFolder(out, "train") as folder:
        outs = [out / f"seed-{c.seed}" for c in cfgs]
        finals = [folder.stage / f"seed-{c.seed}" for c in cfgs]
        for f in finals:
            f.mkdir(parents=True, exist_ok=True)
        results = train_batch(task, cfgs, outs, resume=resume, progress=progress, finals=finals, reading=reading)
        per_seed = {c.seed: _evaluate_trained(task, c, res, final, reading)
                    for c, res, final in zip(cfgs, results, finals)}
        for o, f in zip(outs, finals):  # the checkpoint stays with its seed's outputs
            ckpt = o / "checkpoint.npz"
            if ckpt.exists():
                (f / "checkpoint.npz").write_bytes(ckpt.read_bytes())
        summary = {"task": task.name, "seeds": [c.seed for c in cfgs], "config": asdict(cfgs[0]) | {"seed": None},
                   "airjet_version": airjet_ctrl.__version__, "reading": reading.record(),
                   "learner_path": results[0].controller.meta.get("learner_path", "python"),
                   "train_wall_s": results[0].wall_seconds, "train_steps": sum(r.steps for r in results),
                   "train_steps_per_s": sum(r.steps for r in results) / max(results[0].wall_seconds, 1e-9),
                   "distribution": seed_distribution(task.name, per_seed),
                   "per_seed": {str(s): {"folder": f"seed-{s}", "evaluation_brief": v["evaluation_brief"]}
                                for s, v in per_seed.items()}}
        write_json(folder.stage / "summary.json", summary)
        folder.commit()
    return summary


def seed_distribution(task_name: str, per_seed: dict) -> dict:
    """Median, min and max over seeds of the evaluation's numbers (a learning result is a distribution)."""
    def spread(values):
        v = [x for x in values if x is not None and np.isfinite(x)]
        never = len(values) - len(v)
        if not v:
            return {"median": None, "min": None, "max": None, "n": len(values), "never_or_undefined": never}
        return {"median": float(np.median(v)), "min": float(min(v)), "max": float(max(v)), "n": len(values),
                "never_or_undefined": never}

    evals = [s["evaluation"] for s in per_seed.values()]
    if get_task(task_name).figure == 11:
        f11 = [e["figure11"] for e in evals]
        return {k: spread([m[k] for m in f11]) for k in ("settling_time", "oscillation_range", "steady_error")} | {
            "left_area": sum(bool(m["left_area"]) for m in f11)}
    conveyed = [sum(bool(m["success"]) for m in e["figure12"].values()) for e in evals]
    return {"speeds_conveyed": spread([float(c) for c in conveyed]), "of_speeds": len(FIG12_SPEEDS)}


def _evaluate_trained(task: Task, cfg, result, out: Path, reading: Reading) -> dict:
    """The greedy policy of a training on figure 11 or 12; writes summary.json and the figure into ``out``."""
    ctl = result.controller
    with Simulation(task, reading.parameters_in_force, command_delay=reading.command_delay) as sim:
        if task.figure == 11:
            ep, m = evaluate_stabilization(sim, ctl, cfg.seed, kick=reading.choice("kick_mm_s"))
            png = out / "figure11.png"
            plot_stabilization({f"learned ({cfg.algo}, {cfg.trials} trials)": ep}, task.y_g, task.band,
                               list(FIG11_PUSHES), png, "Greedy policy after learning (cf. the paper's figure 11)")
            evaluation = {"figure11": m}
            brief = (f"settling {m['settling_time']:.2f} s, recoveries {m['recovery_times']}, "
                     f"range {m['oscillation_range']:.3f} mm, steady error {m['steady_error']:.3f} mm")
        else:
            runs = evaluate_conveying(sim, ctl, cfg.seed)
            png = out / "figure12.png"
            plot_trajectories({f"vx0 = {v:g} mm/s": ep for v, (ep, _) in runs.items()}, sim.layout, png,
                              f"Greedy policy after {cfg.trials} trials of {cfg.algo} (cf. the paper's figure 12)",
                              task.x_target(sim.layout), task.window)
            evaluation = {"figure12": {str(v): m for v, (_, m) in runs.items()}}
            outcome = per_speed_outcome({(v, 0): m for v, (_, m) in runs.items()}, runs, n_seeds=1)
            ok = sum(row["conveyed"] for row in outcome)
            brief = f"{ok}/{len(outcome)} speeds conveyed; crossings " + ", ".join(
                f"{row['vx0']:g}: {x:.2f}" if not isinstance(x, str) else f"{row['vx0']:g}: {x}"
                for row in outcome for x in row["outcomes"])
        guid = sim.plant.model_description.guid
    h = result.history
    summary = {
        "task": task.name, "config": asdict(cfg), "fmu_guid": guid, "airjet_version": airjet_ctrl.__version__,
        "reading": reading.record(), "learner_path": result.controller.meta.get("learner_path", "python"),
        "train_wall_s": result.wall_seconds, "train_steps": result.steps,
        "train_steps_per_s": result.steps / max(result.wall_seconds, 1e-9),
        "mean_return_last_50": recent_mean(h["return"], 50),
        "evaluation": evaluation, "evaluation_brief": brief, "figure": png.name,
    }
    write_json(out / "summary.json", summary)
    return summary
