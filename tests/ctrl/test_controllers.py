"""The control toolbox on its own: vector fields, LQR design, thrust map, allocation, independence from FMI."""

from __future__ import annotations

import ast
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from airjet_ctrl import (
    AXIS_X,
    AXIS_Y,
    AxisLaw,
    DynamicVectorField,
    Layout,
    StaticVectorField,
    ThrustMap,
    conveying_field,
    design_axis_gain,
    stabilization_field,
)

LAYOUTS = ROOT / "fmu_build" / "layouts"


def test_toolbox_imports_neither_fmpy_nor_co_sim():
    for path in (ROOT / "airjet_ctrl").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            for name in names:
                assert not name.startswith(("fmpy", "co_sim")), (path.name, name)
    out = subprocess.run([sys.executable, "-c",
                          "import sys, airjet_ctrl; print('fmpy' in sys.modules, 'co_sim' in sys.modules)"],
                         capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_stabilization_field_points_at_the_target():
    lay = Layout.from_json(LAYOUTS / "strip.json")
    v = stabilization_field(lay, 9.5)
    y = lay.nozzle_xy[:, 1]
    along = lay.nozzle_axis == AXIS_Y
    assert np.all(v[~along] == 0)
    assert np.all(v[along & (y < 9.5)] == 1) and np.all(v[along & (y > 9.5)] == -1)
    assert np.count_nonzero(v) == 20


def test_conveying_field():
    lay = Layout.from_json(LAYOUTS / "surface.json")
    v = conveying_field(lay)
    x = lay.nozzle_xy[:, 0]
    assert np.all(v[lay.nozzle_axis == AXIS_Y] == 1)
    assert np.all(v[(lay.nozzle_axis == AXIS_X) & (x < 7.5)] == 1)
    assert np.all(v[(lay.nozzle_axis == AXIS_X) & (x > 7.5)] == -1)


def test_static_field_rejects_bad_commands():
    with pytest.raises(ValueError, match=r"valves: expected a 1-D array of commands in \{-1, 0, 1\}"):
        StaticVectorField([0, 2, 1])
    f = StaticVectorField([1, 0, -1])
    assert f.act(np.zeros(6)).tolist() == [1, 0, -1]


def test_lqr_gain_matches_the_riccati_solution_worked_by_hand():
    """The gain is the dlqr solution of the ZOH-discretized axis; check it against scipy's DARE."""
    from scipy.linalg import expm, solve_discrete_are

    m, c, T = 6.6e-6, 4.98e-8, 0.01
    K, poles = design_axis_gain(m, c, T, 1e-4, 2e-2, 5e-6)
    A = np.array([[0, 1], [0, -c / m]])
    B = np.array([[0], [1 / m]])
    M = expm(np.block([[A, B], [np.zeros((1, 3))]]) * T)
    Ad, Bd = M[:2, :2], M[:2, 2:]
    Q, R = np.diag([1e8, 2500.0]), np.array([[4e10]])
    P = solve_discrete_are(Ad, Bd, Q, R)
    K_ref = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad).ravel()
    assert K == pytest.approx(K_ref, rel=1e-8)
    assert np.abs(np.linalg.eigvals(Ad - Bd @ K[None])) == pytest.approx(np.abs(poles), rel=1e-8)
    assert np.all(np.abs(poles) < 0.6)  # settles within a few tens of periods


def _toy_map():
    along = np.linspace(-2, 2, 5)
    lateral = np.linspace(-1, 1, 3)
    force = np.zeros((2, 5, 3, 2))
    force[0, 3:, :, 0] = 1e-6   # valve +1 pushes an object ahead (along > 0) forward
    force[1, :2, :, 0] = -1e-6  # valve -1 pushes an object behind backward
    return ThrustMap(along, lateral, force)


def test_thrust_map_lookup_interpolates_and_is_zero_outside():
    tm = _toy_map()
    f = tm.lookup(np.array([1.0, 1.5, 0.5, 5.0, 0.0]), np.array([0.0, 0.0, 0.0, 0.0, 3.0]))
    assert f[0, :, 0].tolist() == pytest.approx([1e-6, 1e-6, 0.5e-6, 0.0, 0.0])
    assert np.all(f[1, :, 0] == 0)


def test_thrust_map_save_load_round_trip(tmp_path):
    tm = _toy_map()
    tm.save(tmp_path / "map.npz")
    back = ThrustMap.load(tmp_path / "map.npz")
    assert np.array_equal(back.force, tm.force) and np.array_equal(back.along, tm.along)


def test_allocation_picks_the_jets_that_push_the_right_way():
    """Three x-nozzles in a row; the object east of all of them: +1 pushes it east."""
    lay = Layout("row", (0, 10, 0, 2), np.array([[1.0, 1.0], [3.0, 1.0], [8.0, 1.0]]), np.array([0, 0, 0]),
                 np.zeros((0, 2)), -np.ones((3, 5), dtype=int))
    ctl = DynamicVectorField(lay, _toy_map(), None, None, c=0.0)
    obs = np.array([4.0, 1.0, 0, 0, 0, 0])
    # ask for +1.2 uN east: nozzle 2 (object 1 mm ahead) gives 1 uN; nozzle 3 (object 4 mm behind) cannot
    ctl.desired_force = lambda o: np.array([1.2e-6, 0.0])
    assert ctl.act(obs).tolist() == [0, 1, 0]
    # ask for west: nozzle 3 blowing west has the object 4 mm ahead, outside the toy map: nothing helps
    ctl.desired_force = lambda o: np.array([-1e-6, 0.0])
    assert ctl.act(obs).tolist() == [0, 0, 0]
    # with the object at 9.5 mm, nozzle 3 (1.5 mm behind it) can push east
    ctl.desired_force = lambda o: np.array([2e-6, 0.0])
    assert ctl.act(np.array([9.5, 1.0, 0, 0, 0, 0])).tolist() == [0, 0, 1]


def test_axis_law():
    law = AxisLaw(k_p=2.0, k_v=0.5, p_ref=1.0, v_ref=0.1)
    assert law.force(3.0, 0.5) == pytest.approx(-2.0 * 2.0 - 0.5 * 0.4)
