"""The plant's numerics (dynamics.c, fmu_build/MODEL.md "Integration between communication points").

Tiers: hand-solved cases (a constant force with viscous damping in closed form; a part drifting over
one switch at a known time), accuracy of the default against an independent reference, the
importer's tolerance (which may only tighten the FMU's own accuracy), robustness across every kind of
switch (hypothesis), and the paper-ode45 reading kept as it was.
"""

from __future__ import annotations

import ctypes
import json
import math

import numpy as np
import pytest
from conftest import ROOT, fmu_path, run_libcosim
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from co_sim import Plant

SWITCH_LOCATED, PAPER_ODE45 = 0, 1
SURFACE = json.loads((ROOT / "fmu_build" / "layouts" / "surface.json").read_text())
#: the tolerance study's "conveying" scenario: fed at (7.5, 1.5) mm at -30 mm/s into y-jets north and x-jets
#: towards x = 7.5 mm (benchmarks/tolerance_study.py)
CONVEYING = dict(x0=7.5e-3, y0=1.5e-3, vx0=-0.03, failure_probability=0.0)
FIELD = [int(np.sign(7.5 - n["x"])) if n["axis"] == "x" else 1 for n in SURFACE["nozzles"]]
#: the reference numerics: ode45's method at rtol 1e-12 (steps so small that stepping over a switch costs
#: nothing measurable), independent of the switch location under test
REFERENCE = dict(numerics=PAPER_ODE45, rtol=1e-12, atol=1e-15)


@pytest.fixture(scope="module")
def core(surface_core):
    lib = surface_core.lib
    lib.airjet_test_events.argtypes = [ctypes.c_void_p]
    lib.airjet_test_events.restype = ctypes.c_double
    lib.airjet_test_stats.argtypes = [ctypes.c_void_p] + [ctypes.POINTER(ctypes.c_double)] * 3
    return surface_core


def run(core, params: dict, valves, periods: int, dt: float = 0.01):
    """States every dt (the start included) and the number of located switches."""
    md = core.new(**params)
    try:
        for i, a in enumerate(valves):
            core.set(md, f"valve[{i + 1}]", a)
        out = [core.state(md).copy()]
        for k in range(1, periods + 1):
            assert core.lib.airjet_test_advance(md, k * dt) == 0, (params, k)
            out.append(core.state(md).copy())
        return np.array(out), core.lib.airjet_test_events(md)
    finally:
        core.lib.airjet_test_free(md)


def parameter(core, name: str) -> float:
    return float(next(v.start for v in core.md.modelVariables if v.name == name))


def test_the_default_is_switch_located(core):
    assert int(parameter(core, "numerics")) == SWITCH_LOCATED
    assert parameter(core, "position_tolerance") == 1e-10


@pytest.mark.parametrize("numerics", [SWITCH_LOCATED, PAPER_ODE45])
def test_a_constant_force_with_viscous_damping_in_closed_form(core, numerics):
    """Valves closed, a constant external force F: m dv/dt = F - c v with c = K eta, so
    v(t) = F/c + (v0 - F/c) e^(-t/tau) and x(t) = x0 + (F/c) t + (v0 - F/c) tau (1 - e^(-t/tau)),
    tau = m / c.  Both numerics within 1e-10 m of it over 1 s (no switch: the part stays clear of
    every jet, the valves being closed)."""
    fx, fy, x0, y0, vx0, vy0 = 2e-7, -1e-7, 6e-3, 7e-3, 4e-3, 1e-3
    m, c = parameter(core, "m"), parameter(core, "K") * parameter(core, "eta")
    tau = m / c
    md = core.new(failure_probability=0.0, numerics=numerics, x0=x0, y0=y0, vx0=vx0, vy0=vy0,
                  disturbance_fx=fx, disturbance_fy=fy)
    t = np.arange(1, 101) * 0.01
    got = []
    for tk in t:
        assert core.lib.airjet_test_advance(md, tk) == 0
        got.append(core.state(md)[[0, 1, 3, 4]].copy())
    core.lib.airjet_test_free(md)
    got = np.array(got)
    for k, (p0, v0, f) in enumerate(((x0, vx0, fx), (y0, vy0, fy))):
        decay = np.exp(-t / tau)
        v = f / c + (v0 - f / c) * decay
        p = p0 + f / c * t + (v0 - f / c) * tau * (1 - decay)
        assert np.abs(got[:, k] - p).max() < 1e-10
        assert np.abs(got[:, k + 2] - v).max() < 1e-10
    assert abs(got[-1, 0] - x0) > 3e-3  # the force does move the part


def test_a_part_drifting_over_one_switch_at_a_known_time(core):
    """A square (N = 4, theta = pi/4: faces along the axes, half side R/sqrt 2), locked in y and theta,
    drifts in +x over the x-jet at (5.25, 5.25) mm, the only open valve.  While the nozzle is under
    the part the jet gives no thrust: damped drift in closed form, x(t) = x0 + v0 tau (1 - e^(-t/tau)).
    When the left face passes the nozzle's centre (x = 5.25 mm + R/sqrt 2) the jet switches on, at
    t_s = -tau ln(1 - (x_s - x0) / (v0 tau)).  After it: the C right-hand side integrated by scipy's
    DOP853 at rtol 1e-13 from the exact state at t_s.  switch-located holds both within 1e-9 m and
    locates the switch; paper-ode45 (the switch stepped over) is measured beside it."""
    R = parameter(core, "R")
    m, c = parameter(core, "m"), parameter(core, "K") * parameter(core, "eta")
    tau = m / c
    x0, v0, xs = 5.4e-3, 0.02, 5.25e-3 + R / math.sqrt(2)
    ts = -tau * math.log(1 - (xs - x0) / (v0 * tau))
    start = dict(failure_probability=0.0, N=4, theta0=math.pi / 4, lock_y=1, lock_theta=1, x0=x0, y0=5.25e-3,
                 vx0=v0)
    valves = [0] * len(FIELD)
    valves[31] = 1
    md = core.new(**start)
    before = core.rhs(md, core.state(md).copy())
    s_switch = core.state(md).copy()
    s_switch[0], s_switch[3] = xs, v0 * math.exp(-ts / tau)
    core.lib.airjet_test_free(md)
    md = core.new(**start)
    for i, a in enumerate(valves):
        core.set(md, f"valve[{i + 1}]", a)
    after = core.rhs(md, s_switch + [1e-9, 0, 0, 0, 0, 0])
    assert core.rhs(md, s_switch - [1e-9, 0, 0, 0, 0, 0])[3] == pytest.approx(-c * s_switch[3] / m)
    assert after[3] > 100 * abs(before[3])  # a jump of the thrust at x_s: the switch is there
    core.lib.airjet_test_free(md)
    periods = 20
    t = np.arange(periods + 1) * 0.01
    exact = np.where(t < ts, x0 + v0 * tau * (1 - np.exp(-t / tau)), np.nan)
    md = core.new(**start)
    for i, a in enumerate(valves):
        core.set(md, f"valve[{i + 1}]", a)
    tail = solve_ivp(lambda _, s: core.rhs(md, s), (ts, t[-1]), s_switch, method="DOP853",
                     t_eval=t[t > ts], rtol=1e-13, atol=1e-16)
    core.lib.airjet_test_free(md)
    assert tail.success and 0.0 < ts < t[-1] - 0.05
    exact[t > ts] = tail.y[0]
    located, n_events = run(core, start, valves, periods)
    stepped, _ = run(core, {**start, "numerics": PAPER_ODE45}, valves, periods)
    err_located = np.abs(located[:, 0] - exact).max()
    err_stepped = np.abs(stepped[:, 0] - exact).max()
    print(f"switch at t_s = {ts:.6f} s: error switch-located {err_located:.2e} m ({n_events:g} events), "
          f"paper-ode45 {err_stepped:.2e} m")
    assert n_events >= 1
    assert err_located < 1e-9
    assert exact[-1] - exact[0] > 2e-3  # the jet did push the part on


def test_the_default_is_within_1_um_of_the_reference_over_1_s(core):
    """Conveying, the hardest case of the tolerance study (faces entering and leaving jets all along):
    the default within 1 um of the reference over 1 s (measured 0.074 um), where paper-ode45 is
    hundreds of um off (measured 351 um)."""
    ref, _ = run(core, {**CONVEYING, **REFERENCE}, FIELD, 100)
    ours, n_events = run(core, CONVEYING, FIELD, 100)
    paper, _ = run(core, {**CONVEYING, "numerics": PAPER_ODE45}, FIELD, 100)
    err, err_paper = (np.abs(a[:, :2] - ref[:, :2]).max() for a in (ours, paper))
    print(f"conveying 1 s: switch-located {err * 1e6:.3g} um ({n_events / 100:.1f} events / period), "
          f"paper-ode45 {err_paper * 1e6:.3g} um")
    assert np.abs(ref[-1, :2] - ref[0, :2]).max() > 5e-3  # the part does cross the surface
    assert err < 1e-6
    assert err_paper > 10e-6  # the reading kept is the loose one it was


def test_a_switch_that_flips_and_flips_back_within_a_step_is_not_missed(strip_core):
    """The strip under its static field, 10 s: the part oscillates about y = 9.5 mm and turns around just
    beyond jets' edges, so some switches flip and flip back within one step, where the switches at the
    step's end equal those at its start.  The integrator compares them at the step's middle too: at
    position_tolerance 1e-9 m within 1 um of the reference (measured 0.062 um; 19.8 um when only the
    step's end is compared)."""
    core = strip_core
    lib = core.lib
    lib.airjet_test_events.argtypes, lib.airjet_test_events.restype = [ctypes.c_void_p], ctypes.c_double
    lay = json.loads((ROOT / "fmu_build" / "layouts" / "strip.json").read_text())
    area = lay["area"]
    start = {"lock_x": 1, "lock_theta": 1, "x0": 0.5 * (area["x_min"] + area["x_max"]) * 1e-3, "y0": 6e-3,
             "failure_probability": 0.0}
    valves = [int(np.sign(9.5 - n["y"])) if n["axis"] == "y" else 1 for n in lay["nozzles"]]
    ref, _ = run(core, {**start, **REFERENCE}, valves, 1000)
    ours, _ = run(core, {**start, "position_tolerance": 1e-9}, valves, 1000)
    assert np.ptp(ref[500:, 1]) > 0.2e-3  # still oscillating in the second half
    assert np.abs(ours[:, :2] - ref[:, :2]).max() < 1e-6


def test_a_step_of_0_01_equals_two_of_0_005(core):
    """The trajectory is the FMU's, not the importer's communication grid's: stepping every 5 ms
    instead of 10 ms moves it by far less than the accuracy (1 um)."""
    valves = np.random.default_rng(3).integers(-1, 2, len(FIELD))
    start = dict(x0=6e-3, y0=7e-3, theta0=0.3, vx0=0.02, vy0=-0.01, omega0=1.0, failure_probability=0.0)
    a, _ = run(core, start, valves, 50)
    b, _ = run(core, start, valves, 100, 0.005)
    assert np.abs(a[:, :2] - b[::2, :2]).max() < 1e-7


STRIP_START = {"lock_x": 1, "lock_theta": 1, "x0": 1e-3, "y0": 6e-3}


def strip_run_fmpy(tolerance, periods: int = 1000, numerics: int = SWITCH_LOCATED) -> np.ndarray:
    with Plant("strip", {**STRIP_START, "numerics": numerics}, tolerance=tolerance) as plant:
        lay = plant.layout  # y-jets towards y = 9.5 mm, x-jets towards +x (mm)
        valves = np.where(lay.nozzle_axis == 1, np.sign(9.5 - lay.nozzle_xy[:, 1]), 1).astype(np.int32)
        plant.reset()
        out = []
        for _ in range(periods):
            plant.step(valves)
            out.append(plant.outputs[:2].copy())
        return np.array(out)


def test_the_importers_tolerance_gives_the_same_10_s_trajectory():
    """The strip, its static field, failures as shipped, 10 s through fmpy: none, 1e-2, 1e-3, 1e-4 and
    1e-6 passed to fmi2SetupExperiment give one trajectory (the tolerance only tightens: t x 1 mm
    against position_tolerance 1e-10 m), and libcosim (which passes none) gives it too."""
    runs = {tol: strip_run_fmpy(tol) for tol in (None, 1e-2, 1e-3, 1e-4, 1e-6)}
    assert np.ptp(runs[None][:, 1]) > 1e-3  # the part moves
    for tol, ys in runs.items():
        assert np.abs(ys - runs[None]).max() <= 1e-6, tol
    # paper-ode45 keeps its old meaning: a tighter importer tolerance tightens its rtol, and moves it
    paper = {tol: strip_run_fmpy(tol, 100, PAPER_ODE45) for tol in (None, 1e-6)}
    assert np.abs(paper[1e-6] - paper[None]).max() > 1e-6


def test_libcosim_gives_the_fmpy_trajectory_over_10_s():
    with Plant("strip") as plant:
        lay = plant.layout
    valves = np.where(lay.nozzle_axis == 1, np.sign(9.5 - lay.nozzle_xy[:, 1]), 1).astype(int)
    rows = run_libcosim(fmu_path("strip"), STRIP_START, np.tile(valves, (1000, 1)), ("x", "y"))
    assert np.abs(rows - strip_run_fmpy(None)).max() <= 1e-6


# every kind of switch: parts straddling nozzles, vertices at the openings' edges, faces at the main jet /
# counter-jet turn and at the reach, under failures; a few periods of drawn valves each
@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(nozzle=st.integers(0, len(FIELD) - 1), dx=st.floats(-1.6e-3, 1.6e-3), dy=st.floats(-1.6e-3, 1.6e-3),
       theta=st.floats(-math.pi, math.pi), speed=st.floats(0, 0.05), heading=st.floats(-math.pi, math.pi),
       omega=st.floats(-20, 20), faces=st.sampled_from([3, 4, 5, 8, 21, 64]),
       failure=st.sampled_from([0.0, 0.2, 1.0]), seed=st.integers(0, 2**31 - 1),
       tolerance=st.sampled_from([1e-16, 1e-12, 1e-10, 1e-7, 1e-3]), valves=st.integers(0, 2**32 - 1))
def test_no_failure_across_every_kind_of_switch(core, nozzle, dx, dy, theta, speed, heading, omega, faces,
                                                failure, seed, tolerance, valves):
    nz = SURFACE["nozzles"][nozzle]
    rng = np.random.default_rng(valves)
    md = core.new(x0=nz["x"] * 1e-3 + dx, y0=nz["y"] * 1e-3 + dy, theta0=theta, vx0=speed * math.cos(heading),
                  vy0=speed * math.sin(heading), omega0=omega, N=faces, failure_probability=failure, seed=seed,
                  position_tolerance=tolerance)
    try:
        for k in range(1, 6):
            pattern = rng.integers(-1, 2, len(FIELD))
            if k % 2:  # chattering: the valves flip every period near the part
                pattern[nozzle] = 1 if k % 4 == 1 else -1
            for i, a in enumerate(pattern):
                core.set(md, f"valve[{i + 1}]", a)
            assert core.lib.airjet_test_advance(md, k * 0.01) == 0, k
            assert np.isfinite(core.state(md)).all()
    finally:
        core.lib.airjet_test_free(md)


def test_the_training_run_that_underflowed_now_runs():
    """Issue 39: `airjet train --task stabilization --algo q --trials 300 --seed 2 --param event_location=true`
    stopped with a step-size underflow at t = 8.88 s.  Its sliding along the counter-jet's switch, under
    the default numerics, with the part held at a face's turn and the valves chattering."""
    with Plant("strip", {**STRIP_START, "y0": 9.5e-3, "failure_probability": 0.3, "seed": 2}) as plant:
        plant.reset()
        lay = plant.layout
        rng = np.random.default_rng(2)
        toward = np.where(lay.nozzle_axis == 1, np.sign(9.5 - lay.nozzle_xy[:, 1]), 1).astype(np.int32)
        for k in range(1000):
            plant.step(toward if k % 2 else (-toward if rng.random() < 0.5 else toward))
        assert np.isfinite(plant.outputs[:6]).all()


def test_a_restored_state_continues_bit_identically():
    """The strip, failures on, the default numerics: a restored FMU state continues bit for bit."""
    with Plant("strip", {**STRIP_START}) as plant:
        lay = plant.layout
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


def test_bounded_work_gives_an_error_that_names_time_and_state(core):
    from co_sim import FMIError

    with Plant("surface", {"max_steps": 5, **CONVEYING}) as plant:
        plant.reset()
        with pytest.raises(FMIError, match=r"max_steps = 5.*at t = .*\(x, y, theta\) = "):
            plant.step(np.array(FIELD, dtype=np.int32), 10.0)
