"""The learning cells' budget on a small MCU, and what learning costs inside an FMI master, side by side in one run.

Usage::

    python benchmarks/bench_cells.py [--calls 1000] [--episodes 20] [--repeat 3] [--no-mcu] [--no-master]

**On the MCU** (``--no-mcu`` skips it; needs gcc-arm-none-eabi and qemu-system-arm): a fresh SOaN
cell export (conveying-local, the default reading) with a recorded learning run of at least
``--calls`` period calls (the Python reference) is built for Cortex-M0+ and Cortex-M4 and replayed
under qemu-system-arm (micro:bit, MPS2 AN386).  It reports whether the cell's commands and tables
equal the reference bit for bit, the cell's code (its objects, and linked with the libgcc routines
they call: the soft double precision), its RAM (the cell's state and the stack a period call
used, the harness's measured high-water mark), and the instructions of each period call (qemu's
one-instruction-per-block execution trace): median, mean, 99th percentile, largest.

**In a master** (``--no-master`` skips it): ``--episodes`` learning episodes of the 96 cells,
from fresh tables, in AirJet's own loop (``Simulation``, command_delay = 1, the C learner path),
in a Jacobi loop of fmpy's FMU2Slave over the learning controller FMU, and in libcosim from the
SSP: periods per second (median of ``--repeat``, min-max), and each master's ratio to AirJet's loop.
The fmpy and libcosim runs include their per-episode instantiation (one run per episode).  Then the
first 100 learning periods of an episode in libcosim for the surface's learning FMU and for the
loop of one FMU per cell (98 FMUs), stepping only, with the time to make the execution apart.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from co_sim.core.plant import find_fmu, fmu_layout
from co_sim.interop import cells
from co_sim.studies.readings import DEFAULT_READING, READINGS
from co_sim.studies.training import make_local_controller

READING = READINGS[DEFAULT_READING]


def mcu(calls: int) -> None:
    ctl = make_local_controller("soan", fmu_layout("surface"), path="python")
    fresh = copy.deepcopy(ctl)
    record = cells.record_learning(ctl, READING, calls=calls, seed=1)
    print(f"record: {record.n_calls} period calls of cell {record.busiest_cell()} over "
          f"{record.provenance['episodes']} episodes (SOaN, {ctl.decide}, reading {READING.name})\n")
    print("| target | equal (commands, table values) | cell code, B | linked with libgcc, B | cell state, B | "
          "stack of a period call, B | RAM, B | instructions per call: median / mean / p99 / max |")
    print("|---|---|---:|---:|---:|---:|---:|---|")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "c"
        cells.export_learning(out, fresh, continues=False, record=record)
        for target in ("cortex-m0plus", "cortex-m4"):
            r = cells.run_replay(out, target, count_instructions=True)
            objs = r.sizes["objects"]
            code = objs["learn_cell.o"]["text"] + objs["learning_cell.o"]["text"] + objs[
                "airjet_learning_config.o"]["text"]
            ins = np.array(r.instructions)
            print(f"| {target} | {r.commands_equal[0]}/{r.commands_equal[1]}, {r.values_equal[0]}/{r.values_equal[1]} "
                  f"{'PASS' if r.passed else 'FAIL'} | {code:,} | {r.linked_code_bytes:,} | {r.cell_state_bytes:,} | "
                  f"{r.period_stack_bytes:,} | {r.cell_state_bytes + r.period_stack_bytes:,} | "
                  f"{int(np.median(ins)):,} / {ins.mean():,.0f} / {int(np.percentile(ins, 99)):,} / {ins.max():,} |")
    print("\nlinked with libgcc: the cell's objects and the libgcc routines the linker took for them (the harness's "
          "own division, 276 B on the M0+, included); the micro:bit board of qemu is a Cortex-M0, the instruction "
          "set of the M0+ (ARMv6-M)")


def _time(fn, repeat: int) -> tuple[float, float, float, int]:
    times, periods = [], 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        periods = fn()
        times.append(time.perf_counter() - t0)
    rates = [periods / t for t in times]
    return statistics.median(rates), min(rates), max(rates), periods


def _stepping(ssp: Path, repeat: int, n: int = 100) -> tuple[float, float, float, float]:
    """libcosim: the time to make the execution from the SSP, and periods/s over its first ``n`` steps."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    setups, rates = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        ex = CosimExecution.from_ssp_file(str(ssp))
        t1 = time.perf_counter()
        for _ in range(n):
            if not ex.step():
                raise RuntimeError("libcosim: a step failed")
        t2 = time.perf_counter()
        del ex
        setups.append(t1 - t0)
        rates.append(n / (t2 - t1))
    return statistics.median(setups), statistics.median(rates), min(rates), max(rates)


def master(episodes: int, repeat: int) -> None:
    start = make_local_controller("soan", fmu_layout("surface"), choices=READING.choices)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmu = cells.build_learning_fmu(tmp / "AirJetLearningController.fmu", start, READING, continues=False)
        ssp = cells.learning_ssp(tmp / "loop.ssp", fmu, READING)
        starts = [cells.episode_parameters(READING, 1, k) for k in range(episodes)]

        def native():
            runs = cells.native_learning(copy.deepcopy(start), READING, episodes)
            return sum(len(r["valves"]) for r in runs)

        def fmpy_loop():
            runs, _ = cells.run_learning_fmpy(find_fmu("surface"), fmu, READING, episodes, tmp)
            return sum(len(r["valves"]) - 1 for r in runs)

        def libcosim():
            runs, _ = cells.run_learning_libcosim(ssp, starts, tmp)
            return sum(len(r["valves"]) - 1 for r in runs)

        rows = [("AirJet's loop (Simulation, C learner)", _time(native, repeat)),
                ("fmpy FMU2Slave Jacobi loop, learning FMU", _time(fmpy_loop, repeat)),
                ("libcosim, from the SSP", _time(libcosim, repeat))]
        cell = cells.build_learning_fmu(tmp / "AirJetLearningCell.fmu", start, READING, continues=False,
                                        kind="AirJetLearningCell")
        reward = cells.build_learning_fmu(tmp / "AirJetReward.fmu", start, READING, continues=False,
                                          kind="AirJetReward")
        per_cell = cells.per_cell_ssp(tmp / "cells.ssp", cell, reward, READING)
        stepping = [("libcosim, the surface's learning FMU (1 + 1 FMUs)", _stepping(ssp, repeat)),
                    ("libcosim, one FMU per cell (98 FMUs)", _stepping(per_cell, repeat))]
    base = rows[0][1][0]
    print(f"\n{episodes} learning episodes of the 96 cells (SOaN, conveying-local), median of {repeat}:\n")
    print("| master | periods | periods/s (min-max) | / AirJet's loop |")
    print("|---|---:|---:|---:|")
    for name, (med, lo, hi, n) in rows:
        print(f"| {name} | {n:,} | {med:,.0f} ({lo:,.0f}-{hi:,.0f}) | {med / base:.3f} |")
    print("\nThe first 100 learning periods of an episode in libcosim, after its execution was made "
          "(`from_ssp_file`, timed apart), median of the repetitions:\n")
    print("| SSP | execution made, s | periods/s stepping (min-max) | / AirJet's loop |")
    print("|---|---:|---:|---:|")
    for name, (setup, med, lo, hi) in stepping:
        print(f"| {name} | {setup:.3f} | {med:,.0f} ({lo:,.0f}-{hi:,.0f}) | {med / base:.3f} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=1000)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--no-mcu", action="store_true")
    p.add_argument("--no-master", action="store_true")
    a = p.parse_args()
    if not a.no_mcu:
        mcu(a.calls)
    if not a.no_master:
        master(a.episodes, a.repeat)


if __name__ == "__main__":
    main()
