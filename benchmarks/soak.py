"""Soak: a long run of the FMU with states and instances cycled, and a training killed and resumed again and again.

Usage::

    python benchmarks/soak.py fmu [--periods 1000000]
    python benchmarks/soak.py train [--trials 300] [--kills 5] [--seed 4] [--expected-s S]

``fmu``: ``--periods`` periods of AirJetSurface.fmu from a C harness (benchmarks/state_harness.c),
a state saved, serialized, deserialized and restored every 50 periods, the instance freed and made
again every 100,000; the harness's resident memory is sampled every 100,000 periods.  Passes
when it grows by at most 1 MiB after the first sample (the warm-up).

``train``: ``airjet train --task stabilization --trials N --checkpoint-every 5`` once without
interruption, and once killed (SIGKILL) ``--kills`` times at random moments, each time resumed
with ``--resume``; passes when the resumed run's policy tables, history and summary equal the
uninterrupted run's.  Prints the wall times.
"""

from __future__ import annotations

import argparse
import json
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def soak_fmu(periods: int) -> bool:
    from fmpy import read_model_description

    from co_sim import REAL_OUTPUTS, find_fmu

    path = find_fmu("surface")
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        groups = [["x0", "y0"], [f"valve[{i + 1}]" for i in range(96)], list(REAL_OUTPUTS),
                  [f"sensor[{j + 1}]" for j in range(100)]]
        (tmp / "vr.txt").write_text("\n".join(f"{len(g)} " + " ".join(str(vr[n]) for n in g) for g in groups))
        from harnesses import compile_harness

        exe = compile_harness("state_harness.c", tmp / "state_harness")
        import zipfile

        with zipfile.ZipFile(path) as z:
            z.extract("binaries/linux64/AirJetSurface.so", tmp)
        t0 = time.perf_counter()
        out = subprocess.run([str(exe), str(tmp / "binaries/linux64/AirJetSurface.so"), md.guid, str(tmp / "vr.txt"),
                              "soak", "-", str(periods)], capture_output=True, text=True)
        wall = time.perf_counter() - t0
    if out.returncode != 0:
        print(out.stderr)
        return False
    samples = [tuple(map(int, line.split())) for line in out.stdout.split("\n") if line.strip()]
    for done, kb in samples:
        print(f"{done:>9} periods: resident {kb / 1024:.2f} MiB")
    growth = (samples[-1][1] - samples[0][1]) / 1024
    print(f"{periods} periods in {wall:.1f} s; growth after the first sample: {growth:+.3f} MiB (limit 1 MiB)")
    return growth <= 1.0


def soak_train(trials: int, kills: int, seed: int, expected_s: float | None = None) -> bool:
    airjet = str(Path(sys.executable).parent / "airjet")
    args = ["train", "--task", "stabilization", "--trials", str(trials), "--checkpoint-every", "5", "--seed", "4",
            "--no-progress"]
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        whole = subprocess.Popen([airjet, *args, "--out", str(tmp / "whole")], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.PIPE)
        if expected_s is None:  # one after the other: the kills are spread over the uninterrupted run's time
            whole.wait()
            whole_wall = time.perf_counter() - t0
            print(f"uninterrupted: {whole_wall:.1f} s", flush=True)
        else:  # side by side (two cores): the kills are spread over the expected time
            whole_wall = expected_s
        out = tmp / "hit"
        t1 = time.perf_counter()
        for k in range(kills + 1):
            resume = ["--resume"] if (out / "checkpoint.npz").exists() else []
            proc = subprocess.Popen([airjet, *args, *resume, "--out", str(out)], stdout=subprocess.DEVNULL,
                                    stderr=subprocess.PIPE)
            if k < kills:
                time.sleep(rng.uniform(0.2, 0.8) * whole_wall / (kills + 1))
                if proc.poll() is None:
                    proc.send_signal(signal.SIGKILL)
                    print(f"killed run {k + 1} at a random moment ({time.perf_counter() - t1:.0f} s)", flush=True)
            proc.wait()
        print(f"killed {kills} times and resumed: {time.perf_counter() - t1:.1f} s in all", flush=True)
        if whole.wait() != 0:
            raise SystemExit(f"the uninterrupted run failed: {whole.stderr.read().decode()[-500:]}")
        print(f"uninterrupted: {time.perf_counter() - t0:.1f} s", flush=True)
        from airjet_ctrl.tabular import TabularController

        a = TabularController.load(tmp / "whole" / "policy.npz")
        b = TabularController.load(out / "policy.npz")
        same_tables = all((a.learners.state_dict()[k] == b.learners.state_dict()[k]).all()
                          for k in a.learners.state_dict())
        same_history = (tmp / "whole" / "history.csv").read_text() == (out / "history.csv").read_text()
        sa = json.loads((tmp / "whole" / "summary.json").read_text())
        sb = json.loads((out / "summary.json").read_text())
        # train_wall_s, train_steps, train_steps_per_s: of the last process only (the others were killed)
        keys = [k for k in sa if not k.startswith("train_")]
        same_summary = {k: sa[k] for k in keys} == {k: sb.get(k) for k in keys}
        print(f"policy tables equal: {same_tables}; history equal: {same_history}; summary (evaluation, "
              f"configuration, reading) equal: {same_summary}")
        return same_tables and same_history and same_summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("fmu")
    p.add_argument("--periods", type=int, default=1_000_000)
    p = sub.add_parser("train")
    p.add_argument("--trials", type=int, default=300)
    p.add_argument("--kills", type=int, default=5)
    p.add_argument("--seed", type=int, default=4)
    p.add_argument("--expected-s", type=float, default=None,
                   help="run the uninterrupted training beside the killed one, the kills spread over this many s")
    args = parser.parse_args()
    ok = soak_fmu(args.periods) if args.what == "fmu" else soak_train(args.trials, args.kills, args.seed,
                                                                       args.expected_s)
    print("PASS" if ok else "FAIL")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
