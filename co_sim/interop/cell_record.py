"""The learning cells' C, recorded and replayed (section 5.1): the first floor of the cells' wing.

``airjet export --as c --learning`` writes the C that learns on each cell's own chip: the same
source files as the training path's learner step (``learn_cell.c``, ``learning_cell.c``), the
learner's settings, and a replay harness with a recorded learning run.  This module:

* records one learning run of the fully decentralized controller, as each cell sees it:
  every period call's five detector bits per cell, the broadcast reward, the episode flags, the
  commands and, at the end, the tables of the Python reference (:func:`record_learning`);
* writes the export (:func:`export_learning`, :func:`export_cells`);
* builds and runs the replay harness on the workstation, on aarch64 under qemu-user and on a
  bare-metal Cortex-M under qemu-system-arm, and counts the instructions a period takes there
  (:func:`run_replay`).

The wing: :mod:`~co_sim.interop.cell_record` (this), then :mod:`~co_sim.interop.cell_loops` (the
learning FMUs and the FMI loops that run them), then :mod:`~co_sim.interop.cells` (the exports of
the loops and the partner bundle); each imports only the ones before it.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from airjet_ctrl.controller import Controller
from airjet_ctrl.learners import SOaN
from airjet_ctrl.local import OptionsController, local_observations
from airjet_ctrl.native import CELL_FLAGS, rule_values
from airjet_ctrl.randomness import CounterStream, episode_key
from airjet_gen import learning_cells as gen
from airjet_gen.controllers import ExportError

__all__ = ["QEMU_BOARDS", "CellRecord", "ReplayResult", "cell_config", "continued_controller", "export_cells",
           "export_learning", "learner_tables", "record_learning", "run_replay", "write_cells"]

#: the qemu-system-arm board each bare-metal target runs on (micro:bit: Cortex-M0, the same ARMv6-M
#: instruction set as the M0+; MPS2 AN386: Cortex-M4)
QEMU_BOARDS = {"cortex-m0plus": "microbit", "cortex-m4": "mps2-an386"}


@dataclass
class CellRecord:
    """A learning run as the cells see it: one row per period call (:mod:`airjet_ctrl.native`'s ``LearningCell``)."""

    bits: np.ndarray       #: (N, M) uint8: each cell's omega at the call
    rewards: np.ndarray    #: (N,) the broadcast reward of the period that ended (0 at a start)
    flags: np.ndarray      #: (N,) uint8: CELL_FLAGS
    commands: np.ndarray   #: (N, M) int8: the reference's commands (0 at an end)
    key_words: tuple       #: an episode's key: ``episode_key(*key_words, episode)``
    tables: dict           #: the reference's final tables: Q, Qmax, F, E, visited (M, 32, 3), greedy (M, 32)
    provenance: dict = field(default_factory=dict)

    @property
    def n_calls(self) -> int:
        return len(self.rewards)

    def busiest_cell(self) -> int:
        """The cell that decides most often (its replay exercises the learner most)."""
        return int(np.argmax((self.bits != 0).sum(axis=0)))


class _Recorder(Controller):
    """Runs a local controller and writes down its period calls as a cell sees them."""

    observation = "detectors"

    def __init__(self, inner: OptionsController) -> None:
        self.inner, self.n_nozzles = inner, inner.n_nozzles
        self.rows: list[list] = []  # [bits (M,), reward, flags, commands (M,)]
        self._starting = False

    def _omega(self, detectors) -> np.ndarray:
        return local_observations(np.asarray(detectors, dtype=bool), self.inner.view).astype(np.uint8)

    def reset(self, rng=None) -> None:
        self.inner.reset(rng)
        self._starting = True

    def act(self, obs):
        a = np.asarray(self.inner.act(obs), dtype=np.int8)
        if self._starting:
            self.rows.append([self._omega(obs), 0.0, CELL_FLAGS["start"], a])
            self._starting = False
        else:  # the call that learned the period that ended (learn) acts on the same bits
            self.rows[-1][3] = a
        return a

    def learn(self, reward, next_obs, terminated, truncated) -> None:
        self.inner.learn(reward, next_obs, terminated, truncated)
        end = CELL_FLAGS["end"] | (CELL_FLAGS["terminal"] if terminated else 0) if (terminated or truncated) else 0
        self.rows.append([self._omega(next_obs), float(reward), end, np.zeros(self.n_nozzles, np.int8)])


def learner_tables(L, run: int = 0) -> dict:
    """The cells' tables of one run, in LearningCell's names (the tables a learner lacks: its fresh values)."""
    shape = L.Q[:L.n_agents].shape
    out = {"Q": np.array(L.Q[:L.n_agents])}
    if isinstance(L, SOaN):
        out.update(Qmax=np.array(L.Qmax[:L.n_agents]), F=np.array(L.F[:L.n_agents]), E=np.array(L.E[:L.n_agents]),
                   visited=np.array(L.visited[:L.n_agents]), greedy=np.array(L.last_greedy[:L.n_agents]))
    else:
        out.update(Qmax=np.zeros(shape), F=np.ones(shape), E=np.zeros(shape), visited=np.zeros(shape, bool),
                   greedy=np.array(getattr(L, "policy", np.full((L.n_agents, L.n_states), -1))[:L.n_agents]))
    return out


def continued_controller(policy: str | Path, layout, path: str = "python") -> OptionsController:
    """A trained local policy, learning again: the controller whose tables the exported cells start from."""
    from co_sim.core.learner_path import put_on_path

    ctl = OptionsController.load(policy, layout, learning=True)
    ctl.meta["learner_path"] = put_on_path(ctl, path)
    return ctl


def record_learning(controller: OptionsController, reading, *, calls: int = 1000, seed: int = 1) -> CellRecord:
    """Run learning episodes of the conveying-local task until at least ``calls`` period calls (whole episodes).

    Episode k draws from ``CounterStream(episode_key(seed, k))`` (``airjet train``'s naming), so a
    cell names its episodes by the key words ``(seed,)``.  The controller learns in place; its
    tables after the last episode are the record's reference.  ``reading``
    (:class:`co_sim.studies.readings.Reading`) gives the task's shape, the plant's parameters and
    the command delay (the controller's own, when it names one).
    """
    from co_sim.core.master import Simulation

    delay = int(controller.meta.get("command_delay", reading.command_delay))
    rec = _Recorder(controller)
    episodes = 0
    with Simulation(reading.task("conveying-local"), reading.parameters_in_force, command_delay=delay) as sim:
        while len(rec.rows) < calls:
            sim.run(rec, rng=CounterStream(episode_key(seed, episodes)), learn=True)
            episodes += 1
        period = sim.period
    rows = rec.rows
    L = controller.learners
    return CellRecord(
        bits=np.array([r[0] for r in rows], dtype=np.uint8), rewards=np.array([r[1] for r in rows]),
        flags=np.array([r[2] for r in rows], dtype=np.uint8), commands=np.array([r[3] for r in rows], dtype=np.int8),
        key_words=(int(seed),), tables=learner_tables(L),
        provenance={"task": "conveying-local", "learner": L.kind, "episodes": episodes, "seed": seed,
                    "reading": reading.name, "command_delay": delay, "period_s": period,
                    "decision_rule": controller.decide, "reference": f"the {controller.path} path of airjet_ctrl"})


def cell_config(controller: OptionsController, start: bool, provenance: dict) -> dict[str, str]:
    L = controller.learners
    f0 = float(L.rule.f0) if isinstance(L, SOaN) else 1.0
    return gen.config_sources(rule_values(L), f0=f0, on_change=controller.decide == "on-change",
                              n_cells=L.n_agents, start=learner_tables(L) if start else None, provenance=provenance)


def export_learning(out: Path, controller: OptionsController, *, continues: bool, record: CellRecord | None = None,
                    cell: int | None = None, provenance: dict | None = None) -> list[Path]:
    """Write the learning cells' C into ``out``: shared sources, config, and with ``record`` the replay harness.

    ``continues``: the cells start from the controller's tables (a trained policy), else from fresh
    tables.  The record's reference must have started from the same tables (call this before
    :func:`record_learning` changes them, or record a copy).
    """
    config = cell_config(controller, continues, dict(provenance or {}))
    text = None
    if record is not None:
        text = gen.record_source(record, record.busiest_cell() if cell is None else cell)
    return gen.write_learning_c(out, config, text)


@dataclass
class ReplayResult:
    """What the replay harness printed on one target, and what qemu counted."""

    target: str
    output: str
    passed: bool
    commands_equal: tuple[int, int]
    values_equal: tuple[int, int]
    cell_state_bytes: int
    stack_bytes: int | None = None
    period_stack_bytes: int | None = None
    instructions: list[int] | None = None  #: per period call (bare-metal targets, count_instructions)
    linked_code_bytes: int | None = None  #: the cell's objects and the libgcc routines linked for them
    sizes: dict = field(default_factory=dict)


def _parse(target: str, text: str, sizes: dict) -> ReplayResult:
    def pair(label):
        m = re.search(label + r": (\d+) of (\d+)", text)
        return (int(m.group(1)), int(m.group(2))) if m else (0, -1)

    state = re.search(r"cell state: (\d+) bytes", text)
    stack = re.search(r"stack used: (\d+) bytes, by a period call: (\d+) bytes", text)
    return ReplayResult(target, text, "result: PASS" in text, pair("commands equal"),
                        pair(r"table values equal \(bit for bit\)"), int(state.group(1)) if state else -1,
                        int(stack.group(1)) if stack else None, int(stack.group(2)) if stack else None, sizes=sizes)


def _symbol(elf: Path, name: str) -> int:
    out = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16) & ~1
    raise ExportError(f"{elf}: no symbol {name}")


def _count_instructions(elf: Path, board: str, timeout: float) -> list[int]:
    """The instructions of each period call, from qemu's one-instruction-per-block execution trace.

    A call is counted from the entry of ``aj_learning_cell_period`` to the next entry (or to
    ``airjet_replay_end``): the cell's own work, libgcc's soft float included, and the replay loop's
    few instructions around it.
    """
    entry, end = _symbol(elf, "aj_learning_cell_period"), _symbol(elf, "airjet_replay_end")
    cmd = ["qemu-system-arm", "-M", board, "-nographic", "-monitor", "none", "-serial", "none", "-semihosting-config",
           "enable=on,target=native", "-kernel", str(elf), "-singlestep", "-d", "exec,nochain"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    counts: list[int] = []
    pattern = re.compile(r"Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/")
    try:
        for line in proc.stderr:
            m = pattern.match(line)
            if not m:
                continue
            pc = int(m.group(1), 16)
            if pc == entry:
                counts.append(0)
            elif pc == end and counts:
                break
            if counts:
                counts[-1] += 1
    finally:
        proc.kill()
        proc.wait(timeout)
    return counts


def _linked_code(map_file: Path) -> int:
    """Bytes of code and constants the cell brings into a linked firmware: its objects and libgcc's routines."""
    total = 0
    text = map_file.read_text()
    # what was linked: the memory map (the discarded input sections are listed before it)
    # a long section name stands on its own line, its address, size and object on the next
    text = re.sub(r"\n(\s*\.\S+)\n\s+(0x)", r"\n\1 \2", text[text.index("Linker script and memory map"):])
    for line in text.splitlines():
        m = re.match(r"\s*\.(text|rodata)\S*\s+0x[0-9a-f]+\s+0x([0-9a-f]+)\s+(\S+)", line)
        if m and (re.search(r"(learn_cell|learning_cell|airjet_learning_config)\.o$", m.group(3))
                  or "libgcc.a(" in m.group(3)):
            total += int(m.group(2), 16)
    return total


def run_replay(folder: Path, target: str, *, count_instructions: bool = False, timeout: float = 300.0
               ) -> ReplayResult:
    """Build the replay harness in ``folder`` (an export with a record) for ``target`` and run it.

    x86_64 runs natively, aarch64 under qemu-aarch64, the Cortex-M targets under qemu-system-arm
    (:data:`QEMU_BOARDS`); ``count_instructions``: also count a bare-metal target's instructions per
    period call with qemu's execution trace (one instruction per translation block).
    """
    binary = folder / f"build-{target}" / ("cell_replay.elf" if target in QEMU_BOARDS else "cell_replay")
    (folder / f"build-{target}").mkdir(exist_ok=True)
    sizes = gen.compile_target(folder, target, binary)
    if target == "x86_64":
        cmd = [str(binary)]
    elif target == "aarch64":
        cmd = ["qemu-aarch64", str(binary)]
    else:
        cmd = ["qemu-system-arm", "-M", QEMU_BOARDS[target], "-nographic", "-monitor", "none", "-serial", "none",
               "-semihosting-config", "enable=on,target=native", "-kernel", str(binary)]
    tool = shutil.which(cmd[0]) if cmd[0] != str(binary) else cmd[0]
    if tool is None:
        raise ExportError(f"{cmd[0]} not found: install it (Debian: make system-deps) to run the {target} replay")
    # qemu's semihosting console writes to its stderr
    done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout)
    result = _parse(target, done.stdout, sizes)
    if target in QEMU_BOARDS:
        result.linked_code_bytes = _linked_code(binary.with_suffix(".map"))
        if count_instructions:
            result.instructions = _count_instructions(binary, QEMU_BOARDS[target], timeout)
    return result


_README = """# AirJet learning cells: the C that learns on a cell's own chip

Written by `airjet export --as c --learning` ({source}). Each cell of the surface (a nozzle, its five
detectors and its processing unit) runs one copy of this learner, alone: it learns its valve's policy
from its own detector bits and the broadcast reward, as the paper's fully decentralized controller does
(section 5.1).

## Files

| file | what it is |
|---|---|
| `learn_cell.c`, `learn_cell.h` | one agent's choice and update: **the same files** as AirJet's training path \
(`fmu_build/src`, looped over agents and runs in every study) |
| `learning_cell.c`, `learning_cell.h` | one cell's tables in fixed arrays and its period call \
(`aj_learning_cell_period`) |
| `airjet_learning_config.c`, `.h` | this export's learner settings{start_tables} |
| `cell_record.h` | a recorded learning run of one cell, with the reference's commands and final tables |
| `cell_replay.c`, `.h` | the replay harness: checks a port against the record, bit for bit |
| `cell_host.c` | the harness's console on a hosted system (stdout) |
| `cortex_m_start.c`, `cortex_m.ld` | the harness on a bare-metal Cortex-M (semihosting console, stack high-water \
mark) |

## One cell's inputs and output, every period ({period} s)

```c
AjLearningCell cell;                                      /* {state_bytes} bytes: tables, settings, bookkeeping */
airjet_learning_setup(&cell, index, 1, seed_words, 1);    /* index: the nozzle's number on the surface */
int8_t command = aj_learning_cell_period(&cell, bits, reward, flags);
```

- `bits`: the cell's five detector bits at the start of the period, `b0 + 2 b1 + 4 b2 + 8 b3 + 16 b4`, b_k = 1 \
when the k-th detector of its view (ordered along the nozzle's +axis) is covered;
- `reward`: the broadcast scalar reward of the period that just ended (eq. 13 of the paper on the conveying \
task; ignored at a start);
- `flags`: `AJ_CELL_START` on the first period of an episode, `AJ_CELL_END` when the period that ended closed \
it (with `AJ_CELL_TERMINAL` when the end is a terminal state, not a time limit);
- the result: the valve command for the coming period, -1 (blow towards -axis), 0 (closed), +1.

An episode of T periods is T + 1 calls. A cell names its episodes `episode_key(seed_words..., n)` \
(SplitMix64, `airjet_ctrl.randomness`) and draws its exploration from that key, the period and its index, so \
the cells of a surface draw their own variates with no communication.

## This export

- learner: {learner} (AjRule: {rule})
- decision rule: {decide}; command delay the record ran under: {delay}
- record: cell {cell}, {n_calls} period calls over {episodes} episodes of conveying-local (seed {seed}, \
reading {reading}); reference: {reference}

## Checking a port

Compile with `-std=c99 -ffp-contract=off` (no fused multiply-add: the reference's bits need it). Any IEEE-754 \
double arithmetic gives the reference's bits; on a core without a double-precision unit, libgcc's soft float \
does.

```sh
gcc -std=c99 -O2 -ffp-contract=off -I. learn_cell.c learning_cell.c airjet_learning_config.c cell_replay.c \
    cell_host.c -o cell_replay && ./cell_replay
arm-none-eabi-gcc -std=c99 -Os -ffp-contract=off -mcpu=cortex-m0plus -mthumb -ffreestanding -I. learn_cell.c \
    learning_cell.c airjet_learning_config.c cell_replay.c cortex_m_start.c -nostdlib -T cortex_m.ld -lgcc \
    -o cell_replay.elf
qemu-system-arm -M microbit -nographic -monitor none -serial none -semihosting-config enable=on,target=native \
    -kernel cell_replay.elf
```

The harness prints how many commands and table values equal the reference's, and `result: PASS` when all do;
on a Cortex-M it also prints the stack a period call used. Sizes and instructions per period on Cortex-M0+ and
M4, measured: `docs/CELLS.md`.
{host}"""


def _readme(record: CellRecord, cell: int, controller: OptionsController, host: ReplayResult | None,
            source: str, period: float) -> str:
    prov = record.provenance
    rule = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                     for k, v in rule_values(controller.learners).items())
    host_line = "" if host is None else (
        f"\nReplay on the exporting machine ({host.sizes['target']}): commands {host.commands_equal[0]} of "
        f"{host.commands_equal[1]}, table values {host.values_equal[0]} of {host.values_equal[1]} equal: "
        f"{'PASS' if host.passed else 'FAIL'}.\n")
    return _README.format(
        source=source, period=f"{period:g}", state_bytes=host.cell_state_bytes if host else "about 3,700",
        start_tables=" and every cell's start tables (the policy continued)" if "policy" in source else "",
        learner=controller.learners.kind, rule=rule, decide=controller.decide, delay=prov.get("command_delay"),
        cell=cell, n_calls=record.n_calls, episodes=prov.get("episodes"), seed=prov.get("seed"),
        reading=prov.get("reading"), reference=prov.get("reference"), host=host_line)


def export_cells(out: Path, controller: OptionsController, reading, *, source: str, seed: int = 1,
                 calls: int = 1000) -> list[Path]:
    """``airjet export --as c --learning``: the learning cells' C, a record and its harness, a README, into ``out/c``.

    ``controller``: the cells' learner and start tables (fresh, or a policy continued); it is
    not changed.  The record is a learning run of a copy of it on the Python path (the
    reference); the export's harness is replayed once on this machine (when gcc is here) and
    the result written into the README.  The files appear together when all are written.
    """
    from co_sim.runs.lifecycle import OutputFolder, graceful_stop

    with graceful_stop(), OutputFolder(out, "export") as folder:
        write_cells(folder.stage, controller, reading, source=source, seed=seed, calls=calls)
        written = sorted(p.relative_to(folder.stage) for p in (folder.stage / "c").rglob("*") if p.is_file())
        folder.commit()
    return [out / p for p in written]


def write_cells(stage: Path, controller: OptionsController, reading, *, source: str, seed: int, calls: int) -> None:
    import copy

    from co_sim.core.learner_path import put_on_path

    learner = copy.deepcopy(controller)
    put_on_path(learner, "python")
    record = record_learning(learner, reading, calls=calls, seed=seed)
    record.provenance["reference"] = "the python path of airjet_ctrl"
    cell = record.busiest_cell()
    period = record.provenance["period_s"]
    c = stage / "c"
    export_learning(c, controller, continues=source.startswith("policy"), record=record, cell=cell,
                    provenance={"source": source, "reading": reading.name})
    host = None
    if shutil.which("gcc"):
        host = run_replay(c, "x86_64")
        shutil.rmtree(c / "build-x86_64", ignore_errors=True)
        if not host.passed:
            raise ExportError(f"the exported cell does not replay its record on this machine:\n{host.output}")
    (c / "README.md").write_text(_readme(record, cell, controller, host, source, period))


# -- the learning controller FMU and its closed loop ---------------------------------------------------


