"""What a task is, told once on Task: its figure, tiling choice, controllers, start values and paper training."""

from __future__ import annotations

from dataclasses import replace

import pytest

from airjet_ctrl.errors import InputError
from co_sim import TASKS, get_task, make_controller
from co_sim.core.master import Simulation
from co_sim.core.plant import fmu_layout
from co_sim.studies.readings import CHOICES, READINGS, default_reading
from co_sim.studies.training import TrainConfig


def test_each_task_names_its_figure_and_its_tiling_choice():
    assert [(t.name, t.figure, t.tiling_choice) for t in TASKS.values()] == [
        ("stabilization", 11, "stabilization_dy_mm"), ("conveying", 12, "conveying_step_mm"),
        ("conveying-local", 12, "conveying_step_mm")]
    for t in TASKS.values():
        assert t.tiling_choice in CHOICES


def test_the_tiling_step_is_the_readings_value_of_the_tasks_choice():
    reading = READINGS["weak-damping"].applied(choices={"stabilization_dy_mm": 1.0, "conveying_step_mm": 0.25})
    assert reading.tiling_step(get_task("stabilization")) == 1.0
    assert reading.tiling_step(get_task("conveying")) == 0.25
    assert default_reading().tiling_step(get_task("stabilization")) == CHOICES["stabilization_dy_mm"].default


def test_the_strips_start_position_range_comes_from_its_layout():
    strip = fmu_layout("strip")
    assert get_task("stabilization").start_range("y0", strip) == (strip.area[2], strip.area[3]) == (0.0, 19.0)
    assert get_task("conveying").start_range("vx0", fmu_layout("surface")) == (-500.0, 500.0)
    with pytest.raises(InputError, match="vx0: not a start value of the stabilization task .it takes: y0."):
        get_task("stabilization").start_range("vx0", strip)


def test_the_paper_training_is_the_tasks_and_the_decentralized_task_has_none():
    assert TrainConfig.paper("stabilization").algo == "q" and TrainConfig.paper("stabilization").trials == 300
    c = TrainConfig.paper("conveying")
    assert (c.algo, c.trials, c.lam, c.bias) == ("qlambda", 1000, 0.7, 1.0)
    assert TrainConfig.paper("conveying", "q").lam == 0.0 and TrainConfig.paper("stabilization", "qlambda").lam == 0.7
    with pytest.raises(InputError, match="train: task must be one of 'stabilization', 'conveying'"):
        TrainConfig.paper("conveying-local")


def test_the_reading_shapes_the_stabilizations_start_speeds_only():
    moving = default_reading().applied(choices={"stabilization_vy0_mm_s": 20.0})
    assert moving.task("stabilization").vy0_range == (-20.0, 20.0)
    assert default_reading().task("stabilization").vy0_range == (0.0, 0.0)
    assert moving.task("conveying") == get_task("conveying")


def test_a_controller_that_does_not_apply_to_the_task_is_refused():
    local = get_task("conveying-local")
    assert local.decentralized and set(local.learners) == {"q", "hysteretic", "soan"}
    without_fields = replace(get_task("conveying"), classical=())
    with Simulation(without_fields) as sim:
        with pytest.raises(InputError, match="controller 'pvf' does not apply to the conveying task"):
            make_controller("pvf", sim)


def test_the_outcome_of_an_episode_is_told_by_its_task():
    class Ep:
        terminated, truncated, crossing_x, success = True, False, None, False

    assert get_task("stabilization").outcome(Ep) == "left the strip"
    assert get_task("conveying").outcome(Ep) == "left by another border"
    Ep.crossing_x, Ep.success = 7.0, True
    assert get_task("conveying").outcome(Ep) == "crossed the north border at x = 7.00 mm (success)"
