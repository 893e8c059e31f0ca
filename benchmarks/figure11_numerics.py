"""Figure 11 under each numerics and damping reading: pass counts over training x evaluation seeds.

Usage::

    python benchmarks/figure11_numerics.py [--seeds 5] [--evaluations 5] [--readings R ...] [--numerics N ...]
                                           [--out DIR]

For each reading and numerics: Q-learning with the paper's settings (300 trials) on training seeds
1..``--seeds`` (one lockstep batch), then each greedy policy on ``--evaluations`` evaluation seeds
(101, 102, ...: the start's failure seed and the controller's randomness) from y0 = 6 mm with
figure 11's pushes at 0, 2 and 4 s (the reading's ``kick_mm_s``), 6 s.  Per row: evaluations
that held the part (it never left the strip), that settled within +/- 0.5 mm of y_g (over the
last second), that met the paper's band (range over the last second <= 0.15 mm), the median range
over the last second (mm) and the training wall time.  ``--out`` keeps the per-evaluation CSV and the
diagnosis, ``figure11_diagnosis.png``: for each reading, the thrust along y that the greedy policies
command over the (y, dy) tiles around y_g (the mean over the training seeds of F_Ty at the tile's
centre, from the plant's right-hand side, x and theta locked), beside the same map of the DVF (the
dynamic vector field: a damping controller designed on the plant), and the training curves (the
median return per episode over the seeds) under both numerics.
"""

from __future__ import annotations

import argparse
import csv
import ctypes
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from airjet_ctrl.frozen import freeze
from co_sim.core.controllers import make_controller
from co_sim.core.master import Simulation
from co_sim.core.plant import fmu_home
from co_sim.studies.experiments import evaluate_stabilization
from co_sim.studies.readings import NUMERICS, resolve
from co_sim.studies.training import TrainConfig, train_batch


def row(reading_name: str, numerics: str, seeds: int, evaluations: int, out: Path | None) -> dict:
    reading = resolve(reading_name, None, [f"numerics={numerics}"])
    task = reading.task("stabilization")
    cfgs = [TrainConfig.paper("stabilization", seed=s) for s in range(1, seeds + 1)]
    with tempfile.TemporaryDirectory(prefix="airjet-fig11-") as tmp:
        outs = [Path(tmp) / f"s{s}" for s in range(1, seeds + 1)]
        t0 = time.perf_counter()
        results = train_batch(task, cfgs, outs, progress=False, reading=reading)
        wall = time.perf_counter() - t0
    evals = []
    with Simulation(task, reading.parameters_in_force, command_delay=reading.command_delay) as sim:
        for cfg, result in zip(cfgs, results):
            for e in range(101, 101 + evaluations):
                ep, m = evaluate_stabilization(sim, result.controller, e, kick=reading.choice("kick_mm_s"))
                y = ep.state[:, 1]
                last = y[ep.t >= ep.t[-1] - 1.0]
                evals.append({"reading": reading_name, "numerics": numerics, "train_seed": cfg.seed,
                              "evaluation_seed": e, "held": not m["left_area"],
                              "settled_0_5mm": (not m["left_area"]) and float(np.abs(last - task.y_g).max()) <= 0.5,
                              "range_mm": m["oscillation_range"], "steady_error_mm": m["steady_error"]})
        maps = [force_map(sim, freeze(r.controller), reading) for r in results] if out is not None else []
        dvf = force_map(sim, make_controller("dvf", sim), reading) if out is not None else None
    n = len(evals)
    ranges = [r["range_mm"] for r in evals if r["held"]]
    return {"reading": reading_name, "numerics": numerics, "n": n,
            "held": sum(r["held"] for r in evals), "settled": sum(r["settled_0_5mm"] for r in evals),
            "band": sum(r["held"] and r["range_mm"] <= 0.15 for r in evals),
            "median_range": statistics.median(ranges) if ranges else float("nan"),
            "train_wall_s": wall, "evals": evals, "maps": maps, "dvf": dvf,
            "returns": np.median([r.history["return"] for r in results], axis=0)}


#: the diagnosis's window around y_g (mm) and its displacement axis (mm per period)
Y_WINDOW, DY_MAX = 2.0, 0.6


class _Core:
    """The strip's right-hand side through the test library: the thrust along y at a state and valves."""

    def __init__(self, params: dict):
        from fmpy import read_model_description

        build = fmu_home()[0]
        self.lib = lib = ctypes.CDLL(str(build / "test" / "libairjet_strip.so"))
        vp, dp = ctypes.c_void_p, ctypes.POINTER(ctypes.c_double)
        lib.airjet_test_new.restype = vp
        lib.airjet_test_set.argtypes = [vp, ctypes.c_uint, ctypes.c_double]
        lib.airjet_rhs.argtypes = [vp, dp, ctypes.c_long, dp]
        lib.airjet_test_free.argtypes = [vp]
        md = read_model_description(str(build / "AirJetStrip.fmu"), validate=False)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.md = lib.airjet_test_new()
        for name, value in params.items():
            assert lib.airjet_test_set(self.md, self.vr[name], float(value)) == 0, name
        self.m = float(next(v.start for v in md.modelVariables if v.name == "m"))

    def thrust_y(self, s: np.ndarray, valves: np.ndarray) -> float:
        for i, a in enumerate(valves):
            self.lib.airjet_test_set(self.md, self.vr[f"valve[{i + 1}]"], float(a))
        s = np.ascontiguousarray(s, dtype=float)
        ds = np.zeros(6)
        dp = ctypes.POINTER(ctypes.c_double)
        self.lib.airjet_rhs(self.md, s.ctypes.data_as(dp), 0, ds.ctypes.data_as(dp))
        return float(self.m * ds[4])  # vy = 0 in s: the viscous force is not in it

    def close(self) -> None:
        self.lib.airjet_test_free(self.md)


def force_map(sim: Simulation, controller, reading) -> np.ndarray:
    """F_Ty (uN) commanded over the tiles of (y, dy) within Y_WINDOW of y_g and DY_MAX: the controller acts on
    the observation at y with the previous position y - dy (its speed dy / T), the thrust at y at rest."""
    task, T = sim.task, sim.period
    x0 = sim.plant.parameter("x0")
    core = _Core({**reading.parameters_in_force, "failure_probability": 0.0, "lock_x": 1, "lock_theta": 1,
                  "x0": x0, "y0": task.y_g * 1e-3})
    ys = np.linspace(task.y_g - Y_WINDOW, task.y_g + Y_WINDOW, 41)
    dys = np.linspace(-DY_MAX, DY_MAX, 41)
    out = np.zeros((len(dys), len(ys)))
    try:
        for j, y in enumerate(ys):
            for k, dy in enumerate(dys):
                obs = np.array([x0 * 1e3, y - dy, 0.0, 0.0, dy / T, 0.0])
                controller.reset(None)
                controller.act(obs) if hasattr(controller, "tiling") else None  # the previous position
                obs[1] = y
                valves = controller.act(obs)
                out[k, j] = 1e6 * core.thrust_y(np.array([x0, y * 1e-3, 0, 0, 0, 0]), valves)
    finally:
        core.close()
    return out


def plot_diagnosis(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    readings = list(dict.fromkeys(r["reading"] for r in rows))
    numerics = list(dict.fromkeys(r["numerics"] for r in rows))
    fig, axes = plt.subplots(len(readings), len(numerics) + 2, figsize=(4.2 * (len(numerics) + 2), 3.6 * len(readings)),
                             squeeze=False)
    for i, reading in enumerate(readings):
        mine = {r["numerics"]: r for r in rows if r["reading"] == reading}
        first = next(iter(mine.values()))
        y_g = 9.5
        extent = (y_g - Y_WINDOW, y_g + Y_WINDOW, -DY_MAX, DY_MAX)
        panels = [(f"learned, {n} (mean of {len(mine[n]['maps'])} seeds)", np.mean(mine[n]["maps"], axis=0))
                  for n in numerics] + [("DVF (damping controller)", first["dvf"])]
        vmax = max(np.abs(m).max() for _, m in panels) or 1.0
        for j, (title, m) in enumerate(panels):
            ax = axes[i, j]
            im = ax.imshow(m, origin="lower", extent=extent, aspect="auto", cmap="RdBu_r", vmin=-vmax, vmax=vmax)
            ax.axvline(y_g, color="k", lw=0.5)
            ax.axhline(0, color="k", lw=0.5)
            ax.set_title(f"{reading}: {title}", fontsize=8)
            ax.set_xlabel("y (mm)")
            ax.set_ylabel("dy per period (mm)")
        fig.colorbar(im, ax=axes[i, len(panels) - 1], label="F_Ty (uN)")
        ax = axes[i, -1]
        for n in numerics:
            ax.plot(mine[n]["returns"], label=n, lw=0.8)
        ax.set_title(f"{reading}: training, median return over seeds", fontsize=8)
        ax.set_xlabel("episode")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--evaluations", type=int, default=5)
    p.add_argument("--readings", nargs="+", default=["weak-damping", "strong-damping-2mm-v20"])
    p.add_argument("--numerics", nargs="+", default=list(NUMERICS), choices=NUMERICS)
    p.add_argument("--out", type=Path)
    args = p.parse_args()
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
    print("| reading | numerics | held the part | settled within +/- 0.5 mm | range <= 0.15 mm "
          "| median range (mm) | training wall time (s) |")
    print("|---|---|---|---|---|---|---|", flush=True)
    rows = []
    for reading in args.readings:
        for numerics in args.numerics:
            r = row(reading, numerics, args.seeds, args.evaluations, args.out)
            rows.append(r)
            print(f"| {reading} | {numerics} | {r['held']}/{r['n']} | {r['settled']}/{r['n']} | {r['band']}/{r['n']} "
                  f"| {r['median_range']:.3g} | {r['train_wall_s']:.0f} |", flush=True)
    if args.out:
        plot_diagnosis(rows, args.out / "figure11_diagnosis.png")
        with open(args.out / "figure11_evaluations.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]["evals"][0]))
            w.writeheader()
            for r in rows:
                w.writerows(r["evals"])


if __name__ == "__main__":
    main()
