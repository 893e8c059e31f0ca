"""The performance table: the model's limit, the FMI layer, fmpy, the learning loops, the numpy peer, experiments.

Usage::

    python benchmarks/bench_all.py [--steps 20000] [--repeat 5] [--skip-experiments]

Scenario for (1)-(3) and (5): the surface FMU, the object starting at the centre, valve
patterns recorded from a running SOaN learner (conveying-local), the state after
initialization restored every 50 steps (episodes).  Every figure is steps of 0.01 s per
second of one core: median over the repetitions, with the min .. max spread; (1)-(3)
run interleaved in one invocation.  Writes benchmarks/RESULTS.md.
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
from bench_fmu import EPISODE, build_harness, run_c, run_fmpy
from bench_loop import loop_rate
from numpy_peer import NumpyPlant

from co_sim import (
    Plant,
    Simulation,
    get_task,
    make_local_controller,
)

ROOT = Path(__file__).resolve().parent.parent

START = (7.5e-3, 7.5e-3)


def learner_patterns(n: int = 2000) -> np.ndarray:
    """Valve patterns of a SOaN learner at work (conveying-local, learning on)."""
    with Simulation(get_task("conveying-local")) as sim:
        ctl = make_local_controller("soan", sim.layout)
        out, k = [], 0
        while sum(len(p) for p in out) < n:
            out.append(sim.run(ctl, rng=np.random.default_rng([3, k]), learn=True).valves)
            k += 1
    return np.concatenate(out)[:n].astype(np.int32)


def core_harness(work: Path) -> Path:
    src = ROOT / "build" / "fmu" / "surface" / "sources"
    exe = work / "core_harness"
    files = [src / f for f in ("model.c", "thrust.c", "failures.c", "dynamics.c", "layout.c")]
    subprocess.run(["gcc", "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-ffp-contract=off", f"-I{src}",
                    *map(str, files), str(ROOT / "benchmarks" / "core_harness.c"), "-o", str(exe), "-lm"], check=True)
    return exe


def spread(ts):
    return statistics.median(ts), min(ts), max(ts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--skip-experiments", action="store_true")
    args = ap.parse_args()
    pats = learner_patterns()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp, Plant("surface") as plant:
        work = Path(tmp)
        fmi = build_harness(work)
        core = core_harness(work)
        pats.tofile(work / "patterns.bin")
        t1, t2, t3 = [], [], []
        for _ in range(args.repeat):
            out = subprocess.run([str(core), str(work / "patterns.bin"), str(args.steps), str(EPISODE),
                                  repr(START[0]), repr(START[1])], capture_output=True, text=True,
                                 check=True).stdout.split()
            t1.append(float(out[0]))
            tc, xc, yc = run_c(fmi, plant, work, pats, args.steps)
            t2.append(tc)
            tp, xp, yp = run_fmpy(plant, pats, args.steps)
            t3.append(tp)
            assert (float(out[1]), float(out[2])) == (xc, yc) == (xp, yp), "the three loops must agree"
    rows["(1) model core step in C, no FMI layer"] = spread([1 / t for t in t1])
    rows["(2) FMU through its FMI 2.0 functions from C"] = spread([1 / t for t in t2])
    rows["(3) FMU through fmpy (co_sim.Plant)"] = spread([1 / t for t in t3])
    for kind, label in (("soan", "(4) learning loop: FMU + 96 SOaN agents, options (conveying-local)"),
                        ("qlambda", "(4) learning loop: FMU + 96 Q(lambda) agents (conveying, bias)")):
        rows[label] = spread([loop_rate(kind, 100)[0] for _ in range(3)])
    # (5) the numpy + solve_ivp peer, on the same patterns and restores
    with Plant("surface") as plant:
        peer = NumpyPlant(plant.layout.nozzle_xy, plant.layout.nozzle_axis)
    n5 = 300
    t5 = []
    for _ in range(3):
        s0 = np.array([*START, 0, 0, 0, 0.0])
        s = s0.copy()
        t0 = time.perf_counter()
        for k in range(n5):
            if k and k % EPISODE == 0:
                s = s0.copy()
            s = peer.step(s, pats[k % len(pats)])
        t5.append(n5 / (time.perf_counter() - t0))
    rows["(5) peer: numpy + scipy solve_ivp(RK45) per period, failures off"] = spread(t5)
    # the peer against the FMU on one trajectory (failures off, tight tolerances)
    tight = NumpyPlant(peer.c * 1e3, np.where(peer.e[:, 0] == 1, 0, 1), rtol=1e-9, atol=1e-12)
    with Plant("surface", {"failure_probability": 0.0, "rtol": 1e-9, "atol": 1e-12}) as plant:
        plant.reset(x0=START[0], y0=START[1])
        s = np.array([*START, 0, 0, 0, 0.0])
        err = 0.0
        for k in range(50):
            plant.step(pats[k])
            s = tight.step(s, pats[k])
            err = max(err, float(np.abs(plant.outputs[:2] - s[:2]).max()))
        moved = float(np.abs(plant.outputs[:2] - np.array(START)).max())
    experiments = {}
    if not args.skip_experiments:
        for name, cmd in (("table 1, paper's settings (15 runs x 400 episodes)", ["table1"]),
                          ("airjet compare --quick", ["compare", "--quick"])):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                subprocess.run([str(Path(sys.executable).parent / "airjet"), *cmd, "--out", tmp, "--force",
                                *(["--no-progress"] if cmd == ["table1"] else [])], check=True, capture_output=True)
                experiments[name] = time.perf_counter() - t0
    r1, r2, r3 = (rows[k][0] for k in list(rows)[:3])
    r5 = rows["(5) peer: numpy + scipy solve_ivp(RK45) per period, failures off"][0]
    r4 = [v[0] for k, v in rows.items() if k.startswith("(4)")]
    lines = [f"Machine: {platform.machine()}, {platform.processor() or 'cpu'}, Python {platform.python_version()}; "
             f"steps of 0.01 s per second of one core; median of {args.repeat} (1-3) or 3 (4-5) repetitions.", "",
             "| loop | steps/s (median) | min .. max |", "|---|---|---|"]
    lines += [f"| {k} | {m:,.0f} | {lo:,.0f} .. {hi:,.0f} |" for k, (m, lo, hi) in rows.items()]
    lines += ["", "| ratio | value |", "|---|---|",
              f"| time per step (2)/(1): FMI layer | {r1 / r2:.3f} |",
              f"| time per step (3)/(2): Python and fmpy | {r2 / r3:.3f} |",
              f"| (4) slowest learning loop, steps/s | {min(r4):,.0f} |",
              f"| speed (4)/(5): slowest learning loop vs the numpy peer's plant alone | {min(r4) / r5:.0f} |",
              f"| speed (3)/(5): our plant through fmpy vs the numpy peer | {r3 / r5:.0f} |", "",
              f"Peer vs FMU on one trajectory (50 periods, failures off, rtol 1e-9 both): largest position "
              f"difference {err:.2e} m over a {moved * 1e3:.2f} mm move."]
    if experiments:
        lines += ["", "| experiment (all cores) | wall time (s) |", "|---|---|"]
        lines += [f"| {k} | {v:.1f} |" for k, v in experiments.items()]
    text = "\n".join(lines)
    print(text)
    (ROOT / "benchmarks" / "RESULTS.md").write_text("# Benchmarks\n\nCommand: `python benchmarks/bench_all.py`\n\n"
                                                    + text + "\n")


if __name__ == "__main__":
    main()
