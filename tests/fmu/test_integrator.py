"""The FMU's Dormand-Prince 5(4) against scipy's solve_ivp on the same C right-hand side."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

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


def test_both_numerics_match_solve_ivp_on_the_c_rhs(surface_core):
    core = surface_core
    md = core.new(failure_probability=0.0, **START)
    for i, a in enumerate(valves_for(core.lib.airjet_test_n_nozzles())):
        core.set(md, f"valve[{i + 1}]", a)
    t_eval = np.arange(0, 0.3 + 1e-12, 0.01)
    ref = solve_ivp(lambda t, s: core.rhs(md, s), (0, 0.3), core.state(md).copy(), method="DOP853",
                    t_eval=t_eval, rtol=1e-12, atol=1e-15)
    core.lib.airjet_test_free(md)
    assert ref.success
    moved = np.abs(ref.y[:2, -1] - ref.y[:2, 0]).max()
    assert moved > 1e-3  # the scenario does move the object
    for params, bound in (({"numerics": 1, "rtol": 1e-10, "atol": 1e-13}, 1e-9), ({}, 1e-7)):
        ours = core_run(core, 0.3, 0.01, **params)
        err = np.abs(ours[:, :2] - ref.y[:2].T).max()
        print(f"{params or 'default'}: max |position difference| vs solve_ivp: {err:.3e} m over {moved * 1e3:.2f} mm")
        assert err < bound
