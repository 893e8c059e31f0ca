"""``airjet readings`` (co_sim.studies.study) and the readings' open choices: criteria by hand, a tiny study, the
choices reaching the controllers."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, local_cluster

from co_sim.core.errors import InputError
from co_sim.core.master import Episode
from co_sim.core.metrics import stabilization_metrics
from co_sim.studies.readings import CHOICES, READINGS, parse_choices, resolve
from co_sim.studies.study import (
    CLAIMS,
    K_GRID,
    STUDY_TINY,
    claims_table,
    fig6_criteria,
    fig11_criteria,
    seed_claims,
    study,
    study_rows,
    table1_criteria,
)

T = np.round(np.arange(0, 6.0 + 1e-9, 0.01), 2)


def _episode(y, terminated=False) -> Episode:
    state = np.zeros((len(T), 6))
    state[:, 1] = y
    return Episode(T, state, np.zeros((len(T) - 1, 1), np.int8), np.zeros(len(T) - 1), terminated, False, None, None)


# --- the new metrics and the criteria on hand-made trajectories ----------------------------

def test_a_hold_offset_from_the_target_never_settles_in_the_band_but_does_in_rho():
    """Held at 9.8 mm (0.3 mm off y_g): outside +/- 0.1 mm for ever, inside +/- 0.5 mm from 0.3 s on."""
    y = np.where(T < 0.3, 6.0, 9.8)
    m = stabilization_metrics(_episode(y), 9.5, 0.1, (0.0, 2.0, 4.0))
    assert math.isinf(m["settling_time"]) and m["settling_time_rho"] == pytest.approx(0.3)
    assert m["steady_error"] == pytest.approx(0.3) and m["oscillation_range"] == 0.0
    c = fig11_criteria(m)
    assert c["offset"] == pytest.approx(0.3) and c["pass"] is False


def test_a_hold_inside_the_band_with_quick_recoveries_meets_figure_11():
    y = np.full(len(T), 9.55)
    y[T < 0.2] = 6.0
    for push in (2.0, 4.0):  # 0.3 s away, back at push + 0.3 s
        y[(T >= push) & (T < push + 0.3)] = 10.0
    m = stabilization_metrics(_episode(y), 9.5, 0.1, (0.0, 2.0, 4.0))
    assert m["settling_time"] == pytest.approx(0.2) and m["recovery_times"] == pytest.approx([0.3, 0.3])
    c = fig11_criteria(m)
    assert c["pass"] is True and c["recovery_max"] == pytest.approx(0.3) and c["offset"] == pytest.approx(0.05)


def test_a_late_recovery_fails_figure_11():
    """Back within the band 0.8 s after the push at 4 s (within rho after 0.3 s): over 0.5 s, so the claim fails."""
    y = np.full(len(T), 9.5)
    y[T < 0.2] = 6.0
    y[(T >= 4.0) & (T < 4.3)] = 10.4
    y[(T >= 4.3) & (T < 4.8)] = 9.8
    m = stabilization_metrics(_episode(y), 9.5, 0.1, (0.0, 2.0, 4.0))
    assert m["recovery_times"] == pytest.approx([0.0, 0.8]) and m["recovery_times_rho"] == pytest.approx([0.0, 0.3])
    c = fig11_criteria(m)
    assert c["pass"] is False and c["recovery_max"] == pytest.approx(0.8)


def test_figure_6_criteria_on_hand_made_swings():
    t = np.round(np.arange(0, 15.0 + 1e-9, 0.01), 2)
    # phase 1: a swing of 3 mm then one of 0.6 mm around 9.5; phases 2 and 3: 0.6 mm around 10.5 (another position)
    y = np.where(t % 5.0 < 2.0, 9.5 + 1.5 * np.sin(8 * t), 9.5 + 0.3 * np.sin(8 * t))
    y = np.where(t >= 5.0, 10.5 + 0.3 * np.sin(8 * t), y)
    c = fig6_criteria(t, y)
    assert c["oscillatory"] and c["two_phases"] and c["other_position"] and c["pass"]
    assert c["range_last_s"] == pytest.approx(0.6, abs=0.01)
    settled = np.where(t < 0.5, 6.0, 9.5)
    c = fig6_criteria(t, settled)
    assert not (c["oscillatory"] or c["two_phases"] or c["other_position"] or c["pass"])


def test_table_1_and_figure_15_criteria_by_hand():
    runs = 5
    ok = [True] * 100
    success = {"soan": [ok[:82] + [False] * 18] * 4 + [[False] * 18 + ok[:82]],  # 82 % each run, std 0
               "q": [[True] * 60 + [False] * 40] * runs, "hysteretic": [[False] * 100] * runs}
    c = table1_criteria(success)
    assert c["mean"]["soan"] == pytest.approx(82.0) and c["std"]["soan"] == pytest.approx(0.0)
    assert c["table1_pass"] is True
    assert c["fig15_last_pct"] == pytest.approx(82.0) and c["fig15_pass"] is False  # run 0's last 100: 82 %
    success["q"] = [[True] * 90 + [False] * 10] * runs  # Q ahead of SOaN: the claim fails
    assert table1_criteria(success)["table1_pass"] is False
    spread = dict(success, q=[[True] * 60 + [False] * 40] * runs,  # SOaN 100, 100, 100, 55, 55: mean 82, std 24.6
                  soan=[ok] * 3 + [ok[:55] + [False] * 45] * 2)
    c = table1_criteria(spread)
    assert c["mean"]["soan"] == pytest.approx(82.0) and c["std"]["soan"] > 6.0 and c["table1_pass"] is False
    # after learning: medians over the runs (not means) of the greedy evaluations and of the last 100 episodes
    greedy = {"soan": [[True] * 10] * 3 + [[False] * 10] * 2, "q": [[True] * 9 + [False]] * 5,
              "hysteretic": [[False] * 10] * 5}
    c = table1_criteria(spread, greedy=greedy)
    assert c["greedy_median"] == {"soan": 100.0, "q": 90.0, "hysteretic": 0.0} and c["greedy_pass"] is True
    assert c["last100_median"]["soan"] == 100.0 and c["last100_median"]["q"] == 60.0  # runs 100, 100, 100, 55, 55
    greedy["q"] = [[True] * 10] * 5  # a tie at 100 % is not ahead
    assert table1_criteria(spread, greedy=greedy)["greedy_pass"] is False


def test_seed_claims_and_the_table_count_passing_seeds():
    def numbers(fig12):
        return {"fig6": {"pass": True}, "fig8_conveyed": 3, "fig11": {"pass": False}, "fig12_conveyed": fig12,
                "table1": {"table1_pass": False, "fig15_pass": True, "greedy_pass": True}, "dvf_conveyed": 5,
                "dvf_settling": 0.5}
    assert seed_claims(numbers(5)) == {"figure 6": True, "figure 8": True, "figure 11": False, "figure 12": True,
                                       "table 1": False, "figure 15": True, "table 1, greedy": True,
                                       "dynamic VF": False}
    rows = study_rows(["weak-damping"], ())
    table = claims_table(rows, {"weak-damping": {1: numbers(5), 2: numbers(4), 3: numbers(5)}})
    assert {line["claim"]: line["weak-damping"] for line in table}["figure 12"] == (2, 3)
    assert [line["claim"] for line in table] == list(CLAIMS)


def test_the_k_grid_spans_the_two_readings_of_appendix_a_in_8_log_steps():
    assert len(K_GRID) == 8 and K_GRID[0] == 2.75e-3 and K_GRID[-1] == 2.75
    assert np.allclose(np.diff(np.log(K_GRID)), np.log(1000) / 7, rtol=1e-3)
    rows = study_rows(None)
    assert [r.label for r in rows][:len(READINGS)] == list(READINGS)
    # the grid's ends are the two presets: they share their runs (one key)
    keys = {r.key() for r in rows}
    assert len(keys) == len(rows) - 2
    # and the -wide presets differ from theirs in the stabilization tiling only: only figure 11 is run again
    from co_sim.studies.study import STUDY_FULL, _work

    two = study_rows(["weak-damping", "weak-damping-wide"], ())
    assert sorted(key[0][0] if isinstance(key[0], tuple) else key[0] for key, _, _ in _work(two, [1], STUDY_FULL)) \
        == ["classical", "fig11", "fig11", "fig12", "table1:hysteretic", "table1:q", "table1:soan"]


# --- the choices: checked, recorded, reaching the controllers -----------------------------

@pytest.mark.parametrize("items,message", [
    (["kick_mm_s"], "expected NAME=VALUE"),
    (["colour=red"], "--choice colour: unknown"),
    (["kick_mm_s=-1"], r"--choice kick_mm_s=-1: outside \[0, 200\] mm/s"),
    (["soan_bootstrap=pessimistic"], "expected one of swung, optimistic"),
    (["surface_layout=hexagonal"], "expected one of surface"),
    (["stabilization_dy_mm=abc"], "is not a number"),
    (["kick_mm_s=1", "kick_mm_s=2"], "given twice"),
])
def test_bad_choices_are_refused_with_their_name_and_range(items, message):
    with pytest.raises(InputError, match=message):
        parse_choices(items)


def test_a_choice_goes_on_top_of_the_reading_and_is_recorded():
    reading = resolve("strong-damping-wide", None, ["kick_mm_s=10", "soan_bootstrap=optimistic"])
    rec = reading.record()
    assert reading.choice("kick_mm_s") == 10.0 and reading.parameters_in_force == {"K": 2.75, "numerics": 0}
    assert rec["choices"]["stabilization_dy_mm"] == 1.0 and rec["choices"]["kick_mm_s"] == 10.0
    assert rec["choice_overrides"] == {"kick_mm_s": 10.0, "soan_bootstrap": "optimistic"}
    assert set(rec["choices"]) == set(CHOICES)


def test_the_soan_variant_reaches_the_learners():
    from airjet_ctrl import Layout  # noqa: F401  (the layout comes from the FMU below)
    from co_sim.core.master import Simulation
    from co_sim.core.tasks import get_task
    from co_sim.studies.table1 import make_local_controller

    with Simulation(get_task("conveying-local")) as sim:
        ctl = make_local_controller("soan", sim.layout, choices={"soan_alpha_f": 0.2, "soan_bootstrap": "optimistic"})
    assert ctl.learners.alpha_f == 0.2 and ctl.learners.bootstrap_e is False


def test_train_with_a_wider_displacement_axis_saves_that_tiling(tmp_path):
    out = tmp_path / "t"
    subprocess.run([sys.executable, "-m", "co_sim.cli", "train", "--task", "stabilization", "--trials", "2",
                    "--reading", "weak-damping-wide", "--choice", "kick_mm_s=5", "--no-progress", "--out", str(out)],
                   cwd=ROOT, check=True, capture_output=True)
    from airjet_ctrl.tabular import TabularController

    ctl = TabularController.load(out / "policy.npz")
    assert ctl.tiling.low[1] == -1.0 and ctl.tiling.high[1] == 1.0
    assert ctl.meta["reading"]["reading"] == "weak-damping-wide" and ctl.meta["reading"]["choices"]["kick_mm_s"] == 5.0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["tiling_step_mm"] == 1.0 and summary["reading"]["choices"]["kick_mm_s"] == 5.0


# --- the study itself ---------------------------------------------------------------------

def test_a_tiny_study_has_every_row_and_column_with_finite_numbers(tmp_path):
    """(Identical tables for the same seed, whichever processes ran which job: the Dask test below.)"""
    kw = dict(seeds=2, budget=STUDY_TINY, readings=["weak-damping", "strong-damping-wide"], k_grid=(0.05,),
              progress=False)
    a = study(tmp_path / "a", jobs=2, **kw)
    assert (tmp_path / "a" / "claims_vs_K.png").stat().st_size > 0
    labels = ["weak-damping", "strong-damping-wide", "K = 0.05 m"]
    assert list(a["claims"]) == list(CLAIMS)
    for claim in CLAIMS:
        assert list(a["claims"][claim]) == labels and all(a["claims"][claim][lab][1] == 2 for lab in labels)
    import csv

    rows = list(csv.DictReader(open(tmp_path / "a" / "per_seed.csv")))
    assert len(rows) == 3 * 2
    for r in rows:
        for k in ("fig6_range_mm", "fig11_range_mm", "fig11_offset_mm", "table1_soan_pct", "fig15_last100_pct"):
            assert math.isfinite(float(r[k])), (r["row"], k)
    # every row records its reading's full values
    recs = {r["label"]: r["reading"] for r in a["rows"]}
    assert recs["strong-damping-wide"]["choices"]["stabilization_dy_mm"] == 1.0
    assert recs["K = 0.05 m"]["fmu_parameters"]["K"] == 0.05 and recs["K = 0.05 m"]["overrides"] == {"K": 0.05}


def test_readings_cli_refuses_an_unknown_reading_before_making_the_folder(tmp_path):
    out = tmp_path / "never"
    p = subprocess.run([sys.executable, "-m", "co_sim.cli", "readings", "--readings", "K-in-km", "--out", str(out)],
                       cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 2 and "--readings 'K-in-km': expected names among weak-damping" in p.stderr
    assert not out.exists()


def test_vary_adds_one_row_per_value_and_claims_select_the_jobs():
    from co_sim.studies.study import STUDY_FULL, _work, parse_vary

    vary = parse_vary(["soan_alpha_f=0.01,0.05", "soan_bootstrap=optimistic"])
    assert vary == {"soan_alpha_f": [0.01, 0.05], "soan_bootstrap": ["optimistic"]}
    rows = study_rows(["weak-damping"], (), vary)
    assert [r.label for r in rows] == ["weak-damping", "weak-damping, soan_alpha_f = 0.01",
                                       "weak-damping, soan_alpha_f = 0.05", "weak-damping, soan_bootstrap = optimistic"]
    assert rows[2].choices["soan_alpha_f"] == 0.05 and rows[2].parameters == {"K": 2.75e-3}
    # the reading's own value adds no row (the default alpha_f is 0.2)
    assert len(study_rows(["weak-damping"], (), parse_vary(["soan_alpha_f=0.2"]))) == 1
    only = _work(rows, [1, 2, 3], STUDY_FULL, ["table 1"])
    # SOaN's runs for each of the 4 rows and 3 seeds; Q-learning's and hysteretic's shared by the rows
    kinds = [key[0][0] for key, _, _ in only]
    assert (kinds.count("table1:soan"), kinds.count("table1:q"), kinds.count("table1:hysteretic")) == (4 * 3, 3, 3)
    # the SOaN variants change SOaN's runs only: the other jobs are shared by the four rows
    every = _work(rows, [1, 2, 3], STUDY_FULL)
    assert len(every) == 1 + (4 + 2) * 3 + 1 + 3  # one fig12 batch, table 1 as above, one fig11 batch, 3 classical


def test_vary_takes_the_learners_hyper_parameters_and_shares_the_jobs_they_do_not_touch():
    from co_sim.studies.study import STUDY_FULL, _hyper, _work, parse_vary

    vary = parse_vary(["beta=0.005,0.05", "lam=0.5", "alpha=0.2"])
    assert vary == {"beta": [0.005, 0.05], "lam": [0.5], "alpha": [0.2]}
    rows = study_rows(["weak-damping"], (), vary)
    assert [r.label for r in rows] == ["weak-damping", "weak-damping, beta = 0.005", "weak-damping, beta = 0.05",
                                       "weak-damping, lam = 0.5", "weak-damping, alpha = 0.2"]
    assert _hyper(rows[1].choices, "table1") == {"beta": 0.005} and _hyper(rows[1].choices, "fig12") == {}
    assert _hyper(rows[3].choices, "fig12") == {"lam": 0.5} and _hyper(rows[3].choices, "fig11") == {}
    assert _hyper(rows[4].choices, "fig11") == _hyper(rows[4].choices, "table1") == {"alpha": 0.2}
    every = _work(rows, [1, 2, 3], STUDY_FULL)
    kinds = [key[0][0] if isinstance(key[0], tuple) else key[0] for key, _, _ in every]
    # beta: 2 more hysteretic table-1 rows (Q-learning and SOaN shared); lam: one more fig12 batch; alpha: one more
    # of fig11, fig12, table 1; classical shared
    assert kinds.count("table1:hysteretic") == 3 * (1 + 2 + 1) and kinds.count("table1:soan") == 3 * (1 + 1)
    assert kinds.count("fig12") == 1 + 1 + 1
    assert kinds.count("fig11") == 1 + 1 and kinds.count("classical") == 3
    assert kinds.count("table1:q") == 3 * (1 + 1)


def test_a_varied_beta_reaches_the_hysteretic_learners(monkeypatch):
    import co_sim.studies.table1
    from co_sim.studies.study import job_table1

    made = []
    real = co_sim.studies.table1.make_local_controller
    monkeypatch.setattr(co_sim.studies.table1, "make_local_controller",
                        lambda *a, **kw: made.append((a[0], kw.get("beta"), a[2].alpha)) or real(*a, **kw))
    from co_sim.studies.readings import READINGS

    reading = READINGS["weak-damping"].applied(choices={"beta": 0.02, "alpha": 0.3})
    job_table1(reading, 1, 1, 1, evaluation=2)
    assert sorted(made) == [("hysteretic", 0.02, 0.3), ("q", None, 0.3), ("soan", None, 0.3)]


@pytest.mark.parametrize("items,message", [
    (["soan_alpha_f"], "expected NAME=V1,V2"),
    (["colour=1,2"], "expected NAME=V1,V2"),
    (["beta=0"], r"--vary beta = 0.0: expected a number in \]0, 1\]"),
    (["gamma=1"], r"--vary gamma = 1.0: expected a value in \[0, 1\["),
    (["bias=x"], "--vary bias: value 'x' is not a number"),
    (["beta=0.5"], r"--vary beta = 0.5: expected a value in \]0, alpha\], alpha = 0.1 \(table 1's"),
    (["alpha=0.005"], r"--vary alpha = 0.005: hysteretic Q-learning needs alpha >= beta = 0.01"),
    (["soan_alpha_f=0.1,x"], "--vary soan_alpha_f: value 'x' is not a number"),
    (["soan_alpha_f=0.1,2"], r"--vary soan_alpha_f=2: outside \[0.0001, 1\]"),
    (["kick_mm_s=1", "kick_mm_s=2"], "--vary kick_mm_s: given twice"),
])
def test_bad_vary_items_are_refused(items, message):
    from co_sim.studies.study import parse_vary

    with pytest.raises(InputError, match=message):
        parse_vary(items)


def test_training_start_speeds_are_a_choice_and_at_rest_the_draws_are_unchanged():
    from airjet_ctrl.randomness import CounterStream, episode_key
    from co_sim.core.tasks import get_task
    from co_sim.studies.readings import default_reading

    class _Lay:
        area = (0.0, 1.5, 0.0, 19.0)

    plain = get_task("stabilization")
    moving = default_reading().applied(choices={"stabilization_vy0_mm_s": 20.0}).task("stabilization")
    assert default_reading().task("stabilization") == plain and moving.vy0_range == (-20.0, 20.0)
    starts = [moving.start(_Lay(), CounterStream(episode_key(7, k))) for k in range(200)]
    vy = np.array([s["vy0"] for s in starts]) * 1e3
    assert np.all(np.abs(vy) <= 20.0) and vy.min() < -15 and vy.max() > 15
    for k in range(20):  # y0 is the first draw either way: the same starts, at rest or not
        a = plain.start(_Lay(), CounterStream(episode_key(7, k)))
        assert a["y0"] == starts[k]["y0"] and a["vy0"] == 0.0
    # a given start (the evaluation's y0 = 6 mm) stays at rest
    assert moving.start(_Lay(), CounterStream(episode_key(7, 0)), y0=6.0)["vy0"] == 0.0


def test_a_study_on_a_dask_cluster_equals_the_local_one(tmp_path):
    """The same seed gives byte-identical tables from one local process and from two Dask workers."""
    pytest.importorskip("dask.distributed")
    kw = dict(seeds=2, budget=STUDY_TINY, readings=["strong-damping"], k_grid=(), progress=False,
              claims=["figure 11", "table 1"])
    study(tmp_path / "local", jobs=1, **kw)
    with local_cluster(tmp_path / "dask-space", n_workers=2, threads_per_worker=1) as cl:
        study(tmp_path / "dask", scheduler=cl.scheduler_address, **kw)
    for name in ("claims.md", "claims.csv", "per_seed.csv"):
        assert (tmp_path / "local" / name).read_bytes() == (tmp_path / "dask" / name).read_bytes(), name


def test_vary_takes_fmu_parameters_checked_against_both_fmus():
    from co_sim.studies.study import STUDY_FULL, _work, parse_vary

    vary = parse_vary(["fmu.m=5e-6,8e-6"])
    assert vary == {"fmu.m": [5e-6, 8e-6]}
    rows = study_rows(["weak-damping"], (), vary)
    assert [r.label for r in rows] == ["weak-damping", "weak-damping, fmu.m = 5e-06", "weak-damping, fmu.m = 8e-06"]
    assert rows[1].parameters == {"K": 2.75e-3, "m": 5e-6} and rows[1].choices == rows[0].choices
    # an FMU parameter changes every job: nothing is shared with the base row
    assert len(_work(rows, [1], STUDY_FULL)) == 3 * len(_work(rows[:1], [1], STUDY_FULL))
    with pytest.raises(InputError, match=r"--vary fmu.mass: unknown parameter 'mass' of AirJetStrip.fmu"):
        parse_vary(["fmu.mass=1"])
    with pytest.raises(InputError, match=r"--vary fmu.K: parameter K = -1.0: expected a finite Real in \[0, 1000\]"):
        parse_vary(["fmu.K=-1.0"])
    with pytest.raises(InputError, match=r"--vary fmu.m: AirJetStrip.fmu refuses m = -1: .*m = -1 must be > 0"):
        parse_vary(["fmu.m=-1"])  # a rule the model description cannot state: the FMU's own


def test_a_tiny_study_with_a_varied_beta_writes_its_rows_and_parquet(tmp_path):
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    from co_sim.studies.study import parse_vary

    summary = study(tmp_path / "s", seeds=1, budget=STUDY_TINY, readings=["weak-damping"], k_grid=(), progress=False,
                    jobs=2, vary=parse_vary(["beta=0.05"]), claims=["table 1"], formats=("csv", "parquet"))
    labels = [r["label"] for r in summary["rows"]]
    assert labels == ["weak-damping", "weak-damping, beta = 0.05"]
    assert summary["rows"][1]["learner_settings"] == {"beta": 0.05} and "beta" not in summary["rows"][1]["reading"][
        "choices"]
    assert "learners' beta = 0.05" in (tmp_path / "s" / "claims.md").read_text()
    per_seed = pq.read_table(tmp_path / "s" / "per_seed.parquet").to_pylist()
    assert [r["row"] for r in per_seed] == labels and all(isinstance(r["table1_soan_pct"], float) for r in per_seed)
    claims = pq.read_table(tmp_path / "s" / "claims.parquet").to_pylist()
    assert [(c["claim"], c["row"], c["seeds"]) for c in claims] == [("table 1", lab, 1) for lab in labels]
