"""Code and table sizes of the exported controllers per target, and the time of one period on this machine.

Usage::

    python benchmarks/export_sizes.py [--repeat 5]

For each kind of controller (fully decentralized SOaN, semi-decentralized tabular of both
tasks, static fields, dynamic fields) the exported C (``airjet export --as c``) is compiled
with the export's flags for every target whose compiler is installed (x86_64 gcc, aarch64
gcc, Cortex-M0+ for the per-cell controller) and ``size`` reports each object: code (text
of the logic, ``airjet_controller.o`` + ``airjet_cell.o``) and tables (``airjet_policy.o``).
The time per period is the replay tool's on 10,000 recorded observations (x86_64, median
of ``--repeat`` runs).  Sizes do not depend on what was learned, only on the table shapes:
the tabular controllers are exported untrained.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from airjet_ctrl.frozen import freeze
from airjet_gen import controllers as gen
from co_sim import (
    Simulation,
    TrainConfig,
    get_task,
    make_learning_controller,
)
from co_sim.interop import export as partner
from co_sim.studies.table1 import run_group

TARGETS = {"x86_64": "gcc", "aarch64": "aarch64-linux-gnu-gcc"}


def controllers(tmp: Path) -> dict:
    """{name: (frozen controller, its plant FMU's sample period in s)}."""
    from airjet_ctrl.local import OptionsController
    from airjet_ctrl.policy_files import write_policy

    meta, arrays = run_group([("soan", 0)], 30)[0]["policy"]
    write_policy(tmp / "soan.npz", {**meta, "task": "conveying-local"}, arrays)
    out = {}
    with Simulation(get_task("conveying-local")) as sim:
        out["local SOaN (surface, 96 cells)"] = freeze(OptionsController.load(tmp / "soan.npz", sim.layout)), sim.period
    for task in ("stabilization", "conveying"):
        with Simulation(get_task(task)) as sim:
            ctl = make_learning_controller(TrainConfig.paper(task), sim)
            period = sim.period
        out[f"tabular {task} ({ctl.learners.n_agents} agents x {ctl.tiling.n_states} states)"] = freeze(ctl), period
        for kind, name in (("pvf", "static field"), ("dvf", "dynamic field")):
            ex = partner.exportable(kind, task)
            out[f"{name}, {task}"] = ex.controller, ex.period
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    targets = {k: cc for k, cc in TARGETS.items() if shutil.which(cc)}
    rows = []
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        for name, (ctl, period) in controllers(tmp).items():
            folder = tmp / str(len(rows))
            gen.write_c(ctl, folder, {"source": name}, period=period)
            sizes = {}
            for target, cc in targets.items():
                objs = []
                for src in ("airjet_controller.c", "airjet_cell.c", "airjet_policy.c"):
                    obj = folder / f"{src[:-2]}-{target}.o"
                    gen.compile_c(folder, obj, cc, sources=[src], link=False)
                    objs.append(obj)
                s = gen.object_sizes(objs, cc)
                code = sum(v["text"] for k, v in s.items() if "policy" not in k)
                table = sum(v["text"] + v["data"] for k, v in s.items() if "policy" in k)
                sizes[target] = (code, table)
            gen.compile_c(folder, folder / "replay", "gcc")
            tb = gen.tables_of(ctl)
            rng = np.random.default_rng(0)
            n = 10_000
            lo, hi = np.array([0.0, 0.0]), np.array([15.0, 19.0])
            obs = np.c_[rng.uniform(lo, hi, (n, 2)), rng.normal(0, 1, n), rng.normal(0, 30, (n, 2)), np.zeros(n)]
            det = (rng.random((n, tb.n_detectors)) < 0.1).astype(np.uint8)
            rec = np.concatenate([np.zeros((n, 1), np.uint8), obs.astype("<f8").view(np.uint8).reshape(n, 48), det], 1)
            rec.tofile(folder / "in.bin")
            times = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                subprocess.run([str(folder / "replay"), str(folder / "in.bin"), str(folder / "out.bin")], check=True)
                times.append(time.perf_counter() - t0)
            per_period = statistics.median(times) / n * 1e6
            cell = ""
            if tb.cells is not None and shutil.which(gen.CORTEX_M[0]):
                c = gen.cell_firmware(ctl, folder / "cell")
                cell = f"{c['code_bytes']} B code + {c['table_bytes']} B table"
            rows.append((name, sizes, per_period, cell))
    head = " | ".join(f"{t}: code / tables (B)" for t in targets)
    print(f"| controller | {head} | x86_64 replay, us per period (incl. I/O) | one cell, Cortex-M0+ |")
    print("|---|" + "---|" * len(targets) + "---|---|")
    for name, sizes, us, cell in rows:
        cols = " | ".join(f"{sizes[t][0]} / {sizes[t][1]}" for t in targets)
        print(f"| {name} | {cols} | {us:.2f} | {cell or '-'} |")


if __name__ == "__main__":
    main()
