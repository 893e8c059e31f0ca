"""Learning cells for the smart surface (section 5.1): the C learner exported, recorded and replayed.

``airjet export --as c --learning`` writes the C that learns on each cell's own chip: the same
source files as the training path's learner step (``learn_cell.c``, ``learning_cell.c``), the
learner's settings, and a replay harness with a recorded learning run.  This module:

* records one learning run of the fully decentralized controller, as each cell sees it:
  every period call's five detector bits per cell, the broadcast reward, the episode flags, the
  commands and, at the end, the tables of the Python reference (:func:`record_learning`);
* writes the export (:func:`export_learning`);
* builds and runs the replay harness on the workstation, on aarch64 under qemu-user and on a
  bare-metal Cortex-M under qemu-system-arm, and counts the instructions a period takes there
  (:func:`run_replay`).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from airjet_ctrl import scratch
from airjet_ctrl.controller import Controller
from airjet_ctrl.learners import SOaN
from airjet_ctrl.local import OptionsController, local_observations
from airjet_ctrl.native import CELL_FLAGS, rule_values
from airjet_ctrl.randomness import CounterStream, episode_key
from airjet_gen import learning_cells as gen
from airjet_gen.controllers import ExportError
from co_sim.core.master import TO_OBSERVATION
from co_sim.core.plant import checked_period, fmu_period

__all__ = ["CellRecord", "record_learning", "continued_controller", "export_learning", "run_replay", "QEMU_BOARDS",
           "ReplayResult"]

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


def _tables(L, run: int = 0) -> dict:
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
        key_words=(int(seed),), tables=_tables(L),
        provenance={"task": "conveying-local", "learner": L.kind, "episodes": episodes, "seed": seed,
                    "reading": reading.name, "command_delay": delay, "period_s": period,
                    "decision_rule": controller.decide, "reference": f"the {controller.path} path of airjet_ctrl"})


def _config(controller: OptionsController, start: bool, provenance: dict) -> dict[str, str]:
    L = controller.learners
    f0 = float(L.rule.f0) if isinstance(L, SOaN) else 1.0
    return gen.config_sources(rule_values(L), f0=f0, on_change=controller.decide == "on-change",
                              n_cells=L.n_agents, start=_tables(L) if start else None, provenance=provenance)


def export_learning(out: Path, controller: OptionsController, *, continues: bool, record: CellRecord | None = None,
                    cell: int | None = None, provenance: dict | None = None) -> list[Path]:
    """Write the learning cells' C into ``out``: shared sources, config, and with ``record`` the replay harness.

    ``continues``: the cells start from the controller's tables (a trained policy), else from fresh
    tables.  The record's reference must have started from the same tables (call this before
    :func:`record_learning` changes them, or record a copy).
    """
    config = _config(controller, continues, dict(provenance or {}))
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
        _write_cells(folder.stage, controller, reading, source=source, seed=seed, calls=calls)
        written = sorted(p.relative_to(folder.stage) for p in (folder.stage / "c").rglob("*") if p.is_file())
        folder.commit()
    return [out / p for p in written]


def _write_cells(stage: Path, controller: OptionsController, reading, *, source: str, seed: int, calls: int) -> None:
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


def _guid(*texts: str) -> str:
    import hashlib
    import uuid

    return "{" + str(uuid.UUID(hashlib.sha256("\0".join(texts).encode()).hexdigest()[:32])) + "}"


def build_learning_fmu(out: Path, controller: OptionsController, reading, *, continues: bool, seed: int = 1,
                       max_periods: int | None = None, kind: str = "AirJetLearningController") -> Path:
    """A learning loop's FMU (FMI 2.0) at ``out`` (a ``.fmu`` path), for the cells of ``controller`` (its settings;
    with ``continues`` its tables too) on the conveying-local task's surface.

    ``kind``: ``AirJetLearningController`` (the surface's cells in one FMU), ``AirJetLearningController3`` (the
    same, FMI 3.0), ``AirJetLearningCell`` (one cell: its ``cell`` parameter says which) or ``AirJetReward``
    (eq. 13 and the episode's clock, for the cells).
    ``seed``: the parameter's start value (episode n draws from ``episode_key(seed, n)``);
    ``max_periods``: the time limit's start value (default: the task's ``max_duration`` in periods).
    """
    import tempfile

    from airjet_gen import learning_cells as lc
    from co_sim.core.plant import find_fmu, fmu_layout
    from co_sim.interop.export import _fmi2_include

    if kind not in (*lc.KINDS, *lc.KINDS3):
        raise ExportError(f"kind {kind!r}: expected one of {', '.join((*lc.KINDS, *lc.KINDS3))}")
    task = reading.task("conveying-local")
    layout = fmu_layout(task.fmu)
    period = fmu_period(task.fmu)
    limit = int(round(task.max_duration / period)) if max_periods is None else int(max_periods)
    config = _config(controller, continues, {"task": "conveying-local", "reading": reading.name})
    header = lc.fmu_header(guid="GUID", area=layout.area, x_target=task.x_target(layout), seed=seed,
                           max_periods=limit, period=period)
    view = lc.view_header(layout.view, layout.n_detectors)
    guid = _guid(kind, *config.values(), header, view, find_fmu(task.fmu).name)
    header = header.replace('"GUID"', f'"{guid}"')
    headers = {"airjet_learning_fmu.h": header, "airjet_learning_view.h": view,
               "airjet_fmu_guid.h": f'#define AIRJET_FMU_GUID "{guid}"\n'}
    about = {"learner": controller.learners.kind, "decision": controller.decide, "reading": reading.name}
    if kind in lc.KINDS3:  # FMI 3.0: its types (arrays for the surface's), its own stubs
        md3 = lc.learning_model_description3(
            token=guid, n_cells=layout.n_nozzles, n_detectors=layout.n_detectors, seed=seed, max_periods=limit,
            period=period, provenance=about) if kind == "AirJetLearningController3" else \
            lc.cell_model_description3(token=guid, n_cells=layout.n_nozzles, seed=seed, period=period,
                                       provenance=about) if kind == "AirJetLearningCell3" else \
            lc.reward_model_description3(token=guid, max_periods=limit, period=period)
        with tempfile.TemporaryDirectory(prefix="learning-fmu-", dir=scratch.root()) as tmp:
            return lc.build_learning_fmu3(out, config, headers, md3, _fmi2_include(), Path(tmp) / "fmu", kind=kind)
    md = {"AirJetLearningController": lambda: lc.learning_model_description(
              guid=guid, n_cells=layout.n_nozzles, n_detectors=layout.n_detectors, seed=seed, max_periods=limit,
              period=period, provenance=about),
          "AirJetLearningCell": lambda: lc.cell_model_description(guid=guid, n_cells=layout.n_nozzles, seed=seed,
                                                                  period=period, provenance=about),
          "AirJetReward": lambda: lc.reward_model_description(guid=guid, max_periods=limit, period=period)}[kind]()
    with tempfile.TemporaryDirectory(prefix="learning-fmu-", dir=scratch.root()) as tmp:
        return lc.build_kind_fmu(out, kind, config, headers, md, _fmi2_include(), Path(tmp) / "fmu")


_SSD_BINDING = """        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="{name}">
                <ssv:Parameters>
{parameters}
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
"""

_PER_CELL_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
  xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"
  xmlns:oms="{oms_namespace}" version="1.0" name="AirJetLearningCells"
  generationTool="AirJet co_sim.interop.cells">
  <ssd:System name="AirJetLearningCells" description="An AirJet plant, its reward and one learning FMU per cell">
    <ssd:Elements>
{components}
    </ssd:Elements>
    <ssd:Connections>
{connections}
    </ssd:Connections>
{oms_annotation}
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="{stop!r}">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm>
          <osp:FixedStepAlgorithm baseStepSize="{period!r}"/>
        </osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""


def _component(name: str, fmu: str, connectors: list[str], parameters: dict | None = None, set_name: str = "") -> str:
    """An SSD component: its FMU in resources/, its connectors, and a parameter set bound to it."""
    from airjet_gen.controllers import _parameter

    binding = "" if not parameters else _SSD_BINDING.format(
        name=set_name, parameters="\n".join(_parameter(k, v) for k, v in sorted(parameters.items())))
    return (f'      <ssd:Component name="{name}" source="resources/{fmu}" type="application/x-fmu-sharedlibrary">\n'
            f'        <ssd:Connectors>\n' + "\n".join(connectors) + "\n        </ssd:Connectors>\n" + binding
            + "      </ssd:Component>")


def per_cell_ssp(out: Path, cell_fmu: Path, reward_fmu: Path, reading) -> Path:
    """The decentralized learning loop as SSP 1.0, one FMU per cell: the plant, the reward FMU (x, y in; call,
    flags, reward out) and one learning cell FMU per nozzle (``cell`` = its index; its five bits connected to its
    view's detectors, its valve to the plant's), stepped every period."""
    from airjet_gen.archive import zip_entries
    from airjet_gen.controllers import _connector
    from co_sim.core.plant import find_fmu, fmu_layout

    task = reading.task("conveying-local")
    layout = fmu_layout(task.fmu)
    period = fmu_period(task.fmu)
    plant_fmu = find_fmu(task.fmu)
    M, D = layout.n_nozzles, layout.n_detectors
    cell_connectors = [_connector(f"bit[{b + 1}]", "input", "Boolean") for b in range(5)]
    cell_connectors += [_connector("reward", "input", "Real"), _connector("call", "input", "Boolean"),
                        _connector("flags", "input", "Integer"), _connector("valve", "output", "Integer")]
    plant = [_connector(f"valve[{i + 1}]", "input", "Integer") for i in range(M)]
    plant += [_connector(n, "output", "Real") for n in ("x", "y", "theta", "vx", "vy", "omega")]
    plant += [_connector(f"sensor[{j + 1}]", "output", "Boolean") for j in range(D)]
    reward = [_connector("x", "input", "Real"), _connector("y", "input", "Real"),
              _connector("reward", "output", "Real"), _connector("call", "output", "Boolean"),
              _connector("flags", "output", "Integer"), _connector("done", "output", "Boolean")]
    components = [_component("plant", plant_fmu.name, plant, {**task.fixed, **reading.parameters_in_force}, "start"),
                  _component("reward", reward_fmu.name, reward)]
    links = [("plant", "x", "reward", "x"), ("plant", "y", "reward", "y")]
    for i in range(M):
        name = f"cell_{i}"
        components.append(_component(name, cell_fmu.name, cell_connectors, {"cell": i}, "cell"))
        links += [("reward", n, name, n) for n in ("reward", "call", "flags")]
        links += [("plant", f"sensor[{int(d) + 1}]", name, f"bit[{b + 1}]") for b, d in enumerate(layout.view[i])
                  if d >= 0]
        links.append((name, "valve", "plant", f"valve[{i + 1}]"))
    connections = "\n".join(f'      <ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" '
                             f'endConnector="{d}"/>' for a, b, c, d in links)
    from airjet_gen.controllers import OMS_NAMESPACE, oms_system_annotation

    ssd = _PER_CELL_SSD.format(components="\n".join(components), connections=connections, period=period,
                               stop=float(task.max_duration + 3 * period), oms_namespace=OMS_NAMESPACE,
                               oms_annotation=oms_system_annotation(period))
    zip_entries(out, [("SystemStructure.ssd", ssd.encode()), (f"resources/{plant_fmu.name}", plant_fmu.read_bytes()),
                      (f"resources/{reward_fmu.name}", reward_fmu.read_bytes()),
                      (f"resources/{cell_fmu.name}", cell_fmu.read_bytes())])
    return out


def run_per_cell_libcosim(ssp: Path, starts: list[dict], work: Path, seed: int = 1) -> tuple[list[dict], list[Path]]:
    """Learning episodes of the one-FMU-per-cell SSP in libcosim, one execution each (as
    :func:`run_learning_libcosim`), each cell's tables carried by its own tables files; the run of an episode
    ends when the cells have made its last call.  Returns per episode the plant's states and applied valves, and
    the cells' last tables files."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    out, previous = [], None
    for k, parameters in enumerate(starts):
        ex = CosimExecution.from_ssp_file(str(ssp))
        observer = CosimObserver.create_last_value()
        ex.add_observer(observer)
        plant = ex.slave_index_from_instance_name("plant")
        pv = {v.name.decode(): v.reference for v in ex.slave_variables(plant)}
        names = sorted((i.name.decode() for i in ex.slave_infos() if i.name.decode().startswith("cell_")),
                       key=lambda n: int(n.split("_")[1]))
        index = {n: ex.slave_index_from_instance_name(n) for n in names}
        cv = {v.name.decode(): v.reference for v in ex.slave_variables(index[names[0]])}
        for name, value in parameters.items():
            if isinstance(value, int) and not isinstance(value, bool):
                ex.integer_initial_value(plant, pv[name], value)
            else:
                ex.real_initial_value(plant, pv[name], float(value))
        tables = [work / f"cell_{i}_{k}.bin" for i in range(len(names))]
        for i, n in enumerate(names):
            ex.integer_initial_value(index[n], cv["seed"], int(seed))
            ex.string_initial_value(index[n], cv["tables_in"], "" if previous is None else str(previous[i]))
            ex.string_initial_value(index[n], cv["tables_out"], str(tables[i]))
        state_vr = [pv[n] for n in ("x", "y", "theta", "vx", "vy", "omega")]
        valve_vr = [pv[f"valve[{i + 1}]"] for i in range(len(names))]
        states, valves = [], []
        while True:
            if not ex.step():
                raise ExportError("libcosim: a step of the per-cell learning loop failed")
            states.append(observer.last_real_values(plant, state_vr))
            valves.append(observer.last_integer_values(plant, valve_vr))
            if observer.last_boolean_values(index[names[0]], [cv["done"]])[0]:
                break
        del ex
        out.append({"state": np.array(states) * TO_OBSERVATION, "valves": np.array(valves, dtype=np.int8)})
        previous = tables
    return out, previous


def episode_parameters(reading, seed: int, episode: int) -> dict:
    """The plant's parameters (SI) of episode ``episode`` of AirJet's learning loop: the task's fixed ones, the
    reading's, the start the task draws and the failure seed (``Simulation._begin``'s draws, in its order)."""
    from co_sim.core.plant import fmu_layout

    task = reading.task("conveying-local")
    rng = CounterStream(episode_key(seed, episode))
    start = task.start(fmu_layout(task.fmu), rng)
    start["seed"] = int(rng.integers(0, 2**31 - 1))
    return {**task.fixed, **reading.parameters_in_force, **start}


def native_learning(controller: OptionsController, reading, episodes: int, seed: int = 1,
                    command_delay: int = 1) -> list[dict]:
    """AirJet's own learning loop under ``command_delay`` (1: the FMI timing; 2: a reward FMU's): per episode the
    plant's states after each period (mm, rad, mm/s, rad/s: the master's observation units, the FMU's outputs times
    TO_OBSERVATION) and the valves it applied.  ``controller`` learns in place."""
    from co_sim.core.master import Simulation

    out = []
    with Simulation(reading.task("conveying-local"), reading.parameters_in_force, command_delay=command_delay) as sim:
        for k in range(episodes):
            ep = sim.run(controller, rng=CounterStream(episode_key(seed, k)), learn=True)
            out.append({"state": ep.state[1:], "valves": ep.valves})
    return out


def learning_ssp(out: Path, learning_fmu: Path, reading) -> Path:
    """The learning loop as SSP 1.0: the plant FMU and the learning controller FMU, connected name to name (valves,
    detectors, x and y), the plant's reading as its parameter set, stepped every period."""
    from airjet_gen.controllers import write_ssp
    from co_sim.core.plant import find_fmu, fmu_layout

    task = reading.task("conveying-local")
    layout = fmu_layout(task.fmu)
    period = fmu_period(task.fmu)
    return write_ssp(out, find_fmu(task.fmu), learning_fmu, n_nozzles=layout.n_nozzles, reads="detectors",
                     n_detectors=layout.n_detectors, plant_parameters={**task.fixed, **reading.parameters_in_force},
                     stop_time=task.max_duration + 2 * period, period=period, also_reads=("x", "y"))


def run_learning_libcosim(ssp: Path, starts: list[dict], work: Path, seed: int = 1) -> tuple[list[dict], Path]:
    """Learning episodes of the SSP in libcosim, one execution each: episode k's plant parameters ``starts[k]``
    (:func:`episode_parameters`, or a row of an export's ``episodes.csv``), the cells' ``seed``, and the tables the
    episode before wrote.

    Returns per episode the plant's states after each period (in the master's observation units, as
    :func:`native_learning`) and the valves it applied, until the cells were done, and the last tables file."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    out, previous = [], ""
    for k, parameters in enumerate(starts):
        ex = CosimExecution.from_ssp_file(str(ssp))
        observer = CosimObserver.create_last_value()
        ex.add_observer(observer)
        plant, ctrl = ex.slave_index_from_instance_name("plant"), ex.slave_index_from_instance_name("controller")
        pv = {v.name.decode(): (v.reference, v.type) for v in ex.slave_variables(plant)}
        cv = {v.name.decode(): v.reference for v in ex.slave_variables(ctrl)}
        for name, value in parameters.items():
            ref = pv[name][0]
            if isinstance(value, bool):
                ex.boolean_initial_value(plant, ref, value)
            elif isinstance(value, int):
                ex.integer_initial_value(plant, ref, value)
            else:
                ex.real_initial_value(plant, ref, float(value))
        ex.integer_initial_value(ctrl, cv["seed"], int(seed))
        tables = work / f"tables_{k}.bin"
        ex.string_initial_value(ctrl, cv["tables_in"], previous)
        ex.string_initial_value(ctrl, cv["tables_out"], str(tables))
        state_vr = [pv[n][0] for n in ("x", "y", "theta", "vx", "vy", "omega")]
        valve_vr = [pv[f"valve[{i + 1}]"][0] for i in range(sum(1 for n in pv if n.startswith("valve[")))]
        states, valves = [], []
        while True:
            if not ex.step():
                raise ExportError("libcosim: a step of the learning loop failed")
            states.append(observer.last_real_values(plant, state_vr))
            valves.append(observer.last_integer_values(plant, valve_vr))
            if observer.last_boolean_values(ctrl, [cv["done"]])[0]:
                break
        del ex
        out.append({"state": np.array(states) * TO_OBSERVATION, "valves": np.array(valves, dtype=np.int8)})
        previous = str(tables)
    return out, Path(previous)


def run_learning_fmpy(plant_fmu: Path, learning_fmu: Path, reading, episodes: int, work: Path,
                      seed: int = 1) -> tuple[list[dict], Path]:
    """The learning loop in a Jacobi loop of fmpy's FMU2Slave whose clock counts periods (step k from t_k = k T to
    t_(k+1), as AirJet's own master), one run of both FMUs per episode, the cells' tables carried by the tables
    files.

    Returns what :func:`run_learning_libcosim` returns."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from co_sim.core.plant import fmu_layout

    period = fmu_period("surface")
    layout = fmu_layout(plant_fmu)
    md_p = read_model_description(str(plant_fmu), validate=False)
    md_c = read_model_description(str(learning_fmu), validate=False)
    pv = {v.name: v for v in md_p.modelVariables}
    cv = {v.name: v.valueReference for v in md_c.modelVariables}
    sensors_p = [pv[f"sensor[{j + 1}]"].valueReference for j in range(layout.n_detectors)]
    sensors_c = [cv[f"sensor[{j + 1}]"] for j in range(layout.n_detectors)]
    valves_p = [pv[f"valve[{i + 1}]"].valueReference for i in range(layout.n_nozzles)]
    valves_c = [cv[f"valve[{i + 1}]"] for i in range(layout.n_nozzles)]
    state_p = [pv[n].valueReference for n in ("x", "y", "theta", "vx", "vy", "omega")]
    dirs = [extract(str(plant_fmu), unzipdir=str(work / "plant")),
            extract(str(learning_fmu), unzipdir=str(work / "learning"))]
    out, previous = [], ""
    for k in range(episodes):
        plant = FMU2Slave(guid=md_p.guid, unzipDirectory=dirs[0], modelIdentifier=md_p.coSimulation.modelIdentifier,
                          instanceName="plant")
        ctrl = FMU2Slave(guid=md_c.guid, unzipDirectory=dirs[1], modelIdentifier=md_c.coSimulation.modelIdentifier,
                         instanceName="controller")
        tables = work / f"fmpy_tables_{k}.bin"
        try:
            for fmu in (plant, ctrl):
                fmu.instantiate()
                fmu.setupExperiment(startTime=0.0)
            for name, value in episode_parameters(reading, seed, k).items():
                var = pv[name]
                {"Real": plant.setReal, "Integer": plant.setInteger, "Boolean": plant.setBoolean}[var.type](
                    [var.valueReference], [value])
            ctrl.setInteger([cv["seed"]], [int(seed)])
            ctrl.setString([cv["tables_in"], cv["tables_out"]], [previous, str(tables)])
            for fmu in (plant, ctrl):
                fmu.enterInitializationMode()
                fmu.exitInitializationMode()
            states, valves, step = [], [], 0
            while True:  # Jacobi: each gets the other's outputs at t_k, then both step
                det = plant.getBoolean(sensors_p)
                xy = plant.getReal(state_p[:2])
                cmd = ctrl.getInteger(valves_c)
                ctrl.setBoolean(sensors_c, det)
                ctrl.setReal([cv["x"], cv["y"]], xy)
                plant.setInteger(valves_p, cmd)
                t, h = step * period, (step + 1) * period - step * period  # t_k = k T: the steps end on the grid
                plant.doStep(t, h)
                ctrl.doStep(t, h)
                step += 1
                states.append(plant.getReal(state_p))
                valves.append(cmd)
                if ctrl.getBoolean([cv["done"]])[0]:
                    break
            for fmu in (plant, ctrl):
                fmu.terminate()
        finally:
            for fmu in (plant, ctrl):
                fmu.freeInstance()
        out.append({"state": np.array(states) * TO_OBSERVATION, "valves": np.array(valves, dtype=np.int8)})
        previous = str(tables)
    return out, Path(previous)


#: what ``airjet export --learning --as fmu|ssp`` writes (``ssp-per-cell``: ``--as ssp --per-cell``)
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
bit for bit: states, commands and tables (`tests/test_learning_fmu.py`); libcosim, whose clock keeps integer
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
under command_delay = 2, which this loop gives command for command (`tests/test_learning_fmu.py`, 50 episodes in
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
        arrays.update({f"tables_{k}": np.asarray(v) for k, v in _tables(L).items()})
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
        _write_cells(stage, controller, reading, source=source, seed=seed, calls=calls)
        _write_learning_fmi(stage / "fmu", controller, reading, "ssp", source=source, seed=seed, episodes=episodes)
        _write_learning_fmi(stage / "cells", controller, reading, "ssp-per-cell", source=source, seed=seed,
                            episodes=episodes)
        (stage / "README.md").write_text(_BUNDLE_README.format(
            source=source, reading=reading.name, period=fmu_period(reading.task("conveying-local").fmu),
            budget=_budget(stage / "c")))
        written = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file())
        folder.commit()
    return [out / p for p in written]


def run_learning_fmpy_ssp(ssp: Path, parameters: dict, periods: int, seed: int = 1) -> dict:
    """One learning episode of the surface's learning SSP in fmpy's SSP runner (``simulate_ssp``), from fresh tables:
    the plant's parameters ``parameters`` (:func:`episode_parameters`), ``periods`` steps.  Its parameter sets take no
    String, so the runner cannot chain episodes through the tables files: one episode, the first.

    Returns the plant's states after each step (observation units) and the valves it applied."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    period = fmu_period("surface")
    pset = ParameterSet(name="start", parameters=[Parameter(name=f"plant.{k}", value=v) for k, v in parameters.items()]
                        + [Parameter(name="controller.seed", value=int(seed))])
    result = simulate_ssp(str(ssp), stop_time=(periods - 0.5) * period, step_size=period, parameter_set=pset)
    names = ("x", "y", "theta", "vx", "vy", "omega")
    state = np.column_stack([result[f"plant.{n}"] for n in names])[:periods]
    # a row holds the connectors after the step's exchange: the plant's valve inputs of the *next* step
    sent = np.column_stack([result[f"plant.valve[{i + 1}]"] for i in range(96)])
    valves = np.vstack([np.zeros((1, 96)), sent])[:periods]
    return {"state": state * TO_OBSERVATION, "valves": valves.astype(np.int8)}


def run_learning_fmi3(plant_fmu: Path, learning_fmu: Path, starts: list[dict], work: Path,
                      seed: int = 1) -> tuple[list[dict], Path]:
    """The surface's FMI 3.0 learning FMU with the plant's FMI 3.0 build (valve and sensor arrays) in a Jacobi loop
    of fmpy's FMU3Slave whose clock counts periods, one run per episode, the tables carried by the tables files.

    Returns what :func:`run_learning_libcosim` returns."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    md_p = read_model_description(str(plant_fmu), validate=False)
    md_c = read_model_description(str(learning_fmu), validate=False)
    pv = {v.name: v for v in md_p.modelVariables}
    cv = {v.name: v.valueReference for v in md_c.modelVariables}
    period = checked_period(md_p.defaultExperiment, plant_fmu)
    m, d = int(pv["valve"].dimensions[0].start), int(pv["sensor"].dimensions[0].start)
    state_vr = [pv[n].valueReference for n in ("x", "y", "theta", "vx", "vy", "omega")]
    dirs = [extract(str(plant_fmu), unzipdir=str(work / "plant3")),
            extract(str(learning_fmu), unzipdir=str(work / "learning3"))]
    out, previous = [], ""
    for k, parameters in enumerate(starts):
        plant = FMU3Slave(guid=md_p.guid, unzipDirectory=dirs[0],
                          modelIdentifier=md_p.coSimulation.modelIdentifier, instanceName="plant")
        ctrl = FMU3Slave(guid=md_c.guid, unzipDirectory=dirs[1],
                         modelIdentifier=md_c.coSimulation.modelIdentifier, instanceName="controller")
        tables = work / f"fmi3_tables_{k}.bin"
        try:
            for fmu in (plant, ctrl):
                fmu.instantiate()
                fmu.enterInitializationMode(startTime=0.0)
            setter = {"Float64": plant.setFloat64, "Int32": plant.setInt32, "Boolean": plant.setBoolean}
            for name, value in parameters.items():
                setter[pv[name].type]([pv[name].valueReference], [value])
            ctrl.setInt32([cv["seed"]], [int(seed)])
            ctrl.setString([cv["tables_in"], cv["tables_out"]], [previous, str(tables)])
            for fmu in (plant, ctrl):
                fmu.exitInitializationMode()
            states, valves, step = [], [], 0
            while True:
                det = plant.getBoolean([pv["sensor"].valueReference], nValues=d)
                xy = plant.getFloat64(state_vr[:2])
                cmd = ctrl.getInt8([cv["valve"]], nValues=m)
                ctrl.setBoolean([cv["sensor"]], det)
                ctrl.setFloat64([cv["x"], cv["y"]], xy)
                plant.setInt8([pv["valve"].valueReference], list(cmd))
                t, h = step * period, (step + 1) * period - step * period
                plant.doStep(t, h)
                ctrl.doStep(t, h)
                step += 1
                states.append(plant.getFloat64(state_vr))
                valves.append(list(cmd))
                if ctrl.getBoolean([cv["done"]])[0]:
                    break
            for fmu in (plant, ctrl):
                fmu.terminate()
        finally:
            for fmu in (plant, ctrl):
                fmu.freeInstance()
        out.append({"state": np.array(states) * TO_OBSERVATION, "valves": np.array(valves, dtype=np.int8)})
        previous = str(tables)
    return out, Path(previous)
