"""Actuator failures (counter-based draws) and FMU states (save, restore, serialize)."""

from __future__ import annotations

import numpy as np

from co_sim import Plant

START = {"x0": 6.0e-3, "y0": 7.0e-3, "theta0": 0.3, "vx0": 0.02, "vy0": -0.01}


def schedule(n_nozzles: int, n_steps: int, seed: int = 11) -> np.ndarray:
    return np.random.default_rng(seed).integers(-1, 2, (n_steps, n_nozzles)).astype(np.int32)


def run(plant: Plant, valves: np.ndarray) -> np.ndarray:
    rows = []
    for v in valves:
        plant.step(v)
        rows.append(plant.outputs.copy())
    return np.array(rows)


def test_failure_fraction_is_the_probability_within_3_sigma(surface_core):
    core = surface_core
    md = core.new(failure_probability=0.05, seed=42)
    n = 0
    failed = 0
    for cell in range(200):
        for i in range(0, 96, 3):
            for face in range(21):
                failed += core.lib.airjet_failed(md, cell, i, face)
                n += 1
    core.lib.airjet_test_free(md)
    sigma = np.sqrt(0.05 * 0.95 / n)
    assert abs(failed / n - 0.05) < 3 * sigma, (failed, n)


def test_failures_thin_the_thrust_by_the_probability_on_average():
    """Object locked in place, one nozzle at it: the mean thrust over many cells is (1 - p) of the full one."""
    locked = {"lock_x": True, "lock_y": True, "lock_theta": True, "x0": 6.75e-3 + 2e-3, "y0": 6.75e-3}
    with Plant("surface", {**locked, "failure_probability": 0.0}) as full, \
         Plant("surface", {**locked, "failure_probability": 0.5, "seed": 3}) as half:
        full.reset()
        half.reset()
        v = np.zeros(96, dtype=np.int32)
        (i,) = np.flatnonzero(np.all(np.isclose(full.layout.nozzle_xy, (6.75, 6.75)), axis=1))
        v[i] = 1
        full.step(v)
        f_full = full.outputs[6]
        f = []
        for _ in range(400):
            half.step(v)
            f.append(half.outputs[6])
    f = np.array(f) / f_full
    assert f.min() >= 0 and f.max() <= 1 + 1e-12
    assert len(np.unique(np.round(f, 12))) > 3  # the pattern changes from cell to cell
    assert abs(f.mean() - 0.5) < 0.05


def test_same_seed_bit_identical_two_seeds_differ():
    v = schedule(96, 150)
    with Plant("surface", {**START, "seed": 7}) as a, Plant("surface", {**START, "seed": 7}) as b, \
         Plant("surface", {**START, "seed": 8}) as c:
        for p in (a, b, c):
            p.reset()
        ra, rb, rc = run(a, v), run(b, v), run(c, v)
    assert np.array_equal(ra, rb)
    assert not np.array_equal(ra, rc)
    assert np.abs(ra[:, :2] - rc[:, :2]).max() > 1e-6


def test_steps_of_0_01_and_2x0_005_see_the_same_failures():
    """With the object locked, the thrust at each 0.01 s instant is a function of the failure cell only."""
    params = {"lock_x": True, "lock_y": True, "lock_theta": True, "x0": 7.2e-3, "y0": 7.9e-3,
              "failure_probability": 0.3, "seed": 5}
    v = np.ones(96, dtype=np.int32)
    with Plant("surface", params) as a, Plant("surface", params) as b:
        a.reset()
        b.reset()
        fa, fb, mid = [], [], []
        for _ in range(100):
            a.step(v)
            b.step(v, 0.005)
            mid.append(b.outputs[6:].copy())
            b.step(v, 0.005)
            fa.append(a.outputs[6:].copy())
            fb.append(b.outputs[6:].copy())
    fa, fb, mid = map(np.array, (fa, fb, mid))
    assert np.array_equal(fa, fb)
    assert len(np.unique(fa[:, 0])) > 10  # failures do change between cells
    # the half-way instant is in the same cell as the step's start
    assert np.array_equal(mid[1:], fa[:-1])


def test_save_run_restore_run_is_bit_identical():
    v = schedule(96, 100)
    with Plant("surface", START) as p:
        p.reset()
        run(p, v[:20])
        snap = p.save_state()
        first = run(p, v)
        p.restore_state(snap)
        second = run(p, v)
    assert np.array_equal(first, second)
    assert np.abs(first[-1, :2] - first[0, :2]).max() > 1e-4  # it moved


def test_serialized_state_restores_in_another_instance():
    v = schedule(96, 100)
    with Plant("surface", START) as p, Plant("surface", START) as q:
        p.reset()
        run(p, v[:30])
        data, t_saved = p.serialize_state(p.save_state()), p.time
        first = run(p, v)
        q.reset(x0=1e-3)  # somewhere else entirely
        q.restore_state(q.deserialize_state(data))
        assert q.time == t_saved
        second = run(q, v)
    assert np.array_equal(first, second)


def test_reset_restarts_the_same_run():
    v = schedule(38, 100)
    with Plant("strip", {"lock_x": True, "lock_theta": True}) as p:
        p.reset(y0=5e-3)
        first = run(p, v)
        p.reset(y0=5e-3)
        second = run(p, v)
    assert np.array_equal(first, second)
