"""``co_sim.studies.aggregate``: every reported quantity from hand-made inputs, values worked out by hand (no FMU)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from airjet_ctrl.errors import InputError
from co_sim.studies.aggregate import (
    RunStats,
    across_runs,
    conveying_summary,
    learning_curve,
    mean_or_none,
    per_speed_outcome,
    recent_mean,
    stabilization_vs_paper,
    success_across_runs,
    success_percent,
    sweep_key_means,
    table1_rows,
)

T, F = True, False


# --- success rate over episodes --------------------------------------------------------

def test_success_percent_by_hand():
    assert success_percent([T, F, T, T]) == 75.0  # 3 of 4
    assert success_percent([F, F, F]) == 0.0      # all fail
    assert success_percent([T]) == 100.0
    assert success_percent([1, 0, 0]) == 100.0 * (1 / 3)
    assert success_percent(np.array([T, F, F, F, F])) == 20.0  # numpy bools, 1 of 5
    assert success_percent(iter([T, F])) == 50.0  # any iterable, read once


def test_success_percent_leaves_out_episodes_without_a_notion_of_success():
    # None (the task has none) and NaN (the training history's code for it) are in neither count:
    # 1 success among the 2 countable episodes
    assert success_percent([T, None, F, math.nan]) == 50.0
    assert success_percent([math.nan, T]) == 100.0
    # the training history codes successes as floats 1.0 / 0.0 (NaN: none): 2 of the 3 countable
    assert success_percent([1.0, 0.0, math.nan, 1.0]) == 100.0 * (2 / 3)


def test_success_percent_of_no_episode_is_none():
    assert success_percent([]) is None
    assert success_percent([None, math.nan]) is None


# --- means ------------------------------------------------------------------------------

def test_mean_or_none_and_recent_mean():
    assert mean_or_none([1.0, 2.0, 6.0]) == 3.0
    assert mean_or_none(iter([4, 5])) == 4.5
    assert mean_or_none([]) is None
    assert recent_mean([1.0, 2.0, 3.0, 4.0, 5.0], 2) == 4.5  # (4 + 5) / 2
    assert recent_mean([1.0, 2.0, 3.0, 4.0, 5.0], 1) == 5.0
    assert recent_mean([1.0, 2.0, 6.0], 50) == 3.0           # fewer values than the window: all
    assert recent_mean(list(range(100))) == 74.5             # default window 50: mean of 50 .. 99
    assert recent_mean([]) is None
    with pytest.raises(InputError, match="window 0"):
        recent_mean([1.0], 0)


# --- mean and std over runs (the paper's table 1) --------------------------------------

def test_across_runs_uses_the_sample_std():
    # mean 70; deviations -10, 10, 0; sum of squares 200 over n - 1 = 2: variance 100, std 10
    # (the population std would be sqrt(200 / 3) = 8.16)
    assert across_runs([60, 80, 70]) == RunStats((60.0, 80.0, 70.0), 70.0, 10.0)
    assert across_runs([50.0, 50.0]) == RunStats((50.0, 50.0), 50.0, 0.0)  # two equal runs: a measured 0


def test_across_runs_one_run_has_no_std_and_no_run_has_nothing():
    assert across_runs([42.5]) == RunStats((42.5,), 42.5, None)
    assert across_runs([]) == RunStats((), None, None)


def test_success_across_runs_by_hand():
    # runs: 2/4 = 50 %, 3/4 = 75 %, 1/4 = 25 %; mean 50; deviations 0, 25, -25 -> 1250 / 2 = 625 -> std 25
    st = success_across_runs([[T, T, F, F], [T, T, T, F], [T, F, F, F]])
    assert st == RunStats((50.0, 75.0, 25.0), 50.0, 25.0)
    # all runs fail every episode: 0 +/- 0
    assert success_across_runs([[F, F], [F, F]]) == RunStats((0.0, 0.0), 0.0, 0.0)
    # one run: its percentage, no std
    assert success_across_runs([[T, F, F, F]]) == RunStats((25.0,), 25.0, None)


def test_success_across_runs_refuses_a_run_without_episodes():
    with pytest.raises(InputError, match="run 1: no episode"):
        success_across_runs([[T], []])


def test_table1_rows_by_hand():
    rows = table1_rows({"q": [[T, T, F, F], [T, T, T, F], [T, F, F, F]], "soan": [[T, T, T, T], [T, T, T, F]]},
                       {"q": "Q-learning", "soan": "SOaN", "unused": "x"}, {"q": (63.0, 24.0), "soan": (81.0, 6.0)})
    # q: 50, 75, 25 -> 50 +/- 25 (as above), 50 - 63 = -13 points
    assert rows[0] == {"algorithm": "Q-learning", "key": "q", "runs": [50.0, 75.0, 25.0], "mean": 50.0, "std": 25.0,
                       "paper_mean": 63.0, "paper_std": 24.0, "difference": -13.0, "last_runs": [50.0, 75.0, 25.0],
                       "last_median": 50.0}
    # the last 2 episodes of each run and the greedy evaluations: medians over the runs
    # (medians, not means: the values are chosen so that the two differ)
    two = table1_rows({"q": [[T, T, F, F], [T, T, T, F], [T, F, F, T]]}, {"q": "Q"}, {"q": (63.0, 24.0)},
                      {"q": [[T, T], [F, F], [T, T]]}, last=2)[0]
    assert two["last_runs"] == [0.0, 50.0, 50.0] and two["last_median"] == 50.0
    assert two["greedy_runs"] == [100.0, 0.0, 100.0] and two["greedy_median"] == 100.0
    # soan: 100, 75 -> mean 87.5; deviations 12.5, -12.5 -> 312.5 / 1 -> std 12.5 sqrt(2); 87.5 - 81 = 6.5
    assert rows[1]["runs"] == [100.0, 75.0] and rows[1]["mean"] == 87.5 and rows[1]["difference"] == 6.5
    assert rows[1]["std"] == pytest.approx(12.5 * math.sqrt(2), rel=1e-15)
    assert [r["key"] for r in rows] == ["q", "soan"]  # the order of the input


def test_table1_rows_one_run():
    (row,) = table1_rows({"soan": [[T, F]]}, {"soan": "SOaN"}, {"soan": (81.0, 6.0)})
    assert row["runs"] == [50.0] and row["mean"] == 50.0 and row["std"] is None and row["difference"] == -31.0


# --- conveying ----------------------------------------------------------------------------

def conv(success, crossing_x=None, duration=1.0, exit=None, target=7.5):
    return {"success": success, "crossing_x": crossing_x,
            "crossing_error": None if crossing_x is None else abs(crossing_x - target),
            "exit": exit or ("north" if crossing_x is not None else "other border"), "duration": duration}


def test_conveying_summary_means_over_the_successes_only():
    ms = [conv(T, 8.0, 1.0), conv(F, 10.5, 0.4), conv(T, 6.0, 2.0)]
    # n 3, 2 successes; crossing errors of the successes 0.5 and 1.5 -> 1.0 (with the failure's 3.0: 5/3);
    # durations 1.0 and 2.0 -> 1.5
    assert conveying_summary(ms) == {"n": 3, "success": 2, "crossing_error": 1.0, "duration": 1.5}


def test_conveying_summary_all_fail_and_no_run():
    assert conveying_summary([conv(F), conv(F, 11.0)]) == {"n": 2, "success": 0, "crossing_error": None,
                                                           "duration": None}
    assert conveying_summary([]) == {"n": 0, "success": 0, "crossing_error": None, "duration": None}
    assert conveying_summary(iter([conv(T, 7.5, 3.0)])) == {"n": 1, "success": 1, "crossing_error": 0.0,
                                                            "duration": 3.0}


def test_per_speed_outcome_by_hand():
    runs = {(-10.0, 0): conv(T, 7.25), (-10.0, 1): conv(F, exit="other border"),
            (-20.0, 0): conv(T, 8.0), (-20.0, 1): conv(F, 11.0),  # crossed north, outside the window
            (-30.0, 0): conv(F, exit="time limit"), (-30.0, 1): conv(F, exit="other border")}
    out = per_speed_outcome(runs, (-10.0, -20.0, -30.0), 2)
    assert out == [
        {"vx0": -10.0, "n": 2, "conveyed": 1, "difference": -1, "outcomes": [7.25, "other border"]},
        {"vx0": -20.0, "n": 2, "conveyed": 1, "difference": -1, "outcomes": [8.0, 11.0]},
        {"vx0": -30.0, "n": 2, "conveyed": 0, "difference": -2, "outcomes": ["time limit", "other border"]},
    ]
    # one seed per speed: only seed 0; all conveyed: difference 0
    assert per_speed_outcome(runs, (-20.0,), 1) == [
        {"vx0": -20.0, "n": 1, "conveyed": 1, "difference": 0, "outcomes": [8.0]}]
    assert per_speed_outcome(runs, (), 2) == []


def test_per_speed_outcome_missing_run():
    with pytest.raises(InputError, match=r"\(-10.0, 1\)"):
        per_speed_outcome({(-10.0, 0): conv(T, 7.5)}, (-10.0,), 3)


# --- stabilization vs the paper's figure 11 --------------------------------------------

def test_stabilization_vs_paper_by_hand():
    m = {"settling_time_rho": 0.75, "left_area": False, "oscillation_range": 0.5}
    # 0.75 - 0.25 = 0.5 s; 0.5 - 0.125 = 0.375 mm
    assert stabilization_vs_paper(m, 0.25, 0.125) == {"settling_difference": 0.5, "range_difference": 0.375}
    never = {"settling_time_rho": math.inf, "left_area": True, "oscillation_range": 7.0}
    assert stabilization_vs_paper(never, 0.25, 0.125) == {"settling_difference": None, "range_difference": None}
    # settled at once, never left: 0 - 0.25, and an oscillation smaller than the paper's
    m0 = {"settling_time_rho": 0.0, "left_area": False, "oscillation_range": 0.0}
    assert stabilization_vs_paper(m0, 0.25, 0.125) == {"settling_difference": -0.25, "range_difference": -0.125}


# --- learning curves -------------------------------------------------------------------

def test_learning_curve_by_hand():
    # per-episode mean over the two runs: 0.5, 0, 1, 1; moving mean over 2: 0.25, 0.5, 1.0 (episodes 2, 3, 4)
    x, pct = learning_curve([[T, F, T, T], [F, F, T, T]], window=2)
    assert x.tolist() == [2, 3, 4] and pct.tolist() == [25.0, 50.0, 100.0]
    # a window longer than the run shrinks to it: one point, the mean of all, 5/8 -> 62.5 % at episode 4
    x, pct = learning_curve([[T, F, T, T], [F, F, T, T]], window=10)
    assert x.tolist() == [4] and pct.tolist() == [62.5]
    # window 1: the per-episode mean itself; the default window is 25
    assert learning_curve([[T, F]], window=1)[1].tolist() == [100.0, 0.0]
    x, pct = learning_curve([[T] * 25 + [F] * 25])
    # 26 windows, episodes 25 .. 50: the first all successes, the second 24 of 25, the last none
    assert x.tolist() == list(range(25, 51)) and pct[0] == pytest.approx(100.0, rel=1e-12)
    assert pct[1] == pytest.approx(96.0, rel=1e-12) and pct[-1] == 0.0


def test_learning_curve_edges():
    for runs in ([], [[], []]):
        x, pct = learning_curve(runs)
        assert len(x) == 0 and len(pct) == 0
    with pytest.raises(InputError, match="different lengths"):
        learning_curve([[T, F], [T]])
    with pytest.raises(InputError, match="window 0"):
        learning_curve([[T]], window=0)


# --- the sweep's plot ----------------------------------------------------------------------

def test_sweep_key_means_leaves_out_failed_runs():
    rows = [{"seed": 2, "controller": "q", "success_pct": 50.0},
            {"seed": 1, "controller": "q", "success_pct": math.nan},   # failed twice
            {"seed": 1, "controller": "soan", "success_pct": 100.0},
            {"seed": 2, "controller": "soan", "success_pct": 20.0},
            {"seed": 3, "controller": "soan", "success_pct": None}]   # no countable episode
    # seed 1: only 100 -> 100; seed 2: (50 + 20) / 2 = 35; seed 3: nothing -> None
    assert sweep_key_means(rows, "seed") == ([1, 2, 3], [100.0, 35.0, None])
    # q: 50 (the NaN left out); soan: (100 + 20) / 2 = 60
    assert sweep_key_means(rows, "controller") == (["q", "soan"], [50.0, 60.0])
    rows2 = [{"k": 1, "steps": 10}, {"k": 1, "steps": 30}]
    assert sweep_key_means(rows2, "k", "steps") == ([1], [20.0])


def test_sweep_key_means_sorts_mixed_types_by_type_then_value():
    rows = [{"k": v, "success_pct": 10.0} for v in ("b", 2, "a", 1)]
    assert sweep_key_means(rows, "k")[0] == [1, 2, "a", "b"]  # 'int' < 'str'


def test_sweep_key_means_leaves_out_runs_without_the_key():
    rows = [{"beta": None, "success_pct": 90.0}, {"beta": 0.01, "success_pct": 20.0},
            {"beta": 0.05, "success_pct": 40.0}, {"beta": 0.01, "success_pct": 30.0}]
    assert sweep_key_means(rows, "beta") == ([0.01, 0.05], [25.0, 40.0])
