"""``airjet compare``: a tiny-budget run writes every table and figure, with finite numbers, reproducibly."""

from __future__ import annotations

import json
import math
import re

import pytest

from co_sim.studies.compare import TINY, compare


def test_tiny_compare_writes_the_report_and_is_reproducible(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    compare(a, TINY, jobs=2, seed=3)
    compare(b, TINY, jobs=2, seed=3, animations=False)
    report = (a / "REPORT.md").read_text()
    # one animation per controller and task, linked from the report; none with animations=False
    links = re.findall(r"\]\((animations/[^)]+\.gif)\)", report)
    assert len(links) == 9 and all((a / f).stat().st_size > 10_000 for f in links), links
    assert {f.split("/")[1].split("_")[0] for f in links} == {"stabilization", "conveying", "conveying-local"}
    assert "## Animations" in report and "## Animations" not in (b / "REPORT.md").read_text()
    assert not (b / "animations").exists()
    animated = json.loads((a / "summary.json").read_text())["animations"]
    assert [x["file"] for x in animated] == links and all(x["frames"] > 1 and x["outcome"] for x in animated)
    for section in ("## Stabilization", "## Conveying (surface", "## Conveying with local sensors", "## Paper vs ours",
                    "## Figures", "## Timing"):
        assert section in report
    for row in ("static PVF", "dynamic VF", "Q-learning", "Q(lambda) + bias", "Hysteretic Q-learning", "SOaN",
                "figure 11: time to regulate", "figure 12: vx0 = -50 mm/s", "table 1: SOaN"):
        assert row in report
    for png in ("figure6", "figure8", "figure11", "figure12", "figure15", "overlay_stabilization",
                "overlay_conveying", "overlay_conveying_local"):
        assert (a / f"{png}.png").stat().st_size > 15_000, png
        assert f"({png}.png)" in report
    assert "FMUs: AirJetStrip {" in report and "Seed 3." in report
    assert ("open choices command_delay = 0, conveying_step_mm = 0.6, decision_rule = every-period, detectors = "
            "cell-centre, kick_mm_s = 20.0") in report
    # every number in the tables is finite ("never" stands for an infinite time)
    tables = (a / "tables.md").read_text()
    numbers = [float(x) for x in re.findall(r"(?<![\w.])[-+]?\d+\.\d+", tables)]
    assert numbers and all(math.isfinite(x) for x in numbers)
    # two runs with the same arguments give byte-identical tables
    assert (a / "tables.md").read_bytes() == (b / "tables.md").read_bytes()
    summary = json.loads((a / "summary.json").read_text())
    assert summary["budget"] == "tiny" and set(summary["conveying_local"]) == {"q", "hysteretic", "soan"}


def test_compare_shows_the_paper_vs_ours_of_two_readings_side_by_side(tmp_path):
    from co_sim.studies.readings import READINGS

    summary = compare(tmp_path, TINY, jobs=2, seed=3, also=[READINGS["strong-damping"].applied()], animations=False)
    report = (tmp_path / "REPORT.md").read_text()
    assert "## Paper vs ours under each reading" in report and "(readings/strong-damping/REPORT.md)" in report
    assert report.index("## Paper vs ours under each reading") < report.index("## Figures")
    table = (tmp_path / "paper_vs_ours.md").read_text()
    assert "| quantity | paper | ours, `weak-damping` | ours, `strong-damping` |" in table
    sub = json.loads((tmp_path / "readings" / "strong-damping" / "summary.json").read_text())
    assert sub["reading"]["fmu_parameters"] == {"K": 2.75, "numerics": 0}
    # each column is that reading's own "paper vs ours": the offset row of each reading's figure 11
    side = summary["side_by_side"]
    assert side["strong-damping"] == sub["paper_vs_ours"] and side["weak-damping"] == summary["paper_vs_ours"]
    assert [r[0] for r in side["weak-damping"]] == [r[0] for r in side["strong-damping"]]
    assert any(r[0].startswith("figure 11: hold offset") for r in side["weak-damping"])


def test_cli_compare_refuses_to_overwrite(tmp_path, capsys):
    from co_sim.cli import main

    (tmp_path / "REPORT.md").write_text("mine")
    assert main(["compare", "--out", str(tmp_path)]) == 2
    assert "REPORT.md exists" in capsys.readouterr().err
    assert (tmp_path / "REPORT.md").read_text() == "mine"


# --- aggregation and rendering from hand-made results (no FMU, no process) ----------------

from co_sim.studies.compare import Budget, aggregate_results, render_tables  # noqa: E402
from co_sim.studies.experiments import FIG12_SPEEDS  # noqa: E402
from co_sim.studies.table1 import render_table1  # noqa: E402

INF = math.inf


def _stab(settling, settling_rho, rng, err, rec, rec_rho, left=False):
    return {"settling_time": settling, "settling_time_rho": settling_rho, "oscillation_range": rng,
            "steady_error": err, "recovery_times": rec, "recovery_times_rho": rec_rho, "left_area": left}


def _conv(success, x=None, duration=1.0, exit="other border"):
    return {"success": success, "crossing_x": x, "crossing_error": None if x is None else abs(x - 7.5),
            "exit": "north" if x is not None else exit, "duration": duration}


def hand_results():
    """The jobs' results of a comparison, made by hand: 2 seeds per speed, 2 local runs of 4 episodes."""
    T, F = True, False
    # dynamic VF: seed 0 conveys every speed at x = 7.75 (error 0.25) in 1 s; seed 1 conveys -10 and -20
    # at x = 7.0 (error 0.5) in 2 s and loses the others
    dvf = {}
    for v in FIG12_SPEEDS:
        dvf[(v, 0)] = (None, _conv(T, 7.75, 1.0))
        dvf[(v, 1)] = (None, _conv(T, 7.0, 2.0) if v > -25 else _conv(F))
    # static PVF: nothing conveyed
    pvf = {(v, s): (None, _conv(F, exit="time limit")) for v in FIG12_SPEEDS for s in range(2)}
    # Q(lambda): every run crosses at 8.5 (error 1.0) in 0.5 s, except -50 mm/s seed 1 which crosses
    # north outside the window (x = 11, not a success)
    ql = {(v, s): (None, _conv(T, 8.5, 0.5)) for v in FIG12_SPEEDS for s in range(2)}
    ql[(-50.0, 1)] = (None, _conv(F, 11.0, 0.5))
    local = {("local", "q", 0): [T, T, F, F], ("local", "q", 1): [T, T, T, F],          # 50, 75
             ("local", "hysteretic", 0): [F, F, F, F], ("local", "hysteretic", 1): [F, F, F, F],  # 0, 0
             ("local", "soan", 0): [T, T, T, T], ("local", "soan", 1): [T, T, T, F]}     # 100, 75
    # the final greedy policies on the fixed starts: q 50, 100; hysteretic 0, 0; soan 100, 50
    greedy = {("local", "q", 0): [T, F], ("local", "q", 1): [T, T], ("local", "hysteretic", 0): [F, F],
              ("local", "hysteretic", 1): [F, F], ("local", "soan", 0): [T, T], ("local", "soan", 1): [T, F]}
    return {("stabilization", "pvf"): {"fig11": (None, _stab(INF, 1.25, 0.75, 1.0, [INF, INF], [0.5, INF]))},
            ("stabilization", "dvf"): {"fig11": (None, _stab(0.39, 0.25, 0.0002, 0.0001, [0.16, 0.17],
                                                             [0.1, 0.12]))},
            "stab_learned": {"fig11": (None, _stab(0.75, 0.45, 0.125, 0.03, [0.6, 0.7], [0.3, 0.35]))},
            ("conveying", "pvf"): {"conveying": pvf}, ("conveying", "dvf"): {"conveying": dvf},
            "conv_learned": {"conveying": ql},
            **{k: {"success": v, "greedy_success": greedy[k]} for k, v in local.items()}}


HAND = Budget("hand", 7, 9, 2, 4, 2)


def test_aggregate_results_counts_what_each_controller_did():
    agg = aggregate_results(hand_results(), HAND)
    # dynamic VF: 5 + 2 = 7 of 10; errors (5 x 0.25 + 2 x 0.5) / 7 = 2.25 / 7; durations (5 x 1 + 2 x 2) / 7 = 9 / 7
    assert agg["conveying"]["dynamic VF"] == {"n": 10, "success": 7,
                                              "crossing_error": pytest.approx(2.25 / 7, rel=1e-12),
                                              "duration": pytest.approx(9 / 7, rel=1e-12)}
    assert agg["conveying"]["static PVF"] == {"n": 10, "success": 0, "crossing_error": None, "duration": None}
    # Q(lambda): 9 of 10, each error 1.0 and duration 0.5
    assert agg["conveying"]["Q(lambda) + bias"] == {"n": 10, "success": 9, "crossing_error": 1.0, "duration": 0.5}
    # figure 12: Q(lambda)'s per-speed outcome; -50 mm/s: 1 of 2, crossings 8.5 and 11.0
    assert [o["conveyed"] for o in agg["per_speed"]] == [2, 2, 2, 2, 1]
    assert agg["per_speed"][-1] == {"vx0": -50.0, "n": 2, "conveyed": 1, "difference": -1, "outcomes": [8.5, 11.0]}
    # table 1: q 50, 75 -> 62.5 +/- 17.68 (12.5 sqrt 2), paper 63 -> -0.5; hysteretic 0 +/- 0 -> -19;
    # soan 100, 75 -> 87.5 +/- 17.68 -> +6.5
    t1 = {r["key"]: r for r in agg["table1"]}
    assert t1["q"]["runs"] == [50.0, 75.0] and t1["q"]["mean"] == 62.5 and t1["q"]["difference"] == -0.5
    assert t1["q"]["std"] == pytest.approx(12.5 * math.sqrt(2), rel=1e-15)
    assert (t1["hysteretic"]["mean"], t1["hysteretic"]["std"], t1["hysteretic"]["difference"]) == (0.0, 0.0, -19.0)
    assert t1["soan"]["mean"] == 87.5 and t1["soan"]["difference"] == 6.5
    # after learning: the greedy policies' medians, and the last (here all 4) learning episodes
    assert (t1["q"]["greedy_runs"], t1["q"]["greedy_median"]) == ([50.0, 100.0], 75.0)
    assert (t1["hysteretic"]["greedy_median"], t1["soan"]["greedy_median"]) == (0.0, 75.0)
    assert t1["q"]["last_runs"] == [50.0, 75.0] and t1["q"]["last_median"] == 62.5
    # figure 11: Q-learning's settling within rho 0.45 - 0.2 = 0.25 s; range 0.125 - 0.1 = 0.025 mm
    assert agg["stabilization_vs_paper"] == {"settling_difference": pytest.approx(0.25, rel=1e-12),
                                             "range_difference": pytest.approx(0.025, rel=1e-12)}
    assert agg["stabilization"]["dynamic VF"]["settling_time"] == 0.39


def test_rendered_tables_show_the_aggregated_numbers():
    text = render_tables(aggregate_results(hand_results(), HAND), HAND)
    for line in (
        # stabilization rows: metrics as they are, inf as "never", training episodes for the learner only
        "| static PVF | never | 1.25 | 0.750 | 1.000 | never, never | 0.50, never | no | - |",
        "| dynamic VF | 0.39 | 0.25 | 0.000 | 0.000 | 0.16, 0.17 | 0.10, 0.12 | no | - |",
        "| Q-learning | 0.75 | 0.45 | 0.125 | 0.030 | 0.60, 0.70 | 0.30, 0.35 | no | 7 |",
        # conveying: 2.25 / 7 = 0.321 mm, 9 / 7 = 1.29 s
        "| static PVF | 0/10 | - | - | - |",
        "| dynamic VF | 7/10 | 0.321 | 1.29 | - |",
        "| Q(lambda) + bias | 9/10 | 1.000 | 0.50 | 9 |",
        # local learners: mean, std, runs
        "| Q-learning | 62.5 % | 17.7 % | 50.0, 75.0 | 62.5 % | 75.0 % | 4 |",
        "| Hysteretic Q-learning | 0.0 % | 0.0 % | 0.0, 0.0 | 0.0 % | 0.0 % | 4 |",
        "| SOaN | 87.5 % | 17.7 % | 100.0, 75.0 | 87.5 % | 75.0 % | 4 |",
        "| table 1, after learning: SOaN, final greedy policy (100 fixed starts) | not measured (figure 15d: the "
        "last 100 learning episodes all successful, SOaN) | 75.0 % median of runs (100, 50) | - |",
        # paper vs ours
        "| figure 11: time to regulate (s), Q-learning, 7 trials | about 0.2 | 0.45 (within +/- 0.5 mm), "
        "0.75 (within +/- 0.1 mm) | 0.25 |",
        "| figure 11: oscillation range (mm) | 0.1 | 0.125 | 0.025 |",
        "| figure 11: hold offset, mean y - y_g in absolute value (mm) | 0 (held at 9.5 mm) | 0.030 | - |",
        "| figure 11: pushes at 2 and 4 s | quickly rejected | recovery within +/- 0.5 mm: 0.30, 0.35 s; within "
        "+/- 0.1 mm: 0.60, 0.70 s | - |",
        "| figure 12: vx0 = -10 mm/s, Q(lambda) 9 trials | conveyed near the target (7.5 mm) | 2/2 conveyed; "
        "crossing x: 8.50, 8.50 | +0 runs |",
        "| figure 12: vx0 = -50 mm/s, Q(lambda) 9 trials | conveyed near the target (7.5 mm) | 1/2 conveyed; "
        "crossing x: 8.50, 11.00 | -1 runs |",
        "| table 1: Q-learning | 63 +/- 24 % | 62.5 +/- 17.7 % | -0.5 points |",
        "| table 1: Hysteretic Q-learning | 19 +/- 31 % | 0.0 +/- 0.0 % | -19.0 points |",
        "| table 1: SOaN | 81 +/- 6 % | 87.5 +/- 17.7 % | +6.5 points |",
    ):
        assert line in text.splitlines(), line


def test_rendered_tables_undefined_values():
    res = hand_results()
    # the learner never regulates and leaves the strip; one local run only (std undefined); exits named
    res["stab_learned"] = {"fig11": (None, _stab(INF, INF, 9.0, 3.0, [INF, INF], [INF, INF], left=True))}
    res["conv_learned"]["conveying"][(-10.0, 1)] = (None, _conv(False, exit="time limit"))
    one = Budget("one", 7, 9, 1, 4, 2)
    text = render_tables(aggregate_results(res, one), one).splitlines()
    assert "| Q-learning | never | never | 9.000 | 3.000 | never, never | never, never | yes | 7 |" in text
    assert any(s.startswith("| figure 11: time to regulate") and s.endswith("| not regulated |") for s in text)
    assert "| figure 11: oscillation range (mm) | 0.1 | 9.000 | left the strip |" in text
    assert any("1/2 conveyed; crossing x: 8.50, time limit | -1 runs |" in s for s in text)
    # one run: 2/4 = 50 % with no std ("-"), and the paper-vs-ours line says so
    assert "| Q-learning | 50.0 % | - | 50.0 | 50.0 % | 50.0 % | 4 |" in text
    assert "| table 1: Q-learning | 63 +/- 24 % | 50.0 % (one run: no std) | -13.0 points |" in text


def test_rendered_table1_shows_the_rows():
    rows = [{"algorithm": "Q-learning", "key": "q", "runs": [50.0, 75.0, 25.0], "mean": 50.0, "std": 25.0,
             "paper_mean": 63.0, "paper_std": 24.0, "difference": -13.0},
            {"algorithm": "SOaN", "key": "soan", "runs": [81.25], "mean": 81.25, "std": None,
             "paper_mean": 81.0, "paper_std": 6.0, "difference": 0.25}]
    text = render_table1(rows, runs=3, episodes=4, seed=7, wall=1.25, jobs=2).splitlines()
    assert text[0] == "# Table 1: fully decentralized conveying (3 runs x 4 episodes, seed 7)"
    assert "| Q-learning | 50.0 % | 25.0 % | 63 % | 24 % | -13.0 | 50.0, 75.0, 25.0 |" in text
    # 81.25 shows as 81.2 (round half to even), the undefined std as "-"
    assert "| SOaN | 81.2 % | - | 81 % | 6 % | +0.2 | 81.2 |" in text
    assert text[-1] == "Wall time 1.2 s on 2 process(es)."
