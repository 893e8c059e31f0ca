"""``co_sim.core.metrics`` on synthetic episodes whose metrics are worked out by hand (no FMU)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from co_sim.core.master import Episode
from co_sim.core.metrics import _settle_time, conveying_metrics, stabilization_metrics


def episode(t, y, *, x=None, terminated=False, truncated=False, success=None, crossing_x=None) -> Episode:
    t = np.asarray(t, dtype=float)
    state = np.zeros((len(t), 6))
    state[:, 0] = 1.0 if x is None else x
    state[:, 1] = y
    return Episode(t, state, np.zeros((len(t) - 1, 1), np.int8), np.zeros(len(t) - 1), terminated, truncated,
                   success, crossing_x)


# --- the settling time of one window ---------------------------------------------------

T = np.arange(5) * 0.5  # 0, 0.5, 1, 1.5, 2


def test_settle_time_is_the_first_instant_after_the_last_excursion():
    # |y - 9.5| = 3.5, 0.5, 0.05, 0.05, 0: outside the band 0.1 at samples 0 and 1, so settled from t[2] = 1.0
    assert _settle_time(T, np.array([6.0, 9.0, 9.55, 9.45, 9.5]), 9.5, 0.1, 0.0, 9.0) == 1.0


def test_settle_time_counts_from_the_window_start_and_keeps_the_band_edge_inside():
    # window [1, 9): samples t = 1, 1.5, 2 with |y - 9.5| = 0.75, 0.5, 0.5: the band 0.5 holds its edge,
    # so only t = 1 is outside and the part is settled from 1.5, i.e. 0.5 s after the window's start
    y = np.array([0.0, 0.0, 10.25, 10.0, 9.0])
    assert _settle_time(T, y, 9.5, 0.5, 1.0, 9.0) == 0.5


def test_settle_time_never_inside_from_the_start_is_zero_and_outside_at_the_end_is_inf():
    assert _settle_time(T, np.full(5, 9.5), 9.5, 0.1, 0.0, 9.0) == 0.0
    # outside at the window's last sample: not settled
    assert _settle_time(T, np.array([9.5, 9.5, 9.5, 9.5, 12.0]), 9.5, 0.1, 0.0, 9.0) == math.inf
    # an empty window (from 5 s in a 2 s run): inf
    assert _settle_time(T, np.full(5, 9.5), 9.5, 0.1, 5.0, 9.0) == math.inf


def test_settle_time_window_is_closed_at_its_start_and_open_at_its_end():
    # window [0.5, 1.5): samples t = 0.5 and 1.0 only; y(1.5) = 12 is outside but belongs to the next window
    y = np.array([12.0, 9.5, 9.5, 12.0, 12.0])
    assert _settle_time(T, y, 9.5, 0.1, 0.5, 1.5) == 0.0
    # window [0, 1.5): the sample at t = 0 (outside) is in it: settled from t = 0.5
    assert _settle_time(T, y, 9.5, 0.1, 0.0, 1.5) == 0.5


# --- stabilization_metrics -------------------------------------------------------------

#        t:  0    0.5  1.0  1.5  2.0   2.5    3.0  3.5   4.0
Y = [6.0, 9.0, 9.5, 9.5, 10.5, 9.875, 9.5, 9.25, 9.75]


def test_stabilization_metrics_by_hand():
    ep = episode(np.arange(9) * 0.5, Y)
    m = stabilization_metrics(ep, y_g=9.5, band=0.25, perturbation_times=[0, 2.0], window=1.0, rho=0.5)
    # window [0, 2): |y - 9.5| = 3.5, 0.5, 0, 0.  band 0.25: outside at t = 0, 0.5 -> settled at 1.0;
    # rho 0.5 (edge inside): outside at t = 0 only -> 0.5
    assert m["settling_time"] == 1.0 and m["settling_time_rho"] == 0.5
    # window [2, end]: |y - 9.5| = 1.0, 0.375, 0, 0.25, 0.25.  band: outside at 2.0, 2.5 -> 3.0 - 2.0 = 1.0;
    # rho: outside at 2.0 only -> 2.5 - 2.0 = 0.5
    assert m["recovery_times"] == [1.0] and m["recovery_times_rho"] == [0.5]
    # last 1 s (t >= 3): 9.5, 9.25, 9.75 -> peak to peak 0.5, mean 9.5 -> steady error 0
    assert m["oscillation_range"] == 0.5 and m["steady_error"] == 0.0
    assert m["final_y"] == 9.75 and m["duration"] == 4.0
    assert m["left_area"] is False and m["other_equilibrium"] is False


def test_stabilization_metrics_perturbations_sorted_zero_dropped_and_beyond_the_end():
    ep = episode(np.arange(9) * 0.5, Y)
    # pushes given out of order; the one at 0 opens the settling window, not a recovery;
    # the one at 3.0 splits [2, end] into [2, 3) and [3, end]; the one at 10 s opens an empty window
    m = stabilization_metrics(ep, 9.5, 0.25, [10.0, 3.0, 0.0, 2.0], rho=0.5)
    # [2, 3): |dev| 1.0, 0.375 -> still outside at the window's last sample: inf;
    # [3, 10): 9.5, 9.25, 9.75 all within 0.25 -> 0; [10, end]: no sample -> inf
    assert m["recovery_times"] == [math.inf, 0.0, math.inf]
    # with rho: [2, 3): outside at 2.0 only -> 0.5
    assert m["recovery_times_rho"] == [0.5, 0.0, math.inf]


def test_stabilization_metrics_push_within_the_first_second():
    # a push at 0.5 s (any time after the start opens a recovery window): [0, 0.5) holds t = 0 only,
    # 6.0 is outside -> still outside at the window's end: inf; [0.5, end]: outside at 0.5 (9.0, 0.5 off),
    # inside from t = 1.0 up to 4.0 but for 2.0 (10.5) and 2.5 (9.875): settled from 3.0 -> 2.5 s after the push
    m = stabilization_metrics(episode(np.arange(9) * 0.5, Y), 9.5, 0.25, [0.5], rho=0.5)
    assert m["settling_time"] == math.inf and m["recovery_times"] == [2.5]
    # within rho: outside at 2.0 only -> settled from 2.5, 2.0 s after the push
    assert m["recovery_times_rho"] == [2.0]


def test_stabilization_metrics_last_sample_outside_is_not_recovered():
    # the part leaves the band at the very last sample: not recovered (the last window holds the last sample)
    y = [*Y[:-1], 10.0]  # |10 - 9.5| = 0.5 > 0.25
    m = stabilization_metrics(episode(np.arange(9) * 0.5, y), 9.5, 0.25, [0, 2.0], rho=0.5)
    assert m["recovery_times"] == [math.inf]
    assert m["recovery_times_rho"] == [0.5]  # 0.5 is within rho


def test_stabilization_metrics_window_and_other_equilibrium():
    t = np.arange(5) * 0.5  # 0 .. 2 s
    # over the last 0.5 s (t >= 1.5) the part sits at 9.0: range 0, error 0.5 > max(0 / 2, 0.1): another equilibrium
    m = stabilization_metrics(episode(t, [9.5, 9.5, 9.5, 9.0, 9.0]), 9.5, 0.1, [], window=0.5)
    assert m["oscillation_range"] == 0.0 and m["steady_error"] == 0.5 and m["other_equilibrium"] is True
    assert m["recovery_times"] == [] and m["settling_time"] == math.inf  # still outside at the end
    # a 1 s window holds t = 1.0 too: 9.5, 9.5, 9.0 -> range 0.5, error |28 / 3 - 9.5| = 1/6;
    # 1/6 > band 0.1 but < half the range 0.25: it swings around the target
    m = stabilization_metrics(episode(t, [9.5, 9.5, 9.5, 9.5, 9.0]), 9.5, 0.1, [], window=1.0)
    assert m["oscillation_range"] == 0.5 and m["steady_error"] == pytest.approx(1 / 6, rel=1e-12)
    assert m["other_equilibrium"] is False
    # the edge: tail 9.0, 9.5 -> error 0.25 == max(0.5 / 2, 0.1): not counted (strictly larger)
    m = stabilization_metrics(episode(t, [9.5, 9.5, 9.5, 9.0, 9.5]), 9.5, 0.1, [], window=0.5)
    assert m["steady_error"] == 0.25 and m["oscillation_range"] == 0.5 and m["other_equilibrium"] is False
    # the band dominates half the range: tail 9.0, 9.125 -> error 0.4375 > 0.125 / 2 but < band 0.5
    m = stabilization_metrics(episode(t, [9.5, 9.5, 9.5, 9.0, 9.125]), 9.5, 0.5, [], window=0.5)
    assert m["steady_error"] == 0.4375 and m["oscillation_range"] == 0.125 and m["other_equilibrium"] is False
    # half the range dominates, and the error exceeds it: tail 9.0, 9.25 -> error 0.375 > max(0.25 / 2, 0.1)
    m = stabilization_metrics(episode(t, [9.5, 9.5, 9.5, 9.0, 9.25]), 9.5, 0.1, [], window=0.5)
    assert m["steady_error"] == 0.375 and m["oscillation_range"] == 0.25 and m["other_equilibrium"] is True


def test_stabilization_metrics_left_area_is_the_termination():
    t = np.arange(3) * 0.5
    m = stabilization_metrics(episode(t, [9.0, 9.0, 9.0], terminated=True), 9.5, 0.1, [])
    assert m["left_area"] is True and m["other_equilibrium"] is False  # error 0.5 but the part left
    assert m["final_y"] == 9.0


def test_stabilization_metrics_defaults_are_the_papers():
    # y_g 9.5, band 0.1, window 1 s, rho 0.5: a run at 9.75 from t = 0 (0.25 off) is outside the band,
    # inside rho
    t = np.arange(5) * 0.5
    m = stabilization_metrics(episode(t, [9.75] * 5))
    assert m["settling_time"] == math.inf and m["settling_time_rho"] == 0.0
    assert m["steady_error"] == 0.25
    # 0.75 off: outside the default rho 0.5 as well
    assert stabilization_metrics(episode(t, [10.25] * 5))["settling_time_rho"] == math.inf
    # the default window (1 s) holds t >= 1: a drop at t = 0.5 is outside it
    m = stabilization_metrics(episode(t, [9.5, 8.5, 9.5, 9.5, 9.5]))
    assert m["oscillation_range"] == 0.0


def test_duration_counts_from_the_first_instant():
    m = stabilization_metrics(episode([1.0, 1.5, 2.0], [9.5] * 3), 9.5, 0.1, [])
    assert m["duration"] == 1.0


# --- conveying_metrics -----------------------------------------------------------------

def test_conveying_metrics_north_crossing():
    ep = episode([0.0, 0.5, 1.5], [1.5, 8.0, 15.2], x=[7.5, 8.0, 8.25], terminated=True, success=True,
                 crossing_x=8.25)
    m = conveying_metrics(ep, x_target=7.5)
    # |8.25 - 7.5| = 0.75; the run lasted 1.5 s; final position (8.25, 15.2)
    assert m == {"success": True, "crossing_x": 8.25, "crossing_error": 0.75, "exit": "north", "duration": 1.5,
                 "final_x": 8.25, "final_y": 15.2}
    # another target: |8.25 - 10| = 1.75
    assert conveying_metrics(ep, x_target=10.0)["crossing_error"] == 1.75
    assert conveying_metrics(ep)["crossing_error"] == 0.75  # default target 7.5 mm


def test_conveying_metrics_failures_name_their_exit():
    timed_out = episode([0.0, 10.0], [7.5, 7.5], truncated=True, success=False)
    m = conveying_metrics(timed_out)
    assert m["exit"] == "time limit" and m["crossing_x"] is None and m["crossing_error"] is None
    assert m["success"] is False and m["duration"] == 10.0
    west = episode([0.0, 0.25], [7.5, 7.0], x=[0.5, -0.25], terminated=True, success=False)
    m = conveying_metrics(west)
    assert m["exit"] == "other border" and m["final_x"] == -0.25 and m["final_y"] == 7.0
    # a task without a notion of success (None) reports no success
    assert conveying_metrics(episode([0.0, 1.0], [1.0, 2.0]))["success"] is False
