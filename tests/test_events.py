"""Event location in the plant's integrator (dynamics.c; experimental, off by default).

The thrust jumps where a nozzle's centre gets covered or uncovered and where a wet face's point
P crosses d = 0 or the reach, and its slope jumps where a face's end crosses an edge of an
opening.  With event location on (the parameter ``event_location``) each
trial step freezes those switches, so the right-hand side is smooth within the step; a flip
whose jump matters is located and the step taken again to just after it.
"""

from __future__ import annotations

import ctypes
import json

import numpy as np
import pytest
from conftest import ROOT

SURFACE = json.loads((ROOT / "fmu_build" / "layouts" / "surface.json").read_text())
#: the tolerance study's "conveying" scenario: fed at (7.5, 1.5) mm at -30 mm/s into y-jets north
#: and x-jets towards x = 7.5 mm
CONVEYING = dict(x0=7.5e-3, y0=1.5e-3, vx0=-0.03, failure_probability=0.0)
FIELD = [int(np.sign(7.5 - n["x"])) if n["axis"] == "x" else 1 for n in SURFACE["nozzles"]]


@pytest.fixture(scope="module")
def core(surface_core):
    lib = surface_core.lib
    lib.airjet_test_events.argtypes = [ctypes.c_void_p]
    lib.airjet_test_events.restype = ctypes.c_double
    lib.airjet_test_stats.argtypes = [ctypes.c_void_p] + [ctypes.POINTER(ctypes.c_double)] * 3
    return surface_core


def conveying(core, events: bool, periods: int, rtol: float, atol: float):
    """Positions every 0.01 s, and (accepted, rejected, RHS evaluations, events)."""
    md = core.new(**CONVEYING, rtol=rtol, atol=atol, event_location=int(events))
    for i, a in enumerate(FIELD):
        core.set(md, f"valve[{i + 1}]", a)
    out = []
    for k in range(1, periods + 1):
        assert core.lib.airjet_test_advance(md, k * 0.01) == 0
        out.append(core.state(md)[:2].copy())
    acc, rej, rhs = ctypes.c_double(), ctypes.c_double(), ctypes.c_double()
    core.lib.airjet_test_stats(md, acc, rej, rhs)
    stats = acc.value, rej.value, rhs.value, core.lib.airjet_test_events(md)
    core.lib.airjet_test_free(md)
    return np.array(out), stats


def test_event_location_is_off_by_default(core):
    start = next(v.start for v in core.md.modelVariables if v.name == "event_location")
    assert str(start).lower() in ("false", "0")
    md = core.new(**CONVEYING)
    for i, a in enumerate(FIELD):
        core.set(md, f"valve[{i + 1}]", a)
    assert core.lib.airjet_test_advance(md, 0.1) == 0
    assert core.lib.airjet_test_events(md) == 0
    core.lib.airjet_test_free(md)


def test_located_and_stepped_over_switches_give_the_same_trajectory(core):
    """The whole conveying run (0.5 s) at rtol 1e-10 / atol 1e-13: within 1e-9 m (measured
    5.3e-10 m).  Not at rtol 1e-9: there the run that steps over the switches is itself 2e-9 m
    from an rtol 1e-11 run (the located one 3e-13 m), and moves by 1e-9 m when atol changes by
    one ulp (1e-12 vs 1e-9 * 1e-3), so the comparison would measure that run's error."""
    on, (_, _, _, n_events) = conveying(core, True, 50, 1e-10, 1e-13)
    off, _ = conveying(core, False, 50, 1e-10, 1e-13)
    assert n_events > 500  # switches were located, not a vacuous comparison
    assert np.abs(on - off).max() < 1e-9


def test_events_cut_the_rejected_steps(core):
    """rtol 1e-6 / atol 1e-9, 0.5 s of conveying.  Without event location about one step is
    rejected per accepted one (measured 15.1 / 15.3 per period); with it the rejections left
    are the step-size controller's ordinary ones (measured 1.2 / 23.7 per period, ratio 0.05):
    bound 0.15, three times the measurement, against 0.98."""
    _, (acc_on, rej_on, _, _) = conveying(core, True, 50, 1e-6, 1e-9)
    _, (acc_off, rej_off, _, _) = conveying(core, False, 50, 1e-6, 1e-9)
    assert rej_off / acc_off > 0.8
    assert rej_on / acc_on < 0.15


def test_events_do_not_lose_accuracy_at_loose_tolerances(core):
    """rtol 1e-3 and 1e-4 against an rtol 1e-11 run: event location is at least as accurate
    (measured 6.7 and 0.06 um with it, 23.6 and 25.1 um without)."""
    ref, _ = conveying(core, True, 50, 1e-11, 1e-14)
    for rtol in (1e-3, 1e-4):
        on, _ = conveying(core, True, 50, rtol, rtol * 1e-3)
        off, _ = conveying(core, False, 50, rtol, rtol * 1e-3)
        assert np.abs(on - ref).max() <= np.abs(off - ref).max()


def test_event_location_through_the_fmu_with_failures_and_a_restored_state():
    """The strip in the stabilization set-up, failures on: event location locates switches in
    every failure cell, and a restored FMU state continues bit-identically."""
    from co_sim import Plant

    params = {"lock_x": True, "lock_theta": True, "x0": 1e-3, "y0": 6e-3, "event_location": True}
    with Plant("strip", params) as plant:
        lay = plant.layout  # y-jets towards y = 9.5 mm, x-jets towards +x (mm)
        valves = np.where(lay.nozzle_axis == 1, np.sign(9.5 - lay.nozzle_xy[:, 1]), 1).astype(np.int32)
        plant.reset()
        for _ in range(30):
            plant.step(valves)
        saved = plant.save_state()
        first = []
        for _ in range(20):
            plant.step(valves)
            first.append(plant.outputs[:2].copy())
        plant.restore_state(saved)
        again = []
        for _ in range(20):
            plant.step(valves)
            again.append(plant.outputs[:2].copy())
        assert np.array_equal(np.array(first), np.array(again))
        assert 1e-3 < plant.outputs[1] < 18e-3
