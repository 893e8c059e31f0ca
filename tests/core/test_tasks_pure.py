"""The tasks' rewards, ends, crossings, successes and starts on hand-made states (no FMU: a layout is its area)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from co_sim.core.tasks import TASKS, Conveying, ConveyingLocal, Perturbation, Stabilization, Task, get_task


@dataclass(frozen=True)
class Area:
    """All a task reads of a layout: (x_min, x_max, y_min, y_max), mm."""

    area: tuple[float, float, float, float]


STRIP = Area((1.0, 4.0, 0.0, 19.0))
SURFACE = Area((0.0, 15.0, 0.0, 15.0))


def s(x, y):
    return np.array([x, y, 0.0, 0.0, 0.0, 0.0])


# --- the area ---------------------------------------------------------------------------

def test_terminated_outside_the_closed_area():
    task = Stabilization()
    for inside in (s(1.0, 0.0), s(4.0, 19.0), s(2.5, 9.5), s(1.0, 19.0), s(4.0, 0.0)):
        assert not task.terminated(inside, STRIP)  # the borders belong to the area
    for outside in (s(0.99, 9.5), s(4.01, 9.5), s(2.5, -0.01), s(2.5, 19.01)):
        assert task.terminated(outside, STRIP)
    assert Task("t", "strip").bounds(STRIP) == (1.0, 4.0, 0.0, 19.0)


# --- stabilization, eq. (12) ---------------------------------------------------------------

def test_stabilization_reward_eq12_edges():
    task = Stabilization()  # y_g 9.5, rho 0.5: the band is [9.0, 10.0], closed
    assert task.reward(s(2, 9.0), s(2, 10.0), STRIP) == 1.0
    assert task.reward(s(2, 10.0), s(2, 9.0), STRIP) == 1.0
    assert task.reward(s(2, 9.5), s(2, 9.5), STRIP) == 1.0
    assert task.reward(s(2, 8.99), s(2, 9.5), STRIP) == 0.0   # y_k below the band
    assert task.reward(s(2, 10.01), s(2, 9.5), STRIP) == 0.0  # y_k above
    assert task.reward(s(2, 9.5), s(2, 8.99), STRIP) == 0.0   # y_{k-1} below
    assert task.reward(s(2, 9.5), s(2, 10.01), STRIP) == 0.0  # y_{k-1} above
    assert task.reward(s(2, 19.0), s(2, 18.9), STRIP) == 0.0  # on the border: still on the strip
    assert task.reward(s(2, 19.01), s(2, 18.9), STRIP) == -1.0
    assert task.reward(s(2, -0.01), s(2, 0.1), STRIP) == -1.0
    assert task.reward(s(0.5, 9.5), s(2, 9.5), STRIP) == -1.0  # off the strip along x, y in the band


def test_stabilization_reward_uses_the_tasks_target_and_margin():
    task = Stabilization(y_g=5.0, rho=1.0)  # band [4, 6]
    assert task.reward(s(2, 4.0), s(2, 6.0), STRIP) == 1.0
    assert task.reward(s(2, 9.5), s(2, 9.5), STRIP) == 0.0
    assert task.reward(s(2, 3.99), s(2, 5.0), STRIP) == 0.0


def test_stabilization_has_no_success():
    assert Stabilization().success(s(2, 9.5), s(2, 9.5), STRIP) is None


def test_stabilization_start():
    task = Stabilization()
    # x in the middle of the strip: (1 + 4) / 2 = 2.5 mm; y0 and vy0 as given, in SI
    assert task.start(STRIP, np.random.default_rng(0), y0=6.0) == {"x0": 0.0025, "y0": 0.006, "vy0": 0.0}
    assert task.start(STRIP, np.random.default_rng(0), y0=6.0, vy0=20.0)["vy0"] == 0.02
    # drawn: uniform in [3, 15] mm from the episode's generator
    drawn = task.start(STRIP, np.random.default_rng(7))["y0"]
    assert drawn == np.random.default_rng(7).uniform(3.0, 15.0) * 1e-3
    assert Stabilization(y0_range=(4.0, 4.0)).start(STRIP, np.random.default_rng(1))["y0"] == 0.004
    with pytest.raises(ValueError, match=r"task stabilization: unknown start value\(s\) vx0, z"):
        task.start(STRIP, np.random.default_rng(0), vx0=3, z=1)


def test_perturbations_alternate_north_and_south():
    task = Stabilization()
    # a kick of 20 mm/s over 2 periods of 0.01 s to 1 kg: 1 * 0.02 / 0.02 = 1 N for 0.02 s
    assert task.perturbations([0, 5, 10], mass=1.0, period=0.01) == [Perturbation(0, (0.0, 1.0), 0.02),
                                                                      Perturbation(5, (0.0, -1.0), 0.02),
                                                                      Perturbation(10, (0.0, 1.0), 0.02)]
    # 500 mm/s over 2 periods of 0.25 s to 2 kg: 2 * 0.5 / 0.5 = 2 N for 0.5 s; over 1 period: 4 N for 0.25 s
    assert task.perturbations([1.0], mass=2.0, period=0.25, kick=500.0) == [Perturbation(1.0, (0.0, 2.0), 0.5)]
    assert task.perturbations([1.0], mass=2.0, period=0.25, kick=500.0, periods=1) == [
        Perturbation(1.0, (0.0, 4.0), 0.25)]
    assert task.perturbations([], mass=1.0, period=0.01) == []


def test_perturbation_active_over_its_duration():
    p = Perturbation(2.0, (0.0, 1.0), 0.02)
    assert p.active(2.0) and p.active(2.01) and p.active(2.0 - 5e-10)  # the start, within a rounding
    assert not p.active(1.99) and not p.active(2.02)                   # the end is open
    assert Perturbation(1.0, (0.0, 1.0)).duration == 0.02               # two periods by default
    assert Perturbation(1.0, (0.0, 1.0)).active(1.015) and not Perturbation(1.0, (0.0, 1.0)).active(1.025)


# --- conveying, eq. (13) ---------------------------------------------------------------

def test_conveying_target_is_the_middle_of_the_north_border():
    assert Conveying().x_target(SURFACE) == 7.5
    assert Conveying().x_target(Area((1.0, 15.0, 0.0, 15.0))) == 8.0


def test_conveying_reward_eq13():
    task = Conveying()
    assert task.reward(s(7.5, 15.0), s(7.5, 14.9), SURFACE) == 10.0               # on the border, at the target
    assert task.reward(s(8.5, 15.2), s(8.4, 14.8), SURFACE) == 10.0 * math.exp(-0.5)  # 1 mm off: 10 e^(-1/2)
    assert task.reward(s(5.5, 16.0), s(5.5, 14.8), SURFACE) == 10.0 * math.exp(-2.0)  # 2 mm off
    assert task.reward(s(-1.0, 15.5), s(0.1, 14.9), SURFACE) == 10.0 * math.exp(-36.125)  # north first
    assert task.reward(s(8.0, 15.0), s(8.0, 14.9), Area((1.0, 15.0, 0.0, 15.0))) == 10.0  # target 8
    for other in (s(-0.01, 7.0), s(15.01, 7.0), s(7.0, -0.01)):
        assert task.reward(other, s(7.0, 7.0), SURFACE) == -3.0
    for inside in (s(0.0, 7.0), s(15.0, 7.0), s(7.0, 0.0), s(7.0, 14.99)):
        assert task.reward(inside, s(7.0, 7.0), SURFACE) == 0.0


def test_crossing_point_interpolates_on_the_segment():
    task = Conveying()
    # from (6, 14) to (9, 18): the border y = 15 is a quarter of the way: x = 6 + 3 / 4 = 6.75
    assert task.crossing_point(s(9.0, 18.0), s(6.0, 14.0), SURFACE) == 6.75
    # from (9, 14.5) to (11, 15.5): half way, x = 10
    assert task.crossing_point(s(11.0, 15.5), s(9.0, 14.5), SURFACE) == 10.0
    # ending on the border: the end point
    assert task.crossing_point(s(10.0, 15.0), s(6.0, 14.0), SURFACE) == 10.0
    assert task.crossing_point(s(7.0, 14.99), s(7.0, 14.0), SURFACE) is None  # not there yet
    assert task.crossing_point(s(7.0, 15.5), s(7.0, 15.0), SURFACE) is None   # already beyond before
    assert isinstance(task.crossing_point(s(9.0, 18.0), s(6.0, 14.0), SURFACE), float)


def test_conveying_success_within_the_window():
    task = Conveying()  # target 7.5 +/- 2.5, closed

    def cross(x):
        return task.success(s(x, 15.5), s(x, 14.5), SURFACE)

    assert cross(10.0) and cross(5.0) and cross(7.5)
    assert not cross(10.25) and not cross(4.75)
    assert task.success(s(7.5, 14.0), s(7.5, 13.0), SURFACE) is False  # no crossing: False, not None
    assert Conveying(window=1.0).success(s(9.0, 15.5), s(9.0, 14.5), SURFACE) is False  # 1.5 > 1
    assert Conveying(window=1.0).success(s(8.5, 15.5), s(8.5, 14.5), SURFACE) is True   # 1.0 <= 1


def test_conveying_start():
    task = Conveying()
    assert task.start(SURFACE, np.random.default_rng(0), vx0=-30.0) == {"x0": 0.0075, "y0": 0.0015, "vx0": -0.03,
                                                                      "vy0": 0.0}
    got = task.start(SURFACE, np.random.default_rng(0), vx0=-30.0, x0=2.5, y0=6.0, vy0=20.0)
    assert got == {"x0": 0.0025, "y0": 0.006, "vx0": -0.03, "vy0": 0.02}
    assert task.start(SURFACE, np.random.default_rng(3))["vx0"] == np.random.default_rng(3).uniform(-50.0, -10.0) * 1e-3
    with pytest.raises(ValueError, match=r"task conveying: unknown start value\(s\) theta0"):
        task.start(SURFACE, np.random.default_rng(0), theta0=1.0)
    # the local task starts at the centre at -1 mm/s
    assert ConveyingLocal().start(SURFACE, np.random.default_rng(0)) == {"x0": 0.0075, "y0": 0.0075, "vx0": -0.001,
                                                                        "vy0": 0.0}


def test_task_registry():
    assert list(TASKS) == ["stabilization", "conveying", "conveying-local"]
    assert get_task("conveying-local") is TASKS["conveying-local"]
    assert (get_task("stabilization").fmu, get_task("conveying").fmu) == ("strip", "surface")
    assert get_task("stabilization").fixed == {"lock_x": True, "lock_theta": True}
    assert get_task("conveying").max_duration == 10.0
    with pytest.raises(ValueError, match="unknown task 'nope': expected one of stabilization, conveying, "
                                         "conveying-local"):
        get_task("nope")
