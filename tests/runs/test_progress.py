"""Progress bars: a rate and an ETA on a terminal, nothing in a pipe or with --quiet, on every long command."""

from __future__ import annotations

import io
import re
import sys

import pytest

from co_sim.cli import build_parser
from co_sim.runs.progress import progress_bar, shows_progress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_bar_on_a_terminal_shows_a_rate_and_an_eta(monkeypatch):
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    assert shows_progress() and not shows_progress(False)
    with progress_bar(4, "runs", "run") as bar:
        for _ in range(4):
            bar.update(1)
    text = term.getvalue()
    assert "runs: 100%" in text and "4/4" in text
    assert re.search(r"run/s\]|s/run\]", text), text  # the rate
    assert re.search(r"\[\d\d:\d\d<\d\d:\d\d", text), text  # elapsed < remaining


def test_no_bar_in_a_pipe_or_when_quiet(monkeypatch):
    pipe = io.StringIO()
    monkeypatch.setattr(sys, "stderr", pipe)
    with progress_bar(3, "runs", "run") as bar:
        bar.update(3)
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    with progress_bar(3, "runs", "run", enabled=False) as bar:
        bar.update(3)
    assert pipe.getvalue() == "" and term.getvalue() == ""


@pytest.mark.parametrize("command", [
    ["compare", "--out", "o"], ["reproduce", "--out", "o"], ["readings", "--out", "o"],
    ["sweep", "f.toml", "--out", "o"], ["table1", "--out", "o"], ["train", "--task", "stabilization", "--out", "o"],
    ["animate", "run"],
])
def test_every_long_command_takes_quiet(command):
    parser = build_parser()
    assert parser.parse_args(command).quiet is False
    assert parser.parse_args([*command, "--quiet"]).quiet is True
    assert parser.parse_args([*command[:1], *command[1:], "--no-progress"]).quiet is True  # the older spelling


def test_train_draws_its_bar_on_a_terminal_only(tmp_path, monkeypatch):
    from co_sim.cli import main

    for quiet, out in ((False, "a"), (True, "b")):
        term = _Terminal()
        monkeypatch.setattr(sys, "stderr", term)
        args = ["train", "--task", "stabilization", "--trials", "2", "--out", str(tmp_path / out)]
        assert main(args + (["--quiet"] if quiet else [])) == 0
        if quiet:
            assert term.getvalue() == ""
        else:
            assert "stabilization q: 100%" in term.getvalue() and "2/2" in term.getvalue()


def test_animate_and_sweep_draw_their_bars_on_a_terminal(tmp_path, monkeypatch):
    from co_sim.cli import main

    term = _Terminal()
    assert main(["simulate", "--task", "stabilization", "--controller", "pvf", "--duration", "0.2", "--out",
                 str(tmp_path / "run")]) == 0
    monkeypatch.setattr(sys, "stderr", term)
    assert main(["animate", str(tmp_path / "run"), "--out", str(tmp_path / "a.gif")]) == 0
    assert "animate a.gif: 100%" in term.getvalue() and "6/6" in term.getvalue()
    cfg = tmp_path / "s.toml"
    cfg.write_text('[sweep]\ntask = "stabilization"\ncontroller = "pvf"\nseed = [1, 2]\n')
    assert main(["sweep", str(cfg), "--jobs", "1", "--out", str(tmp_path / "sw")]) == 0
    assert "sweep runs: 100%" in term.getvalue() and "2/2" in term.getvalue()
