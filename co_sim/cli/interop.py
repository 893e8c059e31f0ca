"""The commands of the outside world: export, bundle, fmu-info, modelica-check."""

from __future__ import annotations

from pathlib import Path

from .options import SEED, UsageError, add_out, add_reading, finite, out_dir, reading_of


def add_cell_learner(p) -> None:
    """``--learner``: the learning cells' rule, one of the decentralized task's learners."""
    from co_sim.core.tasks import get_task

    p.add_argument("--learner", default=None, choices=list(get_task("conveying-local").learners),
                   help="--learning: the cells' learner, fresh tables (default soan)")

def run_partner(args) -> None:
    """``airjet export`` and ``airjet bundle`` (co_sim.interop.export): every check before --out is touched."""
    from co_sim.core.tasks import get_task
    from co_sim.interop.export import BUILTIN, bundle, export, exportable
    from co_sim.studies.readings import DEFAULT_READING

    if args.learning:
        return run_learning_export(args)
    if args.command == "bundle" and (args.policy is None or args.learner is not None):
        raise UsageError("bundle: expected --policy FILE (a policy file or a built-in controller); --learner goes "
                         "with --learning" if args.policy is None else "bundle: --learner goes with --learning")
    if args.command == "export" and (args.source is None or args.policy is not None or args.learner is not None
                                     or args.choice or args.calls is not None or args.episodes is not None
                                     or args.per_cell):
        raise UsageError("expected a policy file or a built-in controller (pvf, dvf) to export; --policy, "
                         "--learner, --choice, --calls, --episodes and --per-cell go with --learning"
                         if args.source is None else
                         "--policy, --learner, --choice, --calls, --episodes and --per-cell go with --learning (the "
                         "learning cells); "
                         "a frozen policy is the positional source")
    source = args.source if args.command == "export" else args.policy
    params = reading = None
    if source in BUILTIN and args.task is not None:  # the plant a built-in controller is designed for
        in_force = reading_of(args, [get_task(args.task).fmu])
        params, reading = in_force.parameters_in_force, in_force.name
    elif source not in BUILTIN and (args.reading != DEFAULT_READING or args.param):
        raise UsageError("--reading / --param: a policy file carries the reading it was trained under (its FMU "
                         "parameters go with it); they apply to the built-in controllers (pvf, dvf) only")
    ex = exportable(source, args.task, params, reading)  # a refused source writes nothing, not even the folder
    note = ex.timing_note(args.as_ if args.command == "export" else "ssp")
    if note:  # information, not an error: stdout (stderr carries one line only, an error or a stop)
        print(note, flush=True)
    names = {"c": ["c"], "fmu": ["AirJetController.fmu"], "ssp": ["AirJetController.fmu", "AirJetClosedLoop.ssp"]}
    wanted = names[args.as_] if args.command == "export" else ["README.md", "c", "AirJetController.fmu"]
    out = out_dir(args.out, wanted, args.force)
    if args.command == "export":
        files = export(source, args.as_, out, task=args.task, seed=args.seed, parameters=params, reading=reading)
    else:
        files = bundle(source, out, task=args.task, seed=args.seed, parameters=params, reading=reading)
    print(f"wrote {len(files)} files in {out}: " + ", ".join(sorted({str(f.relative_to(out)).split('/')[0]
                                                                      for f in files})))


def run_learning_export(args) -> None:
    """``airjet export --as c --learning``: the learning cells (co_sim.interop.cells), checked before --out is made."""
    from co_sim.core.plant import fmu_layout
    from co_sim.core.tasks import get_task
    from co_sim.interop.cells import (
        LEARNING_FILES,
        bundle_cells,
        continued_controller,
        export_cells,
        export_learning_fmi,
    )
    from co_sim.studies.training import make_local_controller

    bundle = args.command == "bundle"
    if getattr(args, "task", None) is not None:
        raise UsageError(f"--task {args.task}: the learning cells are the conveying-local task's, whatever --task "
                         "says; drop --task with --learning")
    if not bundle and args.source is not None:
        raise UsageError(f"--learning: {args.source!r}: a learning export takes no positional source; continue a "
                         "trained policy with --policy FILE, or start fresh cells of --learner")
    if bundle:  # the bundle writes every form; the export's form options do not apply
        args.as_, args.calls, args.episodes, args.per_cell = "bundle", None, None, False
    if args.policy is not None and args.learner is not None:
        raise UsageError("--policy and --learner: a policy file names its own learner; give one of them")
    calls = 1000 if args.calls is None else args.calls
    if not 1 <= calls <= 100_000:
        raise UsageError(f"--calls {calls}: expected a number of recorded period calls in [1, 100000]")
    if args.calls is not None and args.as_ != "c":
        raise UsageError(f"--calls: the record of the C export's replay harness (--as c), not of --as {args.as_}")
    episodes = 50 if args.episodes is None else args.episodes
    if not 1 <= episodes <= 10_000:
        raise UsageError(f"--episodes {episodes}: expected a number of episodes in [1, 10000]")
    if args.episodes is not None and args.as_ != "ssp":
        raise UsageError("--episodes: the episodes of the SSP's reference (--as ssp)")
    if args.per_cell and args.as_ != "ssp":
        raise UsageError(f"--per-cell: the loop of one FMU per cell is an SSP (--as ssp), not --as {args.as_}")
    task = get_task("conveying-local")
    reading = reading_of(args, [task.fmu])
    layout = fmu_layout(task.fmu)
    if args.policy is not None:  # a refused file: before --out is made
        controller, source = continued_controller(args.policy, layout), f"policy {Path(args.policy).name}"
    else:
        algo = args.learner or "soan"
        controller, source = make_local_controller(algo, layout, choices=reading.choices), f"fresh {algo}"
    if bundle:
        out = out_dir(args.out, ["README.md", "c", "fmu", "cells"], args.force)
        files = bundle_cells(out, controller, reading, source=source, seed=args.seed)
        print(f"wrote {len(files)} files in {out}: c/ (the cell's C and its replay harness), fmu/ and cells/ "
              "(the learning loops as SSP), README.md")
        return
    if args.as_ == "c":
        out = out_dir(args.out, ["c"], args.force)
        files = export_cells(out, controller, reading, source=source, seed=args.seed, calls=calls)
        print(f"wrote {len(files)} files in {out / 'c'}: the learning cells' C, a record of {calls}+ period calls "
              "and its replay harness (README.md)")
        return
    as_ = "ssp-per-cell" if args.per_cell else args.as_
    out = out_dir(args.out, LEARNING_FILES[as_], args.force)
    files = export_learning_fmi(out, controller, reading, as_, source=source, seed=args.seed, episodes=episodes)
    print(f"wrote {len(files)} files in {out}: " + ", ".join(_labelled(p.relative_to(out)) for p in files))


def _labelled(path: Path) -> str:
    """A written file as the export's line names it: its folder, and for an FMU the FMI version it is."""
    if path.suffix != ".fmu":
        return str(path)
    return f"{path} (FMI {'3.0' if path.parts[0].startswith('fmi3') else '2.0'})"


def modelica_check(rtol: float, limit: float | None) -> int:
    """Run the Modelica package and the FMU on the same scenarios; print the differences.

    Exit code 0 when every scenario is within its limits (the per-scenario table of
    :data:`co_sim.interop.modelica_check.SCENARIOS`, measured at rtol 1e-9), or within ``limit``
    (m, every scenario) when given; 1 otherwise.
    """
    from co_sim.interop.modelica_check import DEFAULT_RTOL, check, format_table

    if not (0 < rtol < 1e-2):
        raise UsageError(f"--rtol {rtol}: expected a relative tolerance in (0, 0.01)")
    if limit is not None and not (limit > 0):
        raise UsageError(f"--limit {limit}: expected a positive position difference, m")
    if limit is None and rtol != DEFAULT_RTOL:
        raise UsageError(f"--rtol {rtol:g}: the per-scenario limits hold at rtol {DEFAULT_RTOL:g}; "
                         "pass --limit M (m) to judge another tolerance")
    results = check(rtol=rtol, atol=rtol * 1e-3)
    print(format_table(results))
    if limit is None:
        over = [r.name for r in results if not r.within_limits]
        print("every scenario within its limits" if not over else f"OVER its limits: {', '.join(over)}")
        return 0 if not over else 1
    worst = max(r.max_position_difference for r in results)
    print(f"largest position difference {worst:.2e} m ({'within' if worst <= limit else 'OVER'} {limit:g} m)")
    return 0 if worst <= limit else 1


def run_modelica_check(args) -> int:
    return modelica_check(args.rtol, args.limit)


def run_fmu_info(args) -> None:
    from co_sim.interop.fmu_info import fmu_info, fmu_where

    if args.file is None and not args.where:
        raise UsageError("expected an .fmu file (or surface / strip), or --where")
    if args.where:
        print(fmu_where())
    if args.file is not None:
        print(fmu_info(args.file))


def add_fmu_info(sub) -> None:
    p = sub.add_parser("fmu-info", help="print an FMU's identity, platforms, parameters, inputs and outputs")
    p.add_argument("file", type=Path, nargs="?", default=None,
                   help="the .fmu file, or surface / strip for the FMU in use")
    p.add_argument("--where", action="store_true",
                   help="print where the FMUs in use live and which rule chose the folder (AIRJET_FMU_DIR, "
                        "the checkout's build/, or the installed package)")
    p.set_defaults(handler=run_fmu_info)


def run_check(args) -> None:
    """``airjet check``: each file's verdict on stdout (the reason of the reader that would refuse it); exit 2 with
    one line if any is refused."""
    from co_sim.studies.files import guess_kind, why_refused

    refused = 0
    for path in args.files:
        kind = args.kind or guess_kind(path)
        reason = why_refused(path, kind, fmu=args.fmu)
        print(f"{path}: {kind}: " + ("accepted" if reason is None else f"refused: {reason}"), flush=True)
        refused += reason is not None
    if refused:
        raise UsageError(f"{refused} of {len(args.files)} file(s) refused (the reasons are above, on stdout)")


def add_check(sub) -> None:
    from co_sim.studies.files import KINDS

    p = sub.add_parser("check", help="say whether AirJet accepts a file (policy, checkpoint, sweep, run folder, "
                                     "layout, thrust map, FMU, FMU state, learning tables) and, if not, why",
                       description="Check files as the commands that read them would, with the same reader and the "
                       "same message: " + "; ".join(f"{k}: {v}" for k, v in KINDS.items()) + ". Nothing is written. "
                       "Exit 0 if every file is accepted, 2 if any is refused.")
    p.add_argument("files", nargs="+", type=Path, help="the files (a run: its folder)")
    p.add_argument("--kind", choices=list(KINDS), default=None,
                   help="the kind of every file (default: told from each one's name and tables)")
    p.add_argument("--fmu", default=None,
                   help="a policy or checkpoint: the FMU whose layout it must fit; an FMU state: the FMU that reads "
                        "it (a path, surface or strip; default: that of the task its record names, or of the model "
                        "the state's header names)")
    p.set_defaults(handler=run_check)


def add_export(sub) -> None:
    from co_sim.core.tasks import TASKS
    from co_sim.interop.export import BUILTIN, FORMATS

    p = sub.add_parser("export", help="a trained policy or a classical controller as C, a controller FMU or an SSP "
                                      "closed loop", description="Export a controller for hardware and FMI tools: "
                       "--as c (freestanding C99: per-period and per-cell calls, const tables, provenance), --as fmu "
                       "(FMI 2.0 co-simulation controller FMU, inputs named after the plant's outputs, outputs "
                       "valve[i]) or --as ssp (SSP 1.0: plant FMU + controller FMU + connections + the plant FMU's "
                       "step, with AirJet's own trajectory of the same loop). A learned policy is frozen first "
                       "(airjet_ctrl.frozen).")
    p.add_argument("source", nargs="?", default=None,
                   help="a policy file (.npz of airjet train or airjet table1's policies/) or a built-in controller: "
                        + "; ".join(f"{k}: {v}" for k, v in BUILTIN.items()) + " (none with --learning)")
    p.add_argument("--as", dest="as_", required=True, choices=list(FORMATS), help="what to write")
    p.add_argument("--task", default=None, choices=list(TASKS),
                   help="the task of a built-in controller (a policy file names its own)")
    p.add_argument("--seed", type=SEED, default=1,
                   help="--as ssp: seed of the episode's start; --learning: seed of the recorded episodes, the "
                        "words of the cells' episode keys (default 1)")
    p.add_argument("--learning", action="store_true",
                   help="with --as c: the learning cells of the fully decentralized controller (conveying-local): "
                        "the C that learns online on each cell's chip, the same source as the training path's "
                        "learner, with a recorded run and its replay harness (docs/CELLS.md)")
    add_cell_learner(p)
    p.add_argument("--policy", default=None, help="--learning: continue learning from this trained local policy")
    p.add_argument("--calls", type=int, default=None,
                   help="--learning --as c: period calls to record for the replay harness (whole episodes; "
                        "default 1000)")
    p.add_argument("--episodes", type=int, default=None,
                   help="--learning --as ssp: episodes of the loop's start table and AirJet's reference (default 50)")
    p.add_argument("--per-cell", action="store_true",
                   help="--learning --as ssp: one FMU per cell and a reward FMU (the decentralized loop; AirJet's "
                        "command_delay = 2) instead of the surface's one learning FMU")
    add_reading(p)
    add_out(p)
    p.set_defaults(handler=run_partner)


def add_bundle(sub) -> None:
    from co_sim.core.tasks import TASKS
    from co_sim.interop.export import BUILTIN
    p = sub.add_parser("bundle", help="everything a hardware partner needs for one policy: plant FMUs, controller "
                                      "FMU, SSP closed loop, C sources, README",
                       description="Write a partner bundle for a trained policy (or a built-in controller with "
                                   "--task): the plant FMUs (FMI 2.0 and 3.0), the controller FMU, the closed loop "
                                   "as SSP with AirJet's own trajectory of it, the freestanding C and a README.")
    p.add_argument("--policy", default=None, help="a policy file, or a built-in controller: " + ", ".join(BUILTIN)
                   + "; with --learning: a trained local policy the cells continue from (default: fresh cells)")
    p.add_argument("--task", default=None, choices=list(TASKS), help="the task of a built-in controller")
    p.add_argument("--learning", action="store_true",
                   help="the learning cells for a cell designer: their C with the replay harness (c/), the learning "
                        "loops as SSP (fmu/: the surface's learning FMU; cells/: one FMU per cell) and a README with "
                        "the cell's measured memory and time on Cortex-M (docs/CELLS.md)")
    add_cell_learner(p)
    p.add_argument("--seed", type=SEED, default=1, help="seed of the closed loop's episode start (default 1)")
    add_reading(p, choices=False)
    add_out(p)
    p.set_defaults(handler=run_partner)


def add_modelica_check(sub) -> None:
    p = sub.add_parser("modelica-check", help="compare the Modelica package (rumoca) with the FMU on the examples")
    p.add_argument("--rtol", type=finite, default=1e-9, help="relative tolerance of both runs (default 1e-9)")
    p.add_argument("--limit", type=finite, default=None,
                   help="largest position difference accepted in every scenario, m (default: each scenario's "
                        "own limit, measured at rtol 1e-9)")
    p.set_defaults(handler=run_modelica_check)
