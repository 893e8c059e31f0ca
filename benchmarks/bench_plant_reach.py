"""What a plant period costs by where its open jets are: out of the part's reach or within it.

Usage::

    python benchmarks/bench_plant_reach.py [--repeat 9] [--periods 5]

The surface FMU through ``co_sim.Plant``, the part at rest at the surface's centre, from the
same saved state each repetition, the conveying field's valves open on four patterns: none,
only the jets farther than 8 mm from the part, only the nearer ones, all 96.  It prints the
median time per period, under each numerics (the FMU parameter ``numerics``).  The right-hand
side already skips an open jet whose reach band misses the part (``culled()`` in
``fmu_build/src/thrust.c``): jets out of reach cost about what closed valves cost, and the time
of a period with jets open is the jets within reach.

It also times one run in a batch whose other slots are idle, against the same run alone
(the C lockstep, ``co_sim.core.lockstep``): what an idle slot of a batch costs.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from airjet_ctrl.randomness import episode_key
from co_sim import BatchSimulation, Plant, get_task, make_local_controller


def plant_by_reach(repeat: int, periods: int, numerics: int) -> None:
    task = get_task("conveying")
    with Plant("surface", {**task.fixed, "numerics": numerics}) as p:
        lay = p.layout
        field = task.static_field(lay).astype(np.int8)
        d = np.hypot(lay.nozzle_xy[:, 0] - 7.5, lay.nozzle_xy[:, 1] - 7.5)
        far, near = field.copy(), field.copy()
        far[d < 8.0], near[d >= 8.0] = 0, 0
        p.reset(x0=7.5e-3, y0=7.5e-3, vx0=0.0)
        snap = p.save_state()
        for name, v in (("all closed", np.zeros_like(field)), (f"{int((far != 0).sum())} open, > 8 mm away", far),
                        (f"{int((near != 0).sum())} open, within 8 mm", near), ("the field, 96 open", field)):
            ts = []
            for _ in range(repeat):
                p.restore_state(snap)
                t0 = time.perf_counter()
                for _ in range(periods):
                    p.step(v)
                ts.append((time.perf_counter() - t0) / periods)
            print(f"  {name:28s} {statistics.median(ts) * 1e6:7.1f} us per period")


def idle_slots(repeat: int) -> None:
    task = get_task("conveying-local")
    keys0 = [episode_key(9, 0, e) for e in range(6)]
    for R in (1, 32):
        with BatchSimulation(task, R) as sim:
            ts = []
            for _ in range(repeat):
                ctl = make_local_controller("soan", sim.layout, n_runs=R)
                t0 = time.perf_counter()
                res = sim.run(ctl, [keys0] + [[] for _ in range(R - 1)], learn=True)
                ts.append(time.perf_counter() - t0)
            steps = sum(e.steps for e in res[0])
            print(f"  one SOaN run of {steps} steps in {R:2d} slot(s): {statistics.median(ts) * 1e3:6.1f} ms "
                  f"({sim.last_loop} loop)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=9)
    parser.add_argument("--periods", type=int, default=5)
    args = parser.parse_args()
    for numerics, name in enumerate(("switch-located", "paper-ode45")):
        print(f"plant period by the open jets' reach (part at rest at the centre), numerics {name}:")
        plant_by_reach(args.repeat, args.periods, numerics)
    print("idle slots of a batch:")
    idle_slots(max(3, args.repeat // 3))


if __name__ == "__main__":
    main()
