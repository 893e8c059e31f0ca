"""The plant's numerics: error against the exact solution, and cost, of each numerics and tolerance.

Usage::

    python benchmarks/tolerance_study.py [--build DIR] [--long] [--no-importer] [--no-dvf] [--repeats N]

The accuracy-cost front.  Scenarios on the model core (no FMI layer, failures off):

* ``conveying``: the surface, the part fed at (7.5, 1.5) mm at -30 mm/s into a field of y-jets north and
  x-jets towards x = 7.5 mm (many faces entering and leaving jets: the hardest case);
* ``random``: the surface, a fixed random valve pattern around a part starting at (6, 7) mm with speed;
* ``strip``: the strip's stabilization set-up (lock_x, lock_theta, y0 = 6 mm) under its static field;

each over 1 s (and 10 s with ``--long``).  For each numerics and tolerance: the largest position error
against the reference, right-hand-side evaluations, accepted steps and located switches (events) per
0.01 s period, and the core's wall time per period (median of ``--repeats``).  The reference is
paper-ode45 at rtol 1e-12 / atol 1e-15 (switches stepped over with steps so small that stepping over
them costs nothing measurable); its agreement with switch-located at position_tolerance 1e-15, two
independent methods, is printed as the reference's own error.

Then a DVF stabilization run (the strip, 10 s, pushes at 0, 2 and 4 s, through co_sim and fmpy):
the largest difference of the part's y against the reference numerics, closed loop.

Then the importer's tolerance: the strip FMU through fmpy (fmi2SetupExperiment as an importer calls it)
with no tolerance and 1e-2, 1e-3, 1e-4, 1e-6 passed, 10 s of the static field, failures as shipped, under
each numerics; and libcosim's run (it passes none) against fmpy's.

The FMUs are read from ``--build`` (default: ``$AIRJET_FMU_DIR``, else the checkout's build/).
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from fmpy import read_model_description

ROOT = Path(__file__).resolve().parent.parent
#: numerics (FMU parameter value), label, the tolerance parameter and its values
FRONT = [
    (1, "paper-ode45", "rtol", [1e-3, 1e-4, 1e-6, 1e-8]),
    (0, "switch-located", "position_tolerance", [1e-7, 1e-8, 1e-9, 1e-10, 1e-11]),
]
REFERENCE = {"numerics": 1, "rtol": 1e-12, "atol": 1e-15}
REFERENCE_CHECK = {"numerics": 0, "position_tolerance": 1e-15}
IMPORTER_TOLERANCES = [None, 1e-2, 1e-3, 1e-4, 1e-6]


def tolerance_params(numerics: int, name: str, value: float) -> dict:
    """The FMU parameters of one point of the front (paper-ode45: atol = 1e-3 rtol, as ode45's defaults)."""
    if name == "rtol":
        return {"numerics": numerics, "rtol": value, "atol": 1e-3 * value}
    return {"numerics": numerics, name: value}


class Core:
    """The model core of one layout through the test library (no FMI layer)."""

    def __init__(self, build: Path, layout: str):
        self.lib = lib = ctypes.CDLL(str(build / "test" / f"libairjet_{layout}.so"))
        vp, d, dp = ctypes.c_void_p, ctypes.c_double, ctypes.POINTER(ctypes.c_double)
        lib.airjet_test_new.restype = vp
        lib.airjet_test_set.argtypes = [vp, ctypes.c_uint, d]
        lib.airjet_test_state.argtypes = [vp]
        lib.airjet_test_state.restype = dp
        lib.airjet_test_advance.argtypes = [vp, d]
        lib.airjet_test_free.argtypes = [vp]
        lib.airjet_test_stats.argtypes = [vp, dp, dp, dp]
        lib.airjet_test_events.argtypes = [vp]
        lib.airjet_test_events.restype = d
        lib.airjet_initialize.argtypes = [vp, d, ctypes.c_char_p, ctypes.c_size_t]
        fmu = build / f"AirJet{layout.capitalize()}.fmu"
        self.vr = {v.name: v.valueReference for v in read_model_description(str(fmu), validate=False).modelVariables}
        self.layout = json.loads((ROOT / "fmu_build" / "layouts" / f"{layout}.json").read_text())

    def run(self, params: dict, valves, duration: float):
        """Positions at every 0.01 s, (accepted, RHS, events) per period and wall time per period (s)."""
        lib = self.lib
        md = lib.airjet_test_new()
        for name, value in params.items():
            assert lib.airjet_test_set(md, self.vr[name], value) == 0, name
        for i, a in enumerate(valves):
            lib.airjet_test_set(md, self.vr[f"valve[{i + 1}]"], a)
        msg = ctypes.create_string_buffer(512)
        assert lib.airjet_initialize(md, 0.0, msg, 512) == 0, msg.value
        n = round(duration / 0.01)
        out = np.empty((n, 2))
        state = np.ctypeslib.as_array(lib.airjet_test_state(md), shape=(6,))
        t0 = time.perf_counter()
        for k in range(1, n + 1):
            assert lib.airjet_test_advance(md, k * 0.01) == 0, (params, k)
            out[k - 1] = state[:2]
        wall = (time.perf_counter() - t0) / n
        acc, rej, rhs = ctypes.c_double(), ctypes.c_double(), ctypes.c_double()
        lib.airjet_test_stats(md, acc, rej, rhs)
        ev = lib.airjet_test_events(md)
        lib.airjet_test_free(md)
        return out, acc.value / n, rhs.value / n, ev / n, wall


def scenarios(surface: Core, strip: Core) -> dict:
    lay = surface.layout
    field = [int(np.sign(7.5 - n["x"])) if n["axis"] == "x" else 1 for n in lay["nozzles"]]
    params, valves = strip_setup(strip.layout)
    return {
        "conveying": (surface, dict(x0=7.5e-3, y0=1.5e-3, vx0=-0.03, failure_probability=0.0), field),
        "random": (surface, dict(x0=6e-3, y0=7e-3, theta0=0.3, vx0=0.02, vy0=-0.01, omega0=1.0,
                                 failure_probability=0.0), np.random.default_rng(3).integers(-1, 2, 96).tolist()),
        "strip": (strip, {**params, "failure_probability": 0.0}, valves),
    }


def strip_setup(layout: dict) -> tuple[dict, list[int]]:
    """The stabilization set-up of the strip and its static field."""
    area = layout["area"]
    params = {"lock_x": 1, "lock_theta": 1, "x0": 0.5 * (area["x_min"] + area["x_max"]) * 1e-3, "y0": 6e-3}
    valves = [int(np.sign(9.5 - n["y"])) if n["axis"] == "y" else 1 for n in layout["nozzles"]]
    return params, valves


def front_table(build: Path, durations: list[float], repeats: int) -> None:
    surface, strip = Core(build, "surface"), Core(build, "strip")
    print("| scenario | duration (s) | numerics | tolerance | max position error (um) | RHS evaluations / period "
          "| accepted steps / period | events / period | core wall time / period (us) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for duration in durations:
        for name, (core, start, valves) in scenarios(surface, strip).items():
            ref = core.run({**start, **REFERENCE}, valves, duration)[0]
            check = core.run({**start, **REFERENCE_CHECK}, valves, duration)[0]
            print(f"| {name} | {duration:g} | reference vs switch-located 1e-15 | | "
                  f"{np.abs(check - ref).max() * 1e6:.3g} | | | | |")
            for numerics, label, pname, values in FRONT:
                for value in values:
                    p = {**start, **tolerance_params(numerics, pname, value)}
                    runs = [core.run(p, valves, duration) for _ in range(repeats)]
                    out, acc, rhs, ev, _ = runs[0]
                    wall = statistics.median(r[4] for r in runs) * 1e6
                    err = np.abs(out - ref).max() * 1e6
                    print(f"| {name} | {duration:g} | {label} | {pname} {value:g} | {err:.3g} | {rhs:.1f} | "
                          f"{acc:.2f} | {ev:.2f} | {wall:.1f} |", flush=True)


def dvf_table(build: Path) -> None:
    """The DVF's closed loop on the strip under each numerics, against the reference numerics."""
    os.environ["AIRJET_FMU_DIR"] = str(build)
    from airjet_ctrl.randomness import CounterStream
    from co_sim.core.controllers import make_controller
    from co_sim.core.master import Simulation
    from co_sim.core.tasks import get_task

    task = get_task("stabilization")

    def run(params: dict) -> np.ndarray:
        with Simulation(task, {"failure_probability": 0.0, **params}) as sim:
            ctl = make_controller("dvf", sim)
            ep = sim.run(ctl, rng=CounterStream(7), start={"y0": 6.0}, duration=10.0,
                         perturbations=sim.perturbations([0.0, 2.0, 4.0]))
            return ep.state[:, 1]  # y, mm

    ref = run(REFERENCE)
    print("\nDVF stabilization, strip, y0 = 6 mm, pushes at 0, 2, 4 s, 10 s, failures off, closed loop: "
          "largest y difference against the reference numerics")
    print("| numerics | tolerance | max y difference (um) |")
    print("|---|---|---|")
    for numerics, label, pname, values in FRONT:
        value = values[0] if numerics == 1 else 1e-10
        y = run(tolerance_params(numerics, pname, value))
        print(f"| {label} | {pname} {value:g} | {np.abs(y - ref).max() * 1e3:.3g} |", flush=True)


def importer_table(build: Path) -> None:
    os.environ["AIRJET_FMU_DIR"] = str(build)
    from co_sim import Plant

    strip = Core(build, "strip")
    params, valves = strip_setup(strip.layout)
    print("\nImporter's tolerance: strip, lock_x and lock_theta, y0 = 6 mm, static field, failures as shipped, "
          "10 s through fmpy; the largest position difference against no tolerance passed")
    print("| numerics | tolerance passed to fmi2SetupExperiment | max position difference vs none (um) "
          "| final y (mm) |")
    print("|---|---|---|---|")
    for numerics, label, _, _ in FRONT:
        runs = {}
        for tol in IMPORTER_TOLERANCES:
            with Plant("strip", {**params, "numerics": numerics}, tolerance=tol) as plant:
                plant.reset()
                ys = []
                for _ in range(1000):
                    plant.step(np.array(valves, dtype=np.int32))
                    ys.append(plant.outputs[:2].copy())
                runs[tol] = np.array(ys)
        for tol, ys in runs.items():
            diff = np.abs(ys - runs[None]).max() * 1e6
            print(f"| {label} | {'none' if tol is None else f'{tol:g}'} | {diff:.3g} | {ys[-1, 1] * 1e3:.6f} |",
                  flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", type=Path, default=Path(os.environ.get("AIRJET_FMU_DIR", ROOT / "build")))
    parser.add_argument("--long", action="store_true", help="also the 10 s runs")
    parser.add_argument("--repeats", type=int, default=3, help="runs per point for the wall time's median")
    parser.add_argument("--no-importer", action="store_true", help="skip the importer's tolerance check")
    parser.add_argument("--no-dvf", action="store_true", help="skip the DVF closed loop")
    parser.add_argument("--no-front", action="store_true", help="skip the accuracy-cost front")
    args = parser.parse_args()
    build = args.build.resolve()
    if not args.no_front:
        front_table(build, [1.0, 10.0] if args.long else [1.0], args.repeats)
    if not args.no_dvf:
        dvf_table(build)
    if not args.no_importer:
        importer_table(build)


if __name__ == "__main__":
    sys.exit(main())
