"""The commands of the paper's experiments: animate, train, table1, games, compare, reproduce, readings, sweep."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from airjet_ctrl.randomness import MAX_SEED

from .options import (
    BATCH,
    SEED,
    TRIALS,
    UsageError,
    add_jobs,
    add_out,
    add_quiet,
    add_reading,
    add_scheduler,
    finite,
    out_dir,
    reading_of,
    real_time_factor,
    whole,
)


def run_animate(args) -> None:
    from co_sim.studies.animate import animate

    if args.still is not None and (args.every is not None or args.speed is not None):
        raise UsageError("--every and --speed: not with --still (one frame)")
    args.speed = 1.0 if args.speed is None else args.speed

    done = animate(args.run_dir, args.out, speed=args.speed, every=args.every, run=args.run, force=args.force,
                   progress=not args.quiet, still=args.still)
    if args.still is not None:
        for d in done:
            print(f"wrote {d['file']}: the frame at t = {d['instant_s']:.2f} s ({d['size_px'][0]} x {d['size_px'][1]} "
                  "px)")
        return
    for d in done:
        print(f"wrote {d['file']}: {d['frames']} frames ({d['size_px'][0]} x {d['size_px'][1]} px), one every "
              f"{d['every']} periods, {d['duration_s']:.2f} s at {d['speed']:g}x real time")


def run_train(args) -> None:
    from co_sim.core.tasks import get_task
    from co_sim.studies.experiments import train_and_evaluate
    from co_sim.studies.training import TrainConfig

    extra = {}
    if args.lam is not None:
        algo = args.algo or TrainConfig.paper(args.task).algo
        if algo != "qlambda":
            raise UsageError(f"--lam {args.lam:g}: lambda applies to --algo qlambda only (Q-learning has no "
                             f"traces; the algorithm here is {algo!r})")
        extra["lam"] = args.lam
    if args.no_bias:
        if not get_task(args.task).paper_training.get("bias"):
            raise UsageError(f"--no-bias: only the conveying task starts from a bias (the {args.task} task "
                             "learns from scratch already)")
        extra["bias"] = 0.0
    seeds = args.seeds or [1 if args.seed is None else args.seed]
    if len(set(seeds)) != len(seeds):
        raise UsageError(f"--seeds {' '.join(map(str, seeds))}: each seed once")
    cfgs = [TrainConfig.paper(args.task, args.algo, args.trials, s, checkpoint_every=args.checkpoint_every, **extra)
            for s in seeds]
    for cfg in cfgs:
        cfg.check()
    cfg = cfgs[0]
    outputs = ["policy.npz", "history.csv", "summary.json", "checkpoint.npz"]
    if args.seeds and len(seeds) > 1:
        outputs = ["summary.json"] + [f"seed-{s}" for s in seeds]
    reading = reading_of(args, [get_task(args.task).fmu])
    task = reading.task(args.task)
    cfgs = [dataclasses.replace(c, tiling_step_mm=reading.tiling_step(task)) for c in cfgs]
    cfg = cfgs[0]
    if args.resume:
        if not args.out.is_dir():
            raise UsageError(f"--resume: --out {args.out} is not the folder of an earlier run "
                             "(expected the folder that holds its checkpoint.npz)")
        out = args.out
    else:
        out = out_dir(args.out, outputs, args.force)
    if len(cfgs) > 1:
        from co_sim.studies.experiments import train_and_evaluate_seeds

        summary = train_and_evaluate_seeds(task, cfgs, out, resume=args.resume, progress=not args.quiet,
                                           reading=reading)
        print(f"trained {len(cfgs)} seeds x {cfg.trials} episodes in one batch in {summary['train_wall_s']:.1f} s "
              f"({summary['train_steps_per_s']:.0f} steps/s)")
        for s, v in summary["per_seed"].items():
            print(f"seed {s}: {v['evaluation_brief']}")
        print(f"wrote {out / 'summary.json'} and {', '.join(str(out / f'seed-{s}') for s in seeds)}")
        return
    summary = train_and_evaluate(task, cfg, out, resume=args.resume, progress=not args.quiet, reading=reading)
    print(f"trained {cfg.trials} episodes in {summary['train_wall_s']:.1f} s "
          f"({summary['train_steps_per_s']:.0f} steps/s); evaluation: {summary['evaluation_brief']}")
    print(f"wrote {out / 'policy.npz'}, {out / 'history.csv'}, {out / 'summary.json'}, {out / summary['figure']}")


def run_table1(args) -> None:
    from co_sim.studies.table1 import table1

    if args.runs < 1 or args.episodes < 1:
        raise UsageError("--runs and --episodes: expected positive numbers")
    from co_sim.studies.table1 import check_size

    check_size(args.runs, args.episodes)
    reading = reading_of(args, ["surface"])
    out = out_dir(args.out, ["table1.md", "table1.csv", "figure15.png", "summary.json"], args.force)
    summary = table1(out, args.runs, args.episodes, args.jobs, args.seed, progress=not args.quiet,
                     batch=args.batch, reading=reading, evaluation=args.eval_episodes)
    print((out / "table1.md").read_text())
    print(f"total wall time {summary['wall_s']:.1f} s; wrote {out / 'table1.md'}, {out / 'figure15.png'}")


def run_games(args) -> None:
    from dataclasses import replace

    from airjet_ctrl.games import PROTOCOL
    from co_sim.studies.games import check_doc, games_bench

    check_doc(args.doc)
    protocol = PROTOCOL if args.episodes is None else replace(PROTOCOL, episodes=args.episodes)
    out = out_dir(args.out, ["games.md", "games.csv", "summary.json"], args.force)
    s = games_bench(out, runs=args.runs, seed=args.seed, learners=args.learners, games=args.games, protocol=protocol,
                    jobs=args.jobs, doc=args.doc, progress=not args.quiet)
    print((out / "games.md").read_text())
    print(f"wrote {out / 'games.md'}, games.csv, summary.json" + (f" and the table in {args.doc}" if args.doc else "")
          + f" in {s['wall_s']:.1f} s")


def run_compare(args) -> None:
    from co_sim.studies.compare import FULL, QUICK, compare

    budget = FULL if (args.command == "reproduce" or getattr(args, "full", False)) else QUICK
    reading = reading_of(args, ["strip", "surface"])
    from co_sim.studies.readings import READINGS, SIDE_BY_SIDE

    names = args.also_reading
    if names is None:  # the paper's counts: the damping presets side by side
        names = [n for n in SIDE_BY_SIDE if n != args.reading] if budget is FULL else []
    for n in names:
        if n not in READINGS:
            raise UsageError(f"--also-reading {n!r}: expected names among {', '.join(READINGS)}")
    also = [READINGS[n].applied() for n in names]
    out = out_dir(args.out, ["REPORT.md", "tables.md", "summary.json", "paper_vs_ours.md", "readings",
                              "animations"], args.force)
    t0 = time.perf_counter()
    compare(out, budget, args.jobs, args.seed, reading=reading, also=also,
            animations=not args.no_animations, progress=not args.quiet)
    print((out / "tables.md").read_text())
    print(f"wrote {out / 'REPORT.md'} ({budget.name} budget) in {time.perf_counter() - t0:.1f} s total wall time")


#: the most rows of one readings study (--vary, --cross)
MAX_STUDY_ROWS = 200


def run_readings(args) -> None:
    from co_sim.studies.study import CLAIMS, STUDY_FULL, STUDY_QUICK, k_grid, parse_vary, study, study_rows

    grid = k_grid(args.k_grid)
    vary = parse_vary(args.vary)
    if args.cross and not vary:
        raise UsageError("--cross: crosses the values of --vary; give at least one --vary")
    from co_sim.studies.readings import parse_choices

    base = parse_choices(args.choice)
    rows = study_rows(args.readings, grid, vary, args.cross, base)  # names and values checked before --out is made
    if len(rows) > MAX_STUDY_ROWS:
        raise UsageError(f"--vary / --cross: {len(rows)} rows; at most {MAX_STUDY_ROWS} (each is a column of "
                         "claims.md and all its seeds' runs)")
    for c in args.claims or []:
        if c not in CLAIMS:
            raise UsageError(f"--claims {c!r}: expected names among {', '.join(repr(k) for k in CLAIMS)}")
    if args.format == "parquet":
        from co_sim.runs.outputs import require_parquet

        require_parquet()
    out = out_dir(args.out, ["claims.md", "claims.csv", "per_seed.csv", "summary.json", "claims.parquet",
                              "per_seed.parquet"], args.force)
    t0 = time.perf_counter()
    study(out, seeds=args.seeds, budget=STUDY_QUICK if args.quick else STUDY_FULL, readings=args.readings,
          k_grid=grid, jobs=args.jobs, scheduler=args.scheduler, connect_timeout=args.connect_timeout,
          progress=not args.quiet, vary=vary,
          claims=args.claims, formats=("csv", args.format), cross=args.cross, choices=base)
    print((out / "claims.md").read_text().split("\n## Medians")[0])
    print(f"wrote {out / 'claims.md'}, claims.csv, per_seed.csv, claims_vs_K.png, summary.json in "
          f"{time.perf_counter() - t0:.1f} s")


def run_sweep(args) -> None:
    from co_sim.runs.outputs import require_parquet
    from co_sim.studies.sweep import load_sweep, sweep

    load_sweep(args.config)  # the whole file checked before --out is made
    if args.format == "parquet":
        require_parquet()
    out = out_dir(args.out, ["results.csv", "results.parquet"], args.force)
    rows = sweep(args.config, out, args.scheduler, args.jobs, connect_timeout=args.connect_timeout,
                 batch=args.batch, formats=("csv", args.format), progress=not args.quiet)
    failed = [r for r in rows if r["status"] != "ok"]
    written = "results.csv" + (" and results.parquet" if args.format == "parquet" else "")
    print(f"{len(rows)} runs, {len(failed)} failed; wrote {written} in {out} "
          f"({(out / 'timing.txt').read_text().strip()})")


def add_animate(sub) -> None:
    p = sub.add_parser("animate", help="an animation of a run of airjet simulate: the jets, the detectors, the part",
                       description="Draw a run written by airjet simulate (RUN_DIR/trajectory.csv and summary.json) "
                                   "period by period: each nozzle with its command (red triangle: the jet's "
                                   "direction; grey: closed), the detectors lit when covered (when recorded), the "
                                   "part as its polygon turned by theta, the target, the time and the controller. "
                                   "GIF (Pillow) by default; MP4 when the name ends in .mp4 and ffmpeg is on the "
                                   "PATH. Real time by default: 1 s of plant is 1 s of video.")
    p.add_argument("run_dir", type=Path, help="a folder written by airjet simulate")
    p.add_argument("--out", type=Path, default=None,
                   help="the file, .gif or .mp4 (default RUN_DIR/animation.gif; animation_<k>.gif for run k of "
                        "several)")
    p.add_argument("--run", default=None, help="the run to draw, its number (1 first) or its label (default: all)")
    p.add_argument("--speed", type=real_time_factor, default=None, help="factor of real time (default 1: real time)")
    p.add_argument("--every", type=whole(1, 10_000, "periods per frame"), default=None,
                   help="one frame every N periods (default: the fewest giving frames of at least 0.04 s of "
                        "video, 4 at --speed 1: 25 frames per second; GIF viewers slow frames under 0.02 s down)")
    p.add_argument("--still", type=finite, default=None, metavar="T",
                   help="write one frame instead, the one at T s, as a PNG (default RUN_DIR/still.png)")
    add_quiet(p)
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(handler=run_animate)


def add_train(sub) -> None:
    from co_sim.core.tasks import TASKS

    p = sub.add_parser("train", help="train the semi-decentralized learners (paper, section 4), then evaluate them",
                       description="Train independent learners on a task through the FMU (the paper's settings by "
                                   "default: stabilization with Q-learning, 300 trials; conveying with Q(lambda), "
                                   "lambda 0.7, 1000 trials, biased by the conveying field), then run the greedy "
                                   "policy: figure 11 (pushes at 0, 2, 4 s) or figure 12 (x-speeds -10 .. -50 mm/s). "
                                   "Writes policy.npz, checkpoint.npz, history.csv, summary.json and the figure.")
    p.add_argument("--task", required=True, choices=[t.name for t in TASKS.values() if t.paper_training],
                   help="the task")
    p.add_argument("--algo", choices=["q", "qlambda"], default=None,
                   help="q: Q-learning (eq. 10); qlambda: Watkins's Q(lambda) (eq. 11) (default: the paper's)")
    p.add_argument("--trials", type=TRIALS, default=None,
                   help="learning episodes (default: the paper's, 300 or 1000; at most 10^6)")
    p.add_argument("--lam", type=finite, default=None, help="lambda of Q(lambda), in [0, 1] (default 0.7); "
                                                             "only with --algo qlambda")
    p.add_argument("--no-bias", action="store_true", help="conveying: learn from scratch, without the transient bias")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--seed", type=SEED, default=None, help="seed of every random draw (default 1)")
    g.add_argument("--seeds", type=SEED, nargs="+", default=None,
                   help="several seeds, trained together in one batch: DIR/seed-<s>/ each, and DIR/summary.json "
                        "with the distribution of the evaluation over the seeds")
    add_reading(p)
    p.add_argument("--checkpoint-every", type=TRIALS, default=50, help="episodes between checkpoints (default 50)")
    p.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.npz")
    add_quiet(p)
    add_out(p)
    p.set_defaults(handler=run_train)


def add_compare(sub) -> None:
    for name, text in (("compare", "every controller on every task, learned vs classical, one report (the main job)"),
                       ("reproduce", "every figure and table of the paper, with its trial counts (= compare --full)")):
        p = sub.add_parser(name, help=text, description=text + ". Writes DIR/REPORT.md, DIR/tables.md, the figures "
                                                               "and DIR/summary.json.")
        if name == "compare":
            g = p.add_mutually_exclusive_group()
            g.add_argument("--quick", action="store_true", help="reduced trial counts, under 5 minutes (default)")
            g.add_argument("--full", action="store_true", help="the paper's trial counts")
        add_jobs(p, "parallel processes (default: all cores)")
        p.add_argument("--seed", type=SEED, default=1, help="seed of every random draw (default 1)")
        add_reading(p)
        p.add_argument("--also-reading", nargs="*", default=None, metavar="NAME",
                       help="other readings compared the same way, their 'paper vs ours' tables side by side in the "
                            "report (default with the paper's counts: the other damping preset; none otherwise; "
                            "give the flag with no name for one reading only)")
        p.add_argument("--no-animations", action="store_true",
                       help="no animations (a faster report; by default one per controller and task, linked from "
                            "REPORT.md)")
        add_quiet(p)
        p.set_defaults(handler=run_compare)
        add_out(p)


def add_sweep(sub) -> None:
    p = sub.add_parser("sweep", help="a grid of runs from a TOML file, on local processes or a Dask cluster")
    p.add_argument("config", type=Path, help="the sweep file (TOML; see co_sim/studies/sweep.py)")
    add_scheduler(p)
    add_jobs(p, "local processes (default: all cores)")
    p.add_argument("--batch", type=BATCH, default=None,
                   help="at most this many runs (differing in their seed only) stepped together (default 32); "
                        "the results do not depend on it")
    p.add_argument("--format", choices=["csv", "parquet"], default="csv",
                   help="results.csv, or also results.parquet with the same columns and types (needs pyarrow: "
                        "pip install 'airjet[parquet]')")
    add_quiet(p)
    add_out(p)
    p.set_defaults(handler=run_sweep)


def add_games(sub) -> None:
    from airjet_ctrl.games import BENCH_LEARNERS, GAMES

    p = sub.add_parser("games", help="the cooperative-games bench: every independent learner on matrix and Markov "
                                     "games", description="Every learner (Q-learning, hysteretic, distributed "
                       "Q-learning, recursive FMQ, SOaN's variants) on cooperative matrix games and small Markov "
                       "games (airjet_ctrl.games): the share of runs whose final greedy joint policy is optimal. "
                       "Writes games.md, games.csv, summary.json.")
    p.add_argument("--runs", type=whole(1, 100_000, "--runs"), default=200, help="runs per cell (default 200)")
    p.add_argument("--episodes", type=whole(1, 10**6, "--episodes"), default=None,
                   help="episodes per run (default the protocol's, 5000)")
    p.add_argument("--seed", type=whole(0, MAX_SEED, "--seed"), default=1, help="seed of every draw (default 1)")
    p.add_argument("--learners", nargs="+", choices=list(BENCH_LEARNERS), default=None, metavar="NAME",
                   help="the learners (default all: " + ", ".join(BENCH_LEARNERS) + ")")
    p.add_argument("--games", nargs="+", choices=list(GAMES), default=None, metavar="NAME",
                   help="the games (default all: " + ", ".join(GAMES) + ")")
    add_jobs(p, "local processes (default: all cores)")
    p.add_argument("--doc", type=Path, default=None, metavar="FILE",
                   help="also write the table into FILE between its <!-- games:begin --> and <!-- games:end --> "
                        "lines (docs/GAMES.md)")
    add_quiet(p)
    add_out(p)
    p.set_defaults(handler=run_games)


def add_table1(sub) -> None:
    p = sub.add_parser("table1", help="the paper's table 1 and figure 15: fully decentralized conveying",
                       description="Learn the conveying-local task from scratch with Q-learning, hysteretic "
                                   "Q-learning and SOaN (runs x episodes each, in parallel processes) and write "
                                   "the table of success percentages beside the paper's, and figure 15.")
    p.add_argument("--eval-episodes", type=whole(0, 10_000, "--eval-episodes"), default=100,
                   help="fixed starts on which each run's final greedy policy is evaluated after learning (default "
                        "100; 0: none)")
    p.add_argument("--runs", type=int, default=5, help="independent runs per algorithm (default 5)")
    p.add_argument("--episodes", type=int, default=400, help="learning episodes per run (default 400)")
    add_jobs(p, "parallel processes (default: all cores)")
    p.add_argument("--batch", type=BATCH, default=None,
                   help="runs stepped together in one process (default: the runs split over the "
                        "processes); the results do not depend on it")
    add_reading(p)
    p.add_argument("--seed", type=SEED, default=1, help="seed of every random draw (default 1)")
    add_quiet(p)
    add_out(p)
    p.set_defaults(handler=run_table1)


def add_readings(sub) -> None:
    p = sub.add_parser("readings", help="the readings study: every claim of the paper under each reading and K",
                       description="For each reading (--readings) and each K of a log grid from 2.75e-3 to 2.75 m, "
                                   "over several training seeds, run the paper's experiments with its trial counts "
                                   "and check every claim against a stated criterion (co_sim/studies/study.py). Writes "
                                   "claims.md, claims.csv, per_seed.csv, claims_vs_K.png and summary.json.")
    p.add_argument("--seeds", type=whole(1, 100, "--seeds"), default=5, help="training seeds per reading (default 5)")
    p.add_argument("--quick", action="store_true",
                   help="reduced trial counts (100, 300, table 1 3 x 150) instead of the paper's")
    p.add_argument("--readings", nargs="+", default=None, metavar="NAME",
                   help="the readings studied (default: all presets)")
    p.add_argument("--vary", action="append", default=None, metavar="NAME=V1,V2,...",
                   help="each reading also with each of these values of an open choice, of an FMU parameter "
                        "(fmu.NAME, SI) or of a learner's "
                        "hyper-parameter (alpha, gamma, epsilon: every learner's; lam, trace_threshold, bias: the "
                        "conveying Q(lambda)'s; beta: hysteretic Q-learning's), e.g. --vary soan_alpha_f=0.01,0.2 "
                        "--vary beta=0.005,0.05 (repeatable; one changed at a time, or every combination with "
                        "--cross)")
    p.add_argument("--choice", action="append", default=None, metavar="NAME=VALUE",
                   help="an open choice set on every row, on top of its reading (e.g. --choice "
                        "decision_rule=on-change); repeatable; recorded in the outputs")
    p.add_argument("--cross", action="store_true",
                   help="the rows are every combination of the --vary values (e.g. each SOaN variant at each "
                        "alpha_f), not one change at a time")
    p.add_argument("--claims", nargs="+", default=None, metavar="CLAIM",
                   help="only these claims and the runs they need ('figure 6', 'figure 8', 'figure 11', "
                        "'figure 12', 'table 1', 'figure 15', 'table 1, greedy', 'dynamic VF'; default all)")
    p.add_argument("--k-grid", type=whole(0, 64, "--k-grid"), default=8,
                   help="values of the log grid of K from 2.75e-3 to 2.75 m (default 8; 0: none)")
    add_jobs(p, "local processes (default: all cores)")
    add_scheduler(p)
    p.add_argument("--format", choices=["csv", "parquet"], default="csv",
                   help="the CSV tables, or also claims.parquet and per_seed.parquet, typed (needs pyarrow: pip "
                        "install 'airjet[parquet]')")
    add_quiet(p)
    add_out(p)
    p.set_defaults(handler=run_readings)
