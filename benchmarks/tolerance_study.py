"""Error and cost of the FMU integrator's tolerance, against a tight-tolerance run.

Usage::

    python benchmarks/tolerance_study.py [--build DIR] [--events on|off|both] [--no-importer]

Two scenarios on the surface (failures off): "conveying" (the part fed at (7.5, 1.5) mm at
-30 mm/s into a field of y-jets north and x-jets towards x = 7.5 mm, 0.5 s) and "random"
(a fixed random valve pattern around a part starting at (6, 7) mm with some speed, 1 s).
For each (rtol, atol = 1e-3 rtol): the largest position error against rtol 1e-11 / atol
1e-14, and the integrator's accepted and rejected steps, right-hand-side evaluations and
located switches (events) per 0.01 s period, with the FMU's parameter ``event_location``
on and off (``--events``; a build without the parameter is reported as such).

Then the importer's tolerance sensitivity: the strip FMU (through co_sim.Plant, i.e. fmpy and
fmi2SetupExperiment as an importer calls it) in the stabilization set-up (lock_x,
lock_theta, x0 at the strip's centre line, y0 = 6 mm, failures on as shipped) under the
static field (y-jets towards y = 9.5 mm, x-jets towards +x), 1 s: the largest position
difference between no tolerance passed (the FMU's default) and each tolerance passed, and
the cost per period at the rtol the FMU then uses.

The FMUs are read from ``--build`` (default: ``$AIRJET_FMU_DIR``, else the checkout's build/).
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import sys
from pathlib import Path

import numpy as np
from fmpy import read_model_description

ROOT = Path(__file__).resolve().parent.parent
TOLERANCES = [(1e-3, 1e-6), (1e-4, 1e-7), (1e-6, 1e-9), (1e-9, 1e-12)]
REFERENCE = (1e-11, 1e-14)
IMPORTER_TOLERANCES = [None, 1e-3, 1e-4, 1e-5, 1e-6]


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
        lib.airjet_initialize.argtypes = [vp, d, ctypes.c_char_p, ctypes.c_size_t]
        fmu = build / f"AirJet{layout.capitalize()}.fmu"
        self.vr = {v.name: v.valueReference for v in read_model_description(str(fmu), validate=False).modelVariables}
        self.has_events = "event_location" in self.vr
        if self.has_events:
            lib.airjet_test_events.argtypes = [vp]
            lib.airjet_test_events.restype = d
        self.layout = json.loads((ROOT / "fmu_build" / "layouts" / f"{layout}.json").read_text())

    def run(self, params: dict, valves, duration: float, events: bool | None = None):
        """Positions at every 0.01 s and (accepted, rejected, RHS, events) per period."""
        lib = self.lib
        md = lib.airjet_test_new()
        if events is not None:
            params = {**params, "event_location": int(events)}
        for name, value in params.items():
            assert lib.airjet_test_set(md, self.vr[name], value) == 0, name
        for i, a in enumerate(valves):
            lib.airjet_test_set(md, self.vr[f"valve[{i + 1}]"], a)
        msg = ctypes.create_string_buffer(512)
        assert lib.airjet_initialize(md, 0.0, msg, 512) == 0, msg.value
        n = round(duration / 0.01)
        out = []
        for k in range(1, n + 1):
            assert lib.airjet_test_advance(md, k * 0.01) == 0
            out.append(np.ctypeslib.as_array(lib.airjet_test_state(md), shape=(6,))[:2].copy())
        acc, rej, rhs = ctypes.c_double(), ctypes.c_double(), ctypes.c_double()
        lib.airjet_test_stats(md, acc, rej, rhs)
        ev = lib.airjet_test_events(md) if self.has_events else float("nan")
        lib.airjet_test_free(md)
        return np.array(out), acc.value / n, rej.value / n, rhs.value / n, ev / n


def surface_scenarios(layout: dict) -> dict:
    field = [int(np.sign(7.5 - n["x"])) if n["axis"] == "x" else 1 for n in layout["nozzles"]]
    return {
        "conveying": (dict(x0=7.5e-3, y0=1.5e-3, vx0=-0.03), field, 0.5),
        "random": (dict(x0=6e-3, y0=7e-3, theta0=0.3, vx0=0.02, vy0=-0.01, omega0=1.0),
                   np.random.default_rng(3).integers(-1, 2, 96).tolist(), 1.0),
    }


def strip_setup(layout: dict) -> tuple[dict, list[int]]:
    """The stabilization set-up of the importer check and its static field."""
    area = layout["area"]
    params = {"lock_x": 1, "lock_theta": 1, "x0": 0.5 * (area["x_min"] + area["x_max"]) * 1e-3, "y0": 6e-3}
    valves = [int(np.sign(9.5 - n["y"])) if n["axis"] == "y" else 1 for n in layout["nozzles"]]
    return params, valves


def tolerance_table(build: Path, modes: list) -> None:
    core = Core(build, "surface")
    print("| scenario | event location | rtol | atol | max position error (um) | accepted steps / period "
          "| rejected / period | RHS evaluations / period | events / period |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, (start, valves, duration) in surface_scenarios(core.layout).items():
        base = {**start, "failure_probability": 0.0}
        for events in modes:
            label = "n/a (build without it)" if events is None else ("on" if events else "off")
            ref = core.run({**base, "rtol": REFERENCE[0], "atol": REFERENCE[1]}, valves, duration, events)[0]
            for rtol, atol in TOLERANCES:
                out, acc, rej, rhs, ev = core.run({**base, "rtol": rtol, "atol": atol}, valves, duration, events)
                err = np.abs(out - ref).max() * 1e6
                print(f"| {name} | {label} | {rtol:g} | {atol:g} | {err:.3g} | {acc:.2f} | {rej:.2f} | {rhs:.1f} "
                      f"| {ev:.2f} |")
        if len(modes) == 2:
            refs = [core.run({**base, "rtol": REFERENCE[0], "atol": REFERENCE[1]}, valves, duration, e)[0]
                    for e in modes]
            print(f"| {name} | reference on vs off | {REFERENCE[0]:g} | {REFERENCE[1]:g} | "
                  f"{np.abs(refs[0] - refs[1]).max() * 1e6:.3g} | | | | |")


def importer_table(build: Path) -> None:
    os.environ["AIRJET_FMU_DIR"] = str(build)
    sys.path.insert(0, str(ROOT))
    from co_sim import Plant

    core = Core(build, "strip")
    params, valves = strip_setup(core.layout)
    atol = float(read_default(build, "atol"))
    for events in ([False, True] if core.has_events else [None]):
        extra = {} if events is None else {"event_location": events}
        rtol_default = None
        runs = {}
        for tol in IMPORTER_TOLERANCES:
            with Plant("strip", {**params, **extra}, tolerance=tol) as plant:
                rtol_default = float(plant.parameter("rtol"))
                plant.reset()
                ys = []
                for _ in range(100):
                    plant.step(np.array(valves, dtype=np.int32))
                    ys.append(plant.outputs[:2].copy())
                runs[tol] = np.array(ys)
        label = "" if events is None else f", event_location {'on' if events else 'off'}"
        print(f"\nImporter tolerance sensitivity{label}: strip, lock_x and lock_theta, y0 = 6 mm, static field, "
              f"failures as shipped, 1 s; FMU default rtol = {rtol_default:g}, atol = {atol:g}")
        print("| tolerance passed to fmi2SetupExperiment | max position difference vs none (um) | final y (mm) "
              "| RHS evaluations / period at that rtol (core) |")
        print("|---|---|---|---|")
        for tol, ys in runs.items():
            diff = np.abs(ys - runs[None]).max() * 1e6
            rtol = rtol_used(build, tol, rtol_default)
            cost = core.run({**params, "rtol": rtol, "atol": atol}, valves, 1.0, events)[3]
            print(f"| {'none' if tol is None else f'{tol:g}'} | {diff:.3g} | {ys[-1, 1] * 1e3:.6f} "
                  f"| {cost:.1f} (rtol {rtol:g}) |")


def read_default(build: Path, name: str) -> float:
    md = read_model_description(str(build / "AirJetStrip.fmu"), validate=False)
    return next(float(v.start) for v in md.modelVariables if v.name == name)


def rtol_used(build: Path, tol: float | None, default: float) -> float:
    """The rtol the FMU integrates with for an importer's tolerance (as instance.c maps it)."""
    if tol is None:
        return default
    lib = ctypes.CDLL(str(build / "test" / "libairjet_strip.so"))
    if hasattr(lib, "airjet_test_rtol_used"):
        lib.airjet_test_rtol_used.argtypes = [ctypes.c_int, ctypes.c_double, ctypes.c_double]
        lib.airjet_test_rtol_used.restype = ctypes.c_double
        return lib.airjet_test_rtol_used(1, tol, default)
    return tol  # before the change: the importer's tolerance, whatever it is


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", type=Path, default=Path(os.environ.get("AIRJET_FMU_DIR", ROOT / "build")))
    parser.add_argument("--events", choices=("on", "off", "both"), default="both")
    parser.add_argument("--no-importer", action="store_true", help="skip the importer sensitivity check")
    args = parser.parse_args()
    has = Core(args.build, "surface").has_events
    modes = [None] if not has else {"on": [True], "off": [False], "both": [True, False]}[args.events]
    tolerance_table(args.build.resolve(), modes)
    if not args.no_importer:
        importer_table(args.build.resolve())


if __name__ == "__main__":
    sys.exit(main())
