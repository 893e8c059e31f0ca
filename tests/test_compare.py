"""``airjet compare``: a tiny-budget run writes every table and figure, with finite numbers, reproducibly."""

from __future__ import annotations

import json
import math
import re

from co_sim.compare import TINY, compare


def test_tiny_compare_writes_the_report_and_is_reproducible(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    compare(a, TINY, jobs=2, seed=3)
    compare(b, TINY, jobs=2, seed=3)
    report = (a / "REPORT.md").read_text()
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
    # every number in the tables is finite ("never" stands for an infinite time)
    tables = (a / "tables.md").read_text()
    numbers = [float(x) for x in re.findall(r"(?<![\w.])[-+]?\d+\.\d+", tables)]
    assert numbers and all(math.isfinite(x) for x in numbers)
    # two runs with the same arguments give byte-identical tables
    assert (a / "tables.md").read_bytes() == (b / "tables.md").read_bytes()
    summary = json.loads((a / "summary.json").read_text())
    assert summary["budget"] == "tiny" and set(summary["conveying_local"]) == {"q", "hysteretic", "soan"}


def test_cli_compare_refuses_to_overwrite(tmp_path, capsys):
    from co_sim.cli import main

    (tmp_path / "REPORT.md").write_text("mine")
    assert main(["compare", "--out", str(tmp_path)]) == 2
    assert "REPORT.md exists" in capsys.readouterr().err
    assert (tmp_path / "REPORT.md").read_text() == "mine"
