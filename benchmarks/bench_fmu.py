"""Steps per second of AirJetSurface.fmu: (a) a C harness calling the FMI functions, (b) the same loop through fmpy.

Usage::

    python benchmarks/bench_fmu.py [--steps 20000] [--repeat 5] [--out benchmarks/RESULTS_fmu.md]

Scenario (identical for both): the object starts at the surface's centre at rest; every step
sets a random valve pattern (from a fixed-seed list of 1000 patterns), advances 0.01 s and
reads all outputs; every 50 steps (0.5 s) the state saved after initialization is restored,
as a learning master restarts episodes.  Each figure is the median over the repetitions, with
the min-max spread; both run side by side in one invocation, on one core each in turn.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from co_sim import REAL_OUTPUTS, Plant  # noqa: E402

EPISODE = 50
START = (7.5e-3, 7.5e-3)


def patterns(n_nozzles: int) -> np.ndarray:
    return np.random.default_rng(2024).integers(-1, 2, (1000, n_nozzles)).astype(np.int32)


def build_harness(work: Path) -> Path:
    include = Path(__import__("fmpy").__file__).parent / "c-code"
    exe = work / "fmi_harness"
    subprocess.run(["gcc", "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Werror",
                    f"-I{include}", str(ROOT / "benchmarks" / "fmi_harness.c"), "-o", str(exe), "-ldl"],
                   check=True)
    return exe


def run_c(exe: Path, plant: Plant, work: Path, pats: np.ndarray, steps: int) -> tuple[float, float, float]:
    vr_file = work / "vr.txt"
    groups = [["x0", "y0"], [f"valve[{i + 1}]" for i in range(plant.layout.n_nozzles)], list(REAL_OUTPUTS),
              [f"sensor[{j + 1}]" for j in range(plant.layout.n_detectors)]]
    vr_file.write_text("\n".join(f"{len(g)} " + " ".join(str(plant.vr(n)) for n in g) for g in groups) + "\n")
    pat_file = work / "patterns.bin"
    pats.tofile(pat_file)
    ident = plant.model_description.coSimulation.modelIdentifier
    lib = Path(plant._dir) / "binaries" / "linux64" / f"{ident}.so"
    out = subprocess.run([str(exe), str(lib), plant.model_description.guid, str(vr_file), str(pat_file),
                          str(steps), str(EPISODE), repr(START[0]), repr(START[1])],
                         check=True, capture_output=True, text=True).stdout.split()
    return float(out[0]), float(out[1]), float(out[2])


def run_fmpy(plant: Plant, pats: np.ndarray, steps: int) -> tuple[float, float, float]:
    plant.reset(x0=START[0], y0=START[1])
    saved = plant.save_state()
    n = len(pats)
    t0 = time.perf_counter()
    for k in range(steps):
        if k and k % EPISODE == 0:
            plant.restore_state(saved)
        plant.step(pats[k % n])
        plant.sensors  # noqa: B018 - read the detectors too, as the C harness does
    dt = (time.perf_counter() - t0) / steps
    return dt, plant.outputs[0], plant.outputs[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "RESULTS_fmu.md")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp, Plant("surface") as plant:
        work = Path(tmp)
        exe = build_harness(work)
        pats = patterns(plant.layout.n_nozzles)
        c_times, py_times = [], []
        for _ in range(args.repeat):  # interleaved: both see the same machine state
            tc, xc, yc = run_c(exe, plant, work, pats, args.steps)
            tp, xp, yp = run_fmpy(plant, pats, args.steps)
            assert (xc, yc) == (xp, yp), "the two loops must compute the same trajectory"
            c_times.append(tc)
            py_times.append(tp)
    rows = []
    for name, ts in (("(a) C harness -> FMI 2.0 functions", c_times), ("(b) Python -> fmpy -> FMU (co_sim.Plant)", py_times)):
        med = statistics.median(ts)
        rows.append(f"| {name} | {1 / med:,.0f} | {1 / max(ts):,.0f} .. {1 / min(ts):,.0f} | {med * 1e6:.1f} |")
    ratio = statistics.median(py_times) / statistics.median(c_times)
    table = "\n".join([
        f"AirJetSurface.fmu, {args.steps} steps x {args.repeat} repetitions, episode restore every {EPISODE} steps; "
        f"{platform.processor() or platform.machine()}, {platform.python_implementation()} {platform.python_version()}",
        "",
        "| loop | steps/s (median) | steps/s (min .. max) | us/step (median) |",
        "|---|---|---|---|",
        *rows,
        "",
        f"time per step (b)/(a): {ratio:.2f}",
    ])
    print(table)
    args.out.write_text("# FMU step rate\n\nCommand: `python benchmarks/bench_fmu.py`\n\n" + table + "\n")


if __name__ == "__main__":
    main()
