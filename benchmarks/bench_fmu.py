"""Steps per second of AirJetSurface.fmu: (a) a C harness calling the FMI functions, (b) the same loop through fmpy.

Usage::

    python benchmarks/bench_fmu.py [--steps 20000] [--repeat 5] [--out benchmarks/RESULTS_fmu.md]
    python benchmarks/bench_fmu.py --baseline OTHER/AirJetSurface.fmu   # this build against another, side by side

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
import tempfile
import time
from pathlib import Path

import numpy as np

from co_sim import REAL_OUTPUTS, Plant

ROOT = Path(__file__).resolve().parent.parent

EPISODE = 50
START = (7.5e-3, 7.5e-3)


def patterns(n_nozzles: int) -> np.ndarray:
    return np.random.default_rng(2024).integers(-1, 2, (1000, n_nozzles)).astype(np.int32)


def build_harness(work: Path) -> Path:
    from harnesses import compile_harness

    return compile_harness("fmi_harness.c", work / "fmi_harness")


def harness_command(exe: Path, plant: Plant, work: Path, pats: np.ndarray, steps: int) -> list[str]:
    vr_file = work / "vr.txt"
    groups = [["x0", "y0"], [f"valve[{i + 1}]" for i in range(plant.layout.n_nozzles)], list(REAL_OUTPUTS),
              [f"sensor[{j + 1}]" for j in range(plant.layout.n_detectors)]]
    vr_file.write_text("\n".join(f"{len(g)} " + " ".join(str(plant.vr(n)) for n in g) for g in groups) + "\n")
    pat_file = work / "patterns.bin"
    pats.tofile(pat_file)
    ident = plant.model_description.coSimulation.modelIdentifier
    lib = Path(plant._dir) / "binaries" / "linux64" / f"{ident}.so"
    return [str(exe), str(lib), plant.model_description.guid, str(vr_file), str(pat_file), str(steps), str(EPISODE),
            repr(START[0]), repr(START[1])]


def run_c(exe: Path, plant: Plant, work: Path, pats: np.ndarray, steps: int) -> tuple[float, float, float]:
    out = subprocess.run(harness_command(exe, plant, work, pats, steps), check=True, capture_output=True,
                         text=True).stdout.split()
    return float(out[0]), float(out[1]), float(out[2])


def instructions(exe: Path, plant: Plant, work: Path, pats: np.ndarray, steps: int) -> int | None:
    """Instructions the harness executes (valgrind's callgrind: repeatable whatever the machine's load)."""
    import re
    import shutil

    if shutil.which("valgrind") is None:
        return None
    r = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={work / 'callgrind.out'}",
                        *harness_command(exe, plant, work, pats, steps)], capture_output=True, text=True)
    m = re.search(r"Collected : (\d+)", r.stderr)
    return int(m.group(1)) if m else None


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
    parser.add_argument("--baseline", type=Path, default=None,
                        help="another build of AirJetSurface.fmu (say, of an earlier revision): (a) for both, "
                             "interleaved, and their ratio; nothing is written")
    args = parser.parse_args()
    if args.baseline is not None:
        return against_baseline(args)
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
    for name, ts in (("(a) C harness -> FMI 2.0 functions", c_times),
                     ("(b) Python -> fmpy -> FMU (co_sim.Plant)", py_times)):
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


def against_baseline(args) -> None:
    """The C harness on this build and on ``args.baseline``, interleaved repetitions, medians and their ratio."""
    with tempfile.TemporaryDirectory() as tmp, Plant("surface") as plant, Plant(str(args.baseline)) as other:
        work = Path(tmp)
        exe = build_harness(work)
        pats = patterns(plant.layout.n_nozzles)
        times: dict[str, list[float]] = {"this build": [], "baseline": []}
        for _ in range(args.repeat):
            for name, p in (("this build", plant), ("baseline", other)):
                t, x, y = run_c(exe, p, work, pats, args.steps)
                times[name].append(t)
        counts = {name: instructions(exe, p, work, pats, 2000) for name, p in (("this build", plant),
                                                                               ("baseline", other))}
    for name, ts in times.items():
        print(f"{name}: {statistics.median(ts) * 1e6:.2f} us/step (median of {args.repeat}; "
              f"{min(ts) * 1e6:.2f} .. {max(ts) * 1e6:.2f})")
    print(f"this build / baseline: {statistics.median(times['this build']) / statistics.median(times['baseline']):.3f}")
    if None not in counts.values():
        a, b = counts["this build"], counts["baseline"]
        print(f"instructions over 2000 steps (callgrind): this build {a:,}, baseline {b:,}: "
              f"{(a - b) / 2000:+.0f} per step ({100 * (a - b) / b:+.3f} %)")


if __name__ == "__main__":
    main()
