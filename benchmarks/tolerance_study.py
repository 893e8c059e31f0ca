"""Error and cost of the FMU integrator's tolerance, against a tight-tolerance run.

Usage::

    python benchmarks/tolerance_study.py

Two scenarios on the surface (failures off): "conveying" (the part fed at (7.5, 1.5) mm at
-30 mm/s into a field of y-jets north and x-jets towards x = 7.5 mm, 0.5 s) and "random"
(a fixed random valve pattern around a part starting at (6, 7) mm with some speed, 1 s).
For each (rtol, atol): the largest position error against rtol 1e-11 / atol 1e-14, and the
integrator's accepted steps and right-hand-side evaluations per 0.01 s period.
"""

from __future__ import annotations

import ctypes
import json
import sys
from pathlib import Path

import numpy as np
from fmpy import read_model_description

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "build"
TOLERANCES = [(1e-3, 1e-6), (1e-4, 1e-7), (1e-5, 1e-8), (1e-6, 1e-9), (1e-8, 1e-11)]


def main() -> None:
    lib = ctypes.CDLL(str(BUILD / "test" / "libairjet_surface.so"))
    vp, d, dp = ctypes.c_void_p, ctypes.c_double, ctypes.POINTER(ctypes.c_double)
    lib.airjet_test_new.restype = vp
    lib.airjet_test_set.argtypes = [vp, ctypes.c_uint, d]
    lib.airjet_test_state.argtypes = [vp]
    lib.airjet_test_state.restype = dp
    lib.airjet_test_advance.argtypes = [vp, d]
    lib.airjet_test_free.argtypes = [vp]
    lib.airjet_test_stats.argtypes = [vp, dp, dp, dp]
    lib.airjet_initialize.argtypes = [vp, d, ctypes.c_char_p, ctypes.c_size_t]
    md_xml = read_model_description(str(BUILD / "AirJetSurface.fmu"), validate=False)
    vr = {v.name: v.valueReference for v in md_xml.modelVariables}
    layout = json.loads((ROOT / "fmu_build" / "layouts" / "surface.json").read_text())
    field = [int(np.sign(7.5 - n["x"])) if n["axis"] == "x" else 1 for n in layout["nozzles"]]
    scenarios = {
        "conveying": (dict(x0=7.5e-3, y0=1.5e-3, vx0=-0.03), field, 0.5),
        "random": (dict(x0=6e-3, y0=7e-3, theta0=0.3, vx0=0.02, vy0=-0.01, omega0=1.0),
                   np.random.default_rng(3).integers(-1, 2, 96).tolist(), 1.0),
    }

    def run(start, valves, duration, rtol, atol):
        md = lib.airjet_test_new()
        for name, value in {**start, "failure_probability": 0.0, "rtol": rtol, "atol": atol}.items():
            assert lib.airjet_test_set(md, vr[name], value) == 0
        for i, a in enumerate(valves):
            lib.airjet_test_set(md, vr[f"valve[{i + 1}]"], a)
        lib.airjet_initialize(md, 0.0, ctypes.create_string_buffer(512), 512)
        n = round(duration / 0.01)
        out = []
        for k in range(1, n + 1):
            assert lib.airjet_test_advance(md, k * 0.01) == 0
            out.append(np.ctypeslib.as_array(lib.airjet_test_state(md), shape=(6,))[:2].copy())
        acc, rej, rhs = d(), d(), d()
        lib.airjet_test_stats(md, acc, rej, rhs)
        lib.airjet_test_free(md)
        return np.array(out), acc.value / n, rej.value / n, rhs.value / n

    print("| scenario | rtol | atol | max position error (um) | accepted steps / period | rejected / period | RHS evaluations / period |")
    print("|---|---|---|---|---|---|---|")
    for name, (start, valves, duration) in scenarios.items():
        ref = run(start, valves, duration, 1e-11, 1e-14)[0]
        for rtol, atol in TOLERANCES:
            out, acc, rej, rhs = run(start, valves, duration, rtol, atol)
            err = np.abs(out - ref).max() * 1e6
            print(f"| {name} | {rtol:g} | {atol:g} | {err:.2f} | {acc:.2f} | {rej:.2f} | {rhs:.1f} |")


if __name__ == "__main__":
    sys.exit(main())
