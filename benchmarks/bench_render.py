"""What rendering costs a Gymnasium environment's step (issue 43): median of repetitions, side by side in one run.

    python benchmarks/bench_render.py [--reps 7] [--steps 1000] [--before PATH]

Times ``--steps`` steps of ``AirJetEnv("conveying")`` (the surface: 96 valves, 100 detectors; fixed seeded
actions, a reset at each episode's end) with ``render_mode=None``, with ``render_mode="rgb_array"`` but no
``render()`` call, and with a ``render()`` after every step, the three interleaved in each repetition.
``--before PATH``: also the ``render_mode=None`` loop of another checkout (one without render modes), in a
subprocess with that checkout first on ``PYTHONPATH``, interleaved with this one's (the same loop, timed the same
way in a fresh process each): whether having render modes costs the step anything.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

LOOP = """
import json, sys, time
import numpy as np
from co_sim.interop.envs import AirJetEnv

def loop(env, steps, render):
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 3, (64, env.action_space.shape[0]))
    env.reset(seed=1)
    t0 = time.perf_counter()
    for k in range(steps):
        _, _, terminated, truncated, _ = env.step(actions[k % 64])
        if render:
            env.render()
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - t0) / steps
"""


def _in_process(steps: int, mode, render: bool) -> float:
    namespace: dict = {}
    exec(LOOP, namespace)  # the same loop text as the subprocesses run
    env = namespace["AirJetEnv"]("conveying", render_mode=mode)
    try:
        namespace["loop"](env, 50, render)  # warm: the FMU's first steps, the drawing's first frame
        return namespace["loop"](env, steps, render)
    finally:
        env.close()


def _in_checkout(path: str, steps: int) -> float:
    code = LOOP + f"""
env = AirJetEnv("conveying")
loop(env, 50, False)
print(json.dumps(loop(env, {steps}, False)))
env.close()
"""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([path, os.path.join(path, "fmu_build")])}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=7)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--before", default=None, help="another checkout: its render_mode-free step, side by side")
    args = parser.parse_args()
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    cases = {"render_mode=None": lambda: _in_process(args.steps, None, False),
             "rgb_array, no render()": lambda: _in_process(args.steps, "rgb_array", False),
             "rgb_array, render() every step": lambda: _in_process(args.steps, "rgb_array", True)}
    if args.before:
        cases["this checkout, fresh process"] = lambda: _in_checkout(here, args.steps)
        cases["--before checkout, fresh process"] = lambda: _in_checkout(args.before, args.steps)
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.reps):
        for name, run in cases.items():
            times[name].append(run())
    base = statistics.median(times["render_mode=None"])
    result = {}
    print(f"AirJetEnv('conveying'), {args.steps} steps, median of {args.reps} (interleaved)")
    for name, ts in times.items():
        med = statistics.median(ts)
        result[name] = {"median_us_per_step": med * 1e6, "min_us": min(ts) * 1e6, "max_us": max(ts) * 1e6}
        print(f"  {name:34s} {med * 1e6:9.1f} us/step  [{min(ts) * 1e6:.1f}, {max(ts) * 1e6:.1f}]  "
              f"x{med / base:.3f} of render_mode=None")
    if args.before:
        ratio = statistics.median(times["this checkout, fresh process"]) / statistics.median(
            times["--before checkout, fresh process"])
        print(f"  this checkout / --before, render_mode=None: x{ratio:.3f}")
        result["ratio_to_before"] = ratio
    print(json.dumps(result))


if __name__ == "__main__":
    main()
