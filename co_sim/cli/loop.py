"""The commands of the loop: ``airjet demo`` and ``airjet simulate``."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from airjet_ctrl import AXIS_X
from co_sim.core.plant import REAL_OUTPUTS, Plant, check_duration, fmu_layout, parameter_range

from .options import SEED, UsageError, add_out, add_reading, finite, floats, out_dir, reading_of


def demo(out: Path, duration: float, vx0_mm_s: float, force: bool) -> None:
    """Convey a part with a naive open-loop field: y-jets north, x-jets towards x = 7.5 mm."""
    if not (0 < duration <= 60):
        raise UsageError(f"--duration {duration}: expected a number of seconds in (0, 60]")
    check_duration(duration, "surface")
    # the start against the FMU's declared range, before --out is made (a speed of 1e300 mm/s once made the
    # folder, then failed inside fmi2DoStep)
    lo, hi = parameter_range("surface", "vx0")
    if not lo <= vx0_mm_s * 1e-3 <= hi:
        raise UsageError(f"--vx0 {vx0_mm_s:g}: expected a speed in [{lo * 1e3:g}, {hi * 1e3:g}] mm/s (the plant "
                         "FMU's range of vx0)")
    out = out_dir(out, ["trajectory.csv", "demo.png"], force)
    with Plant("surface") as plant:
        lay = plant.layout
        x_mid = 0.5 * (lay.area[0] + lay.area[1])
        valves = np.where(lay.nozzle_axis == AXIS_X, np.sign(x_mid - lay.nozzle_xy[:, 0]), 1).astype(np.int32)
        plant.reset(x0=7.5e-3, y0=1.5e-3, vx0=vx0_mm_s * 1e-3)
        rows = [(plant.time, *plant.outputs)]
        while plant.time < duration - 1e-9:
            plant.step(valves)
            rows.append((plant.time, *plant.outputs))
            x, y = plant.outputs[0] * 1e3, plant.outputs[1] * 1e3
            if not (lay.area[0] <= x <= lay.area[1] and lay.area[2] <= y <= lay.area[3]):
                break  # the centre left the surface
    data = np.array(rows)
    from co_sim.runs.lifecycle import OutputFolder

    with OutputFolder(out, "demo") as folder:  # both files appear together, or neither
        with open(folder.stage / "trajectory.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t_s", *(f"{n}_SI" for n in REAL_OUTPUTS)])
            w.writerows(data.tolist())
        plot_demo(data, lay, valves, folder.stage / "demo.png", vx0_mm_s)
        folder.commit()
    print(f"wrote {out / 'trajectory.csv'} ({len(data)} rows, {data[-1, 0]:.2f} s) and {out / 'demo.png'}")


def plot_demo(data, lay, valves, path: Path, vx0_mm_s: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 5))
    xy = lay.nozzle_xy
    u = np.where(lay.nozzle_axis == AXIS_X, valves, 0)
    v = np.where(lay.nozzle_axis == AXIS_X, 0, valves)
    ax.quiver(xy[:, 0], xy[:, 1], u, v, color="0.6", scale=25, width=0.004, label="jet directions")
    ax.plot(data[:, 1] * 1e3, data[:, 2] * 1e3, "C0-", label=f"centre of the part (vx0 = {vx0_mm_s:g} mm/s)")
    ax.set(xlim=lay.area[:2], ylim=lay.area[2:], aspect="equal", xlabel="x (mm)", ylabel="y (mm)",
           title="Open-loop field on the surface")
    ax.legend(loc="upper left", fontsize=8)
    ax2.plot(data[:, 0], data[:, 1] * 1e3, label="x")
    ax2.plot(data[:, 0], data[:, 2] * 1e3, label="y")
    ax2.set(xlabel="time (s)", ylabel="position (mm)", title="Position of the part's centre")
    ax2.legend()
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    tmp = path.with_suffix(".part.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def check_start_values(task, args) -> None:
    """``--y0``, ``--vx0`` and ``--perturb`` against the task's start values (:attr:`Task.start_values`)."""
    from co_sim.core.tasks import TASKS

    takers = {value: [t.name for t in TASKS.values() if value in t.start_values] for value in ("y0", "vx0")}
    if args.vx0 and "vx0" not in task.start_values:
        if "y0" in task.start_values:
            raise UsageError(f"--vx0: the {task.name} task regulates y only; use --y0")
        raise UsageError(f"--vx0: the {task.name} task takes no start speed; --vx0 applies to "
                         f"{', '.join(takers['vx0'])}")
    if "y0" not in task.start_values and (args.perturb or args.y0 is not None):
        raise UsageError(f"--perturb and --y0 apply to the {' and '.join(takers['y0'])} task only")
    if args.y0 is not None:
        lo, hi = task.start_range("y0", fmu_layout(task.fmu))
        if not lo < args.y0 < hi:
            raise UsageError(f"--y0 {args.y0}: expected a position on the strip, in ({lo:g}, {hi:g}) mm")
    if args.vx0:
        lo, hi = task.start_range("vx0", fmu_layout(task.fmu))
        if any(not (lo <= v <= hi) for v in args.vx0):
            raise UsageError(f"--vx0: expected speeds in [{lo:g}, {hi:g}] mm/s")


def run_simulate(args) -> None:
    from co_sim.core.tasks import get_task
    from co_sim.studies.experiments import simulate

    task = get_task(args.task)
    args.vx0 = [v for group in args.vx0 for v in group] if args.vx0 else None
    args.perturb = [v for group in args.perturb for v in group] if args.perturb else []
    if args.duration is not None and not (0 < args.duration <= 600):
        raise UsageError(f"--duration {args.duration}: expected seconds in (0, 600]")
    if args.duration is not None:
        check_duration(args.duration, task.fmu)
    check_start_values(task, args)
    duration = task.max_duration if args.duration is None else args.duration
    bad = [t for t in args.perturb if not (0 <= t < duration)]
    if bad:
        raise UsageError(f"--perturb {bad[0]:g}: expected push times in [0, {duration:g}) s (the run's duration)")
    if (args.controller == "learned") != (args.policy is not None):
        raise UsageError("--policy FILE goes with --controller learned, and only with it")
    if args.policy is not None:  # read and checked whole against the task's layout before any output folder is made
        from airjet_ctrl.policies import load_policy

        load_policy(args.policy, fmu_layout(task.fmu), task=task.name, reward_bound=task.reward_bound)
    reading = reading_of(args, [task.fmu])
    if args.vx0 and len(set(args.vx0)) != len(args.vx0):
        raise UsageError(f"--vx0 {' '.join(f'{v:g}' for v in args.vx0)}: each speed once (a run per speed)")
    n_runs = len(args.vx0 or [None])
    if args.animate:  # a GIF holds its frames in memory: a run too long for one is refused before it runs
        from co_sim.studies.animate import GIF_MAX_FRAMES, default_every, frame_instants

        with Plant(task.fmu) as plant:
            period = plant.period
        every = default_every(period, 1.0)
        periods = int(round((task.max_duration if args.duration is None else args.duration) / period))
        frames = len(frame_instants(periods + 1, every))
        if frames > GIF_MAX_FRAMES:
            raise UsageError(f"--animate: up to {frames} frames (one every {every} periods), over a GIF's "
                             f"{GIF_MAX_FRAMES}; shorten --duration, or leave --animate out and use airjet animate "
                             "--every N or an .mp4")
    animations = (["animation.gif"] if n_runs == 1 else [f"animation_{k + 1}.gif" for k in range(n_runs)]) \
        if args.animate else []
    out = out_dir(args.out, ["trajectory.csv", "summary.json", f"{task.name}_{args.controller}.png", *animations],
                   args.force)
    summary = simulate(task, args.controller, out, seed=args.seed, duration=args.duration, vx0=args.vx0,
                       y0=args.y0, perturb=args.perturb or [], policy=args.policy, reading=reading,
                       animate=args.animate)
    for label, run in summary["runs"].items():
        shown = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in run["metrics"].items()}
        print(f"{label}: {shown}")
    print(f"wrote {out / 'trajectory.csv'}, {out / 'summary.json'}, {out / summary['figure']}"
          + "".join(f", {out / a}" for a in summary.get("animations", [])))


def run_demo(args) -> None:
    demo(args.out, args.duration, args.vx0, args.force)


def add_simulate(sub) -> None:
    from co_sim.core.controllers import CONTROLLERS
    from co_sim.core.tasks import TASKS

    p = sub.add_parser("simulate", help="run one controller on one task; write trajectory.csv, summary.json, a PNG",
                       description="Run one controller on one task over the plant FMU. Writes trajectory.csv "
                                   "(every period: state in mm, mm/s, rad; reward; valves), summary.json (the "
                                   "task's metrics) and a PNG in the style of the paper's figures 6 and 8.")
    p.add_argument("--task", required=True, choices=list(TASKS), help="the task")
    p.add_argument("--controller", required=True, choices=list(CONTROLLERS),
                   help="; ".join(f"{k}: {v}" for k, v in CONTROLLERS.items()))
    p.add_argument("--vx0", type=floats, nargs="+", default=None,
                   help="conveying: initial x-speed(s), mm/s: --vx0 -30, --vx0 -10 -30 -50 or --vx0=-10,-30 "
                        "(default: drawn in the task's range)")
    lo, hi = TASKS["stabilization"].y0_range
    p.add_argument("--y0", type=finite, default=None, help=f"stabilization: initial y, mm (default: drawn in "
                                                            f"[{lo:g}, {hi:g}])")
    p.add_argument("--duration", type=finite, default=None, help="time limit, s (default: the task's, 10 s)")
    p.add_argument("--perturb", type=floats, nargs="+", default=None,
                   help="stabilization: times of short pushes, s (--perturb 0,5,10 or --perturb 0 5 10)")
    p.add_argument("--policy", type=Path, default=None,
                   help="policy file (.npz) of --controller learned: policy.npz of airjet train, or a file of "
                        "airjet table1's policies/ (task conveying-local)")
    add_reading(p)
    p.add_argument("--seed", type=SEED, default=1, help="seed of every random draw (default 1)")
    p.add_argument("--animate", action="store_true",
                   help="also write an animation of each run (animation.gif, or animation_<k>.gif for run k of "
                        "several; as airjet animate does)")
    add_out(p)
    p.set_defaults(handler=run_simulate)


def add_demo(sub) -> None:
    p = sub.add_parser("demo", help="a short open-loop run of the surface FMU, with a plot")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--duration", type=finite, default=1.5, help="simulated time, s (default 1.5)")
    p.add_argument("--vx0", type=finite, default=-30.0, help="initial x-speed of the part, mm/s (default -30)")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(handler=run_demo)
