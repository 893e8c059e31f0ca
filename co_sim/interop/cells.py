"""The learning cells' exports and bundle (section 5.1): the third floor of the cells' wing.

:func:`export_learning_fmi` writes the learning loops as FMUs and SSPs with their READMEs
(``airjet export --as fmu --learning``, ``--as ssp``); :func:`bundle_cells` the partner bundle of
the learning cells (``airjet bundle --learning``).  The floors below: :mod:`~co_sim.interop.cell_record`
(the C, recorded and replayed) and :mod:`~co_sim.interop.cell_loops` (the learning FMUs and their
FMI loops); their public names are re-exported here, the callers' one address for the cells.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from airjet_ctrl.local import OptionsController
from airjet_gen.controllers import ExportError
from co_sim.core.plant import fmu_period

from .cell_loops import (
    build_learning_fmu,
    episode_parameters,
    learning_ssp,
    native_learning,
    per_cell_ssp,
    run_learning_fmi3,
    run_learning_fmpy,
    run_learning_fmpy_ssp,
    run_learning_libcosim,
    run_per_cell_libcosim,
)
from .cell_record import (
    QEMU_BOARDS,
    CellRecord,
    ReplayResult,
    cell_config,
    continued_controller,
    export_cells,
    export_learning,
    learner_tables,
    record_learning,
    run_replay,
    write_cells,
)

__all__ = ["LEARNING_FILES", "bundle_cells", "export_learning_fmi", "QEMU_BOARDS", "CellRecord", "ReplayResult",
           "cell_config", "continued_controller", "export_cells", "export_learning", "learner_tables",
           "record_learning", "run_replay", "write_cells", "build_learning_fmu", "episode_parameters", "learning_ssp",
           "native_learning", "per_cell_ssp", "run_learning_fmi3", "run_learning_fmpy", "run_learning_fmpy_ssp",
           "run_learning_libcosim", "run_per_cell_libcosim"]

LEARNING_FILES = {"fmu": ["AirJetLearningController.fmu", "fmi3"],
                  "ssp": ["AirJetLearningController.fmu", "fmi3", "AirJetLearningLoop.ssp", "episodes.csv",
                          "reference.npz", "README.md"],
                  "ssp-per-cell": ["AirJetLearningCell.fmu", "AirJetReward.fmu", "fmi3", "AirJetLearningCells.ssp",
                                   "episodes.csv", "reference.npz", "README.md"]}

_LOOP_README = """# AirJet's learning loop for any FMI master

Written by `airjet export --as ssp --learning` ({source}, reading {reading}).

| file | what it is |
|---|---|
| `AirJetLearningController.fmu` | FMI 2.0 co-simulation: the surface's {n_cells} learning cells ({learner}, \
decision rule {decide}), whose tables learn during the run |
| `fmi3/AirJetLearningController.fmu` | the same cells, FMI 3.0 co-simulation (sensor and valve as arrays: they \
connect to the plant's FMI 3.0 build) |
| `AirJetLearningLoop.ssp` | SSP 1.0: the plant FMU and the learning FMU, connected name to name (valves, detectors, \
x, y), stepped every {period:g} s (libcosim: `CosimExecution.from_ssp_file`) |
| `episodes.csv` | the plant's start of each episode as AirJet's loop draws it (seed {seed}): one row per episode, \
the plant parameters to set before it |
| `reference.npz` | AirJet's own loop over those episodes (command_delay = 1): `valves_k`, `state_k` (mm, rad, mm/s, \
rad/s after each period) of episode k, and the cells' tables after the last |

## One episode is one run

1. Set the plant's parameters from row k of `episodes.csv`; set the learning FMU's `seed` to {seed}, its `tables_in`
   to the file the previous episode wrote (empty for the first) and `tables_out` to a new file.
2. Step the loop until the learning FMU's output `done` is true: the centre left the surface (a terminal state) or
   `max_periods` = {max_periods} periods passed. The cells write `tables_out` when the episode ends.

In a Jacobi master (libcosim, fmpy's SSP runner) the plant applies over period k the command of the sample at
t_(k-1): AirJet's `command_delay` = 1. The reward (eq. 13) and the episode's end come from the plant's x and y, which
the learning FMU reads in the same exchange as the detectors, so the cells learn the period that ended before they
choose the next command, as AirJet's loop does. A master whose clock counts periods (t_k = k T) gives AirJet's loop
bit for bit: states, commands and tables (`tests/interop/test_learning_fmu.py`); libcosim, whose clock keeps integer
nanoseconds, gives the same commands, states within 1e-8 mm and tables within a few units in their last places.

The FMU state (`fmi2GetFMUstate`, `fmi2SerializeFMUstate`) holds every cell's tables and the run: a master can
save and restore learning at any step.
"""

_PER_CELL_README = """# AirJet's decentralized learning loop, one FMU per cell

Written by `airjet export --as ssp --learning --per-cell` ({source}, reading {reading}).

| file | what it is |
|---|---|
| `AirJetLearningCell.fmu` | FMI 2.0 co-simulation: one learning cell ({learner}, decision rule {decide}); inputs \
`bit[1..5]` (its view's detectors), `reward`, `call`, `flags`; output `valve`; parameter `cell` (its index) |
| `AirJetReward.fmu` | FMI 2.0 co-simulation: eq. (13) and the episode's clock from the plant's x and y, broadcast to \
the cells as `call`, `flags` (start 1, end 2, terminal 4) and `reward` |
| `fmi3/AirJetLearningCell.fmu`, `fmi3/AirJetReward.fmu` | the same two FMUs for FMI 3.0 importers (the \
cell's bits as `bit_1` .. `bit_5`; `valve` Int8, `flags` Int32), the same commands and rewards bit for bit |
| `AirJetLearningCells.ssp` | SSP 1.0: the plant, the reward FMU and {n_cells} cell FMUs, cell i's bits connected to \
its view's detectors and its valve to the plant's valve[i + 1], stepped every {period:g} s |
| `episodes.csv` | the plant's start of each episode as AirJet's loop draws it (seed {seed}) |
| `reference.npz` | AirJet's own loop over those episodes under command_delay = 2: `valves_k`, `state_k` of episode k, \
and the cells' tables after the last |

## One episode is one run

Set the plant's parameters from row k of `episodes.csv`; each cell's `seed` to {seed}, `tables_in` to the file it
wrote the episode before (empty for the first) and `tables_out` to a new file. Step until a cell's `done` is true.

## Timing

In a Jacobi master (libcosim) the reward FMU's outputs at t_k come from its sample at t_(k-1), a period behind the
detectors: a broadcast reward that arrives a period late. Each cell therefore makes the call due with the bits of
the step before (the sample the reward belongs to), and a command acts two periods after its sample: AirJet's loop
under command_delay = 2, which this loop gives command for command (`tests/interop/test_learning_fmu.py`, 50 episodes in
libcosim). The surface's single learning FMU (`airjet export --as ssp --learning`) reads x and y itself and runs
under command_delay = 1.
"""


def export_learning_fmi(out: Path, controller: OptionsController, reading, as_: str, *, source: str, seed: int = 1,
                        episodes: int = 50) -> list[Path]:
    """``airjet export --as fmu|ssp --learning``: the learning controller FMU, or the learning loop as SSP with the
    episodes' starts and AirJet's own loop over them (the reference a master's run must give); ``ssp-per-cell``:
    the loop of one FMU per cell and the reward FMU."""
    from co_sim.runs.lifecycle import OutputFolder, graceful_stop

    if as_ not in LEARNING_FILES:
        raise ExportError(f"--as {as_!r}: the learning cells are exported as c, fmu or ssp")
    with graceful_stop(), OutputFolder(out, "export") as folder:
        _write_learning_fmi(folder.stage, controller, reading, as_, source=source, seed=seed, episodes=episodes)
        written = sorted(p.relative_to(folder.stage) for p in folder.stage.rglob("*") if p.is_file())
        folder.commit()
    return [out / p for p in written]


def _write_learning_fmi(stage: Path, controller: OptionsController, reading, as_: str, *, source: str, seed: int,
                        episodes: int) -> None:
    import copy
    import csv

    stage.mkdir(parents=True, exist_ok=True)
    continues = source.startswith("policy")
    task = reading.task("conveying-local")
    period = fmu_period(task.fmu)
    if as_ == "ssp-per-cell":
        cell = build_learning_fmu(stage / "AirJetLearningCell.fmu", controller, reading, continues=continues,
                                  seed=seed, kind="AirJetLearningCell")
        reward = build_learning_fmu(stage / "AirJetReward.fmu", controller, reading, continues=continues,
                                    kind="AirJetReward")
        per_cell_ssp(stage / "AirJetLearningCells.ssp", cell, reward, reading)
        (stage / "fmi3").mkdir()  # the same FMUs for FMI 3.0 importers (the SSP connects the FMI 2.0 ones)
        build_learning_fmu(stage / "fmi3" / "AirJetLearningCell.fmu", controller, reading, continues=continues,
                           seed=seed, kind="AirJetLearningCell3")
        build_learning_fmu(stage / "fmi3" / "AirJetReward.fmu", controller, reading, continues=continues,
                           kind="AirJetReward3")
    else:
        fmu = build_learning_fmu(stage / "AirJetLearningController.fmu", controller, reading,
                                 continues=continues, seed=seed)
        (stage / "fmi3").mkdir()
        build_learning_fmu(stage / "fmi3" / "AirJetLearningController.fmu", controller, reading, continues=continues,
                           seed=seed, kind="AirJetLearningController3")
    if as_ == "ssp":
        learning_ssp(stage / "AirJetLearningLoop.ssp", fmu, reading)
    if as_ != "fmu":
        rows = [{"episode": k, **episode_parameters(reading, seed, k)} for k in range(episodes)]
        with open(stage / "episodes.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        learner = copy.deepcopy(controller)
        runs = native_learning(learner, reading, episodes, seed, command_delay=2 if as_ == "ssp-per-cell" else 1)
        L = learner.learners
        arrays = {f"{k}_{i}": r[k] for i, r in enumerate(runs) for k in ("valves", "state")}
        arrays.update({f"tables_{k}": np.asarray(v) for k, v in learner_tables(L).items()})
        np.savez_compressed(stage / "reference.npz", **arrays)
        (stage / "README.md").write_text((_LOOP_README if as_ == "ssp" else _PER_CELL_README).format(
            source=source, reading=reading.name, n_cells=L.n_agents, learner=L.kind, decide=controller.decide,
            period=period, seed=seed, max_periods=int(round(task.max_duration / period))))


_BUNDLE_README = """# AirJet learning cells: a bundle for a cell designer

Written by `airjet bundle --learning` ({source}, reading {reading}). A cell of the smart surface is one nozzle, its
five detectors and its processing unit; here is everything to make it learn on its own chip, and to check it in an
FMI tool first.

| folder | what it is |
|---|---|
| `c/` | the cell's C (the same `learn_cell.c` as AirJet's training path), its settings, a recorded learning run of \
one cell and the replay harness for a workstation and a bare-metal Cortex-M (`c/README.md`) |
| `fmu/` | the surface's cells as one learning controller FMU, its SSP loop with the plant, the episodes' starts and \
AirJet's own run of them (`fmu/README.md`) |
| `cells/` | the decentralized loop, one FMU per cell and a reward FMU, as SSP (`cells/README.md`) |

## A cell's inputs and output, every period ({period:g} s)

- in: its five detector bits (`b0 + 2 b1 + 4 b2 + 8 b3 + 16 b4`, ordered along its nozzle's +axis), the broadcast
  reward of the period that ended (eq. 13), and the episode's flags (start, end, terminal);
- out: its valve command, -1, 0 (closed) or +1;
- once: its index on the surface and the seed words that name the episodes (its exploration draws come from them,
  so the cells of a surface need no communication besides the broadcast).

## Memory and time budget

{budget}

## Checking a port

Build `c/` for the target with `-std=c99 -ffp-contract=off`, link the harness (`cell_replay.c` with `cell_host.c`
or `cortex_m_start.c`, `cortex_m.ld`), run it: it replays the recorded calls and says `result: PASS` when every
command and every table value equals the Python reference's, bit for bit. `c/README.md` has the commands, qemu's
included.
"""


def _budget(folder: Path) -> str:
    """The cell's measured budget on Cortex-M0+ and M4 (qemu-system-arm), or how to measure it where the tools lack."""
    import shutil as _shutil

    if not (_shutil.which("arm-none-eabi-gcc") and _shutil.which("qemu-system-arm")):
        return ("Not measured on the machine that wrote this bundle (gcc-arm-none-eabi or qemu-system-arm missing): "
                "`python benchmarks/bench_cells.py` in AirJet measures it; docs/CELLS.md has its numbers.")
    lines = ["Measured when this bundle was written (qemu-system-arm; instructions per period call, the soft "
             "double precision of libgcc included):", "",
             "| target | replay | code, B (with libgcc) | state + stack of a call, B | instructions: median / max |",
             "|---|---|---:|---:|---|"]
    for target in ("cortex-m0plus", "cortex-m4"):
        r = run_replay(folder, target, count_instructions=True)
        _shutil.rmtree(folder / f"build-{target}", ignore_errors=True)
        objs = r.sizes["objects"]
        code = sum(objs[n]["text"] for n in ("learn_cell.o", "learning_cell.o", "airjet_learning_config.o"))
        ins = np.array(r.instructions)
        lines.append(f"| {target} | {'PASS' if r.passed else 'FAIL'} | {code:,} ({r.linked_code_bytes:,}) | "
                     f"{r.cell_state_bytes:,} + {r.period_stack_bytes:,} | {int(np.median(ins)):,} / {ins.max():,} |")
    return "\n".join(lines)


def bundle_cells(out: Path, controller: OptionsController, reading, *, source: str, seed: int = 1,
                 calls: int = 1000, episodes: int = 10) -> list[Path]:
    """``airjet bundle --learning``: ``c/`` (:func:`export_cells`), ``fmu/`` and ``cells/``
    (:func:`export_learning_fmi`) and a README for a cell designer with the cell's measured budget."""
    from co_sim.runs.lifecycle import OutputFolder, graceful_stop

    with graceful_stop(), OutputFolder(out, "bundle") as folder:
        stage = folder.stage
        write_cells(stage, controller, reading, source=source, seed=seed, calls=calls)
        _write_learning_fmi(stage / "fmu", controller, reading, "ssp", source=source, seed=seed, episodes=episodes)
        _write_learning_fmi(stage / "cells", controller, reading, "ssp-per-cell", source=source, seed=seed,
                            episodes=episodes)
        (stage / "README.md").write_text(_BUNDLE_README.format(
            source=source, reading=reading.name, period=fmu_period(reading.task("conveying-local").fmu),
            budget=_budget(stage / "c")))
        written = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file())
        folder.commit()
    return [out / p for p in written]


