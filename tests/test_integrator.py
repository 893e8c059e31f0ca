"""The FMU's Dormand-Prince 5(4) against scipy's solve_ivp on the same C right-hand side."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT
from scipy.integrate import solve_ivp

from co_sim import Plant

# The object starts between open nozzles that push it around: thrust switches on and off
# as faces cross nozzle edges during the run.
START = {"x0": 6.0e-3, "y0": 7.0e-3, "theta0": 0.3, "vx0": 0.02, "vy0": -0.01, "omega0": 1.0}


def valves_for(n: int) -> np.ndarray:
    return np.random.default_rng(3).integers(-1, 2, n).astype(np.int32)


def core_run(core, t_end: float, dt: float, **params) -> np.ndarray:
    md = core.new(failure_probability=0.0, **START, **params)
    try:
        for i, a in enumerate(valves_for(core.lib.airjet_test_n_nozzles())):
            core.set(md, f"valve[{i + 1}]", a)
        out = [core.state(md).copy()]
        for k in range(1, round(t_end / dt) + 1):
            assert core.lib.airjet_test_advance(md, k * dt) == 0
            out.append(core.state(md).copy())
        return np.array(out)
    finally:
        core.lib.airjet_test_free(md)


def test_dopri_matches_solve_ivp_on_the_c_rhs(surface_core):
    core = surface_core
    md = core.new(failure_probability=0.0, **START)
    for i, a in enumerate(valves_for(core.lib.airjet_test_n_nozzles())):
        core.set(md, f"valve[{i + 1}]", a)
    t_eval = np.arange(0, 0.3 + 1e-12, 0.01)
    ref = solve_ivp(lambda t, s: core.rhs(md, s), (0, 0.3), core.state(md).copy(), method="DOP853",
                    t_eval=t_eval, rtol=1e-12, atol=1e-15)
    core.lib.airjet_test_free(md)
    assert ref.success
    ours = core_run(core, 0.3, 0.01, rtol=1e-10, atol=1e-13)
    err = np.abs(ours[:, :2] - ref.y[:2].T).max()
    moved = np.abs(ref.y[:2, -1] - ref.y[:2, 0]).max()
    print(f"max |position difference| vs solve_ivp: {err:.3e} m over a {moved * 1e3:.2f} mm move")
    assert moved > 1e-3  # the scenario does move the object
    assert err < 1e-9


def test_default_tolerance_error_against_a_tight_run(surface_core):
    """rtol 1e-3 / atol 1e-6 (MATLAB ode45's defaults) against rtol 1e-11: the error the default costs.

    Scenario: the part fed at (7.5, 1.5) mm at -30 mm/s into a conveying field (y-jets north,
    x-jets towards x = 7.5 mm), 0.5 s: it crosses many nozzle edges.  MODEL.md lists the
    measured errors and costs of other tolerances.
    """
    core = surface_core
    lay = json.loads((ROOT / "fmu_build" / "layouts" / "surface.json").read_text())
    field = [int(np.sign(7.5 - n["x"])) if n["axis"] == "x" else 1 for n in lay["nozzles"]]

    def run(**tol):
        md = core.new(failure_probability=0.0, x0=7.5e-3, y0=1.5e-3, vx0=-0.03, **tol)
        for i, a in enumerate(field):
            core.set(md, f"valve[{i + 1}]", a)
        out = []
        for k in range(1, 51):
            assert core.lib.airjet_test_advance(md, k * 0.01) == 0
            out.append(core.state(md)[:2].copy())
        core.lib.airjet_test_free(md)
        return np.array(out)

    tight, default = run(rtol=1e-11, atol=1e-14), run()
    err = np.abs(default - tight).max()
    print(f"default tolerance: max position error over 0.5 s = {err * 1e6:.2f} um")
    assert np.abs(tight[-1] - tight[0]).max() > 5e-3  # the part does cross the surface
    assert err < 50e-6  # half the 0.1 mm band of the stabilization task


def test_step_of_0_01_equals_two_steps_of_0_005_within_tolerance():
    with Plant("surface", {"failure_probability": 0.0, **START, "rtol": 1e-10, "atol": 1e-13}) as a, \
         Plant("surface", {"failure_probability": 0.0, **START, "rtol": 1e-10, "atol": 1e-13}) as b:
        a.reset()
        b.reset()
        v = valves_for(a.layout.n_nozzles)
        for _ in range(50):
            a.step(v)
            b.step(v, 0.005)
            b.step(v, 0.005)
        assert a.time == pytest.approx(b.time, abs=1e-12)
        assert np.abs(a.outputs[:2] - b.outputs[:2]).max() < 1e-9


def test_bounded_work_gives_an_error_not_a_hang():
    from co_sim import FMIError

    with Plant("surface", {"max_steps": 5, **START}) as plant:
        plant.reset()
        with pytest.raises(FMIError, match="max_steps = 5"):
            plant.step(valves_for(plant.layout.n_nozzles), 10.0)
