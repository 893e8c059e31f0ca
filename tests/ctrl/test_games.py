"""The cooperative-games bench: the games' values by hand, determinism, what the learners' names claim, the command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from airjet_ctrl.errors import InputError
from airjet_ctrl.games import BENCH_LEARNERS, GAMES, PROTOCOL, TERMINAL, matrix_game, play_game

ROOT = Path(__file__).resolve().parents[2]


def test_the_games_optimal_values_by_hand():
    g = PROTOCOL.gamma
    assert GAMES["climbing"].optimal_value(g) == 11.0
    assert GAMES["climbing-partially-stochastic"].optimal_value(g) == 11.0   # (b, b) pays 7 on average
    assert GAMES["climbing-fully-stochastic"].optimal_value(g) == 11.0      # (a, a): 10 or 12
    assert GAMES["penalty-100"].optimal_value(g) == 10.0
    assert GAMES["boutilier-100"].optimal_value(g) == pytest.approx(0.9 * 10.0)
    assert GAMES["boutilier-stochastic"].optimal_value(g) == pytest.approx(0.9 * 10.0)  # the safe branch: 0.9 * 5
    assert GAMES["chain-late-noise"].optimal_value(g) == pytest.approx(0.81 * 11.0)
    b = GAMES["boutilier-10"]
    safe = np.array([1, 0, 0])  # agent 1 takes b in s1
    assert b.policy_value(safe, safe, g) == pytest.approx(0.9 * 5.0)
    mismatch = (np.array([0, 0, 0]), np.array([0, 1, 0]))   # the risky branch, then (a, b): k = -10
    assert b.policy_value(*mismatch, g) == pytest.approx(-9.0)


def test_outcomes_are_drawn_with_their_probabilities():
    game = GAMES["climbing-fully-stochastic"]
    u = np.random.default_rng(0).random(20000)
    n = len(u)
    r, s2 = game.sample(np.zeros(n, np.int64), np.zeros(n, np.int64), np.ones(n, np.int64), u)
    assert (s2 == TERMINAL).all() and set(np.unique(r)) == {5.0, -65.0}
    assert abs(np.mean(r == 5.0) - 0.5) < 0.02
    with pytest.raises(InputError, match="summing to 1"):
        from airjet_ctrl.games import TeamGame

        TeamGame("bad", 1, {(0, a, b): ((0.5, 1.0, TERMINAL),) for a in range(3) for b in range(3)})
    assert matrix_game("m", [[1, 2, 3]] * 3).optimal_value(0.9) == 3.0


def test_a_runs_result_does_not_depend_on_the_runs_played_beside_it():
    make = BENCH_LEARNERS["soan-farsighted-swing"]
    from dataclasses import replace

    p = replace(PROTOCOL, episodes=300)
    alone = play_game(make, GAMES["boutilier-stochastic"], 2, 5, p, runs=np.array([3, 7]))
    together = play_game(make, GAMES["boutilier-stochastic"], 10, 5, p)
    assert np.array_equal(alone, together[[3, 7]])


def test_the_farsighted_frequency_sees_the_noise_of_a_later_state_where_the_myopic_one_does_not():
    """Boutilier's game with a noisy safe branch (12 or -2): bootstrapping from Qmax, the safe branch looks better
    (0.9 x 12) unless the frequency carries the later state's noise back to s1."""
    from dataclasses import replace

    p = replace(PROTOCOL, episodes=2000)
    game = GAMES["boutilier-stochastic"]
    far = play_game(BENCH_LEARNERS["soan-farsighted-optimistic"], game, 40, 1, p).mean()
    myopic = play_game(BENCH_LEARNERS["soan-myopic-optimistic"], game, 40, 1, p).mean()
    assert far >= 0.9 and myopic <= 0.1
    # and the averaging learner cannot find the climbing game's optimum
    assert play_game(BENCH_LEARNERS["q"], GAMES["climbing"], 40, 1, p).mean() <= 0.1


def test_the_games_command_writes_its_tables_and_the_docs_table(tmp_path):
    doc = tmp_path / "GAMES.md"
    doc.write_text("# Games\n\nprose\n<!-- games:begin -->\nold\n<!-- games:end -->\nmore prose\n")
    out = tmp_path / "g"
    cmd = [sys.executable, "-m", "co_sim.cli", "games", "--runs", "3", "--episodes", "20", "--learners", "q",
           "soan-swing", "--games", "climbing", "chain", "--jobs", "1", "--quiet", "--out", str(out)]
    p = subprocess.run([*cmd, "--doc", str(doc)], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    text = doc.read_text()
    assert text.startswith("# Games\n\nprose\n<!-- games:begin -->\nRuns per cell: 3") and "old" not in text
    assert text.endswith("<!-- games:end -->\nmore prose\n") and "| soan-swing |" in text
    rows = (out / "games.csv").read_text().splitlines()
    assert rows[0] == "learner,game,family,runs,optimal_runs,optimal_pct" and len(rows) == 1 + 4
    # the same command gives the same table (a run draws from its own key)
    again = subprocess.run([*cmd[:-1], str(tmp_path / "g2")], cwd=ROOT, capture_output=True, text=True)
    assert again.returncode == 0 and (tmp_path / "g2" / "games.md").read_text() == (out / "games.md").read_text()
    # a doc without its markers is refused before anything runs or is written
    bad = tmp_path / "bad.md"
    bad.write_text("no markers\n")
    p = subprocess.run([*cmd[:-1], str(tmp_path / "never"), "--doc", str(bad)], cwd=ROOT, capture_output=True,
                       text=True)
    assert p.returncode == 2 and "--doc" in p.stderr and "games:begin" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and not (tmp_path / "never").exists()


@pytest.mark.parametrize("game", ["climbing", "penalty-100", "penalty-25", "boutilier-10", "boutilier-100", "chain",
                                  "climbing-partially-stochastic", "boutilier-stochastic", "chain-late-noise"])
def test_the_default_soan_finds_the_optimum_of_every_deterministic_and_partially_stochastic_game(game):
    """Learnability: 100 runs at the bench's protocol (docs/GAMES.md has 200); the target is 95 % on each."""
    from airjet_ctrl.games import DETERMINISTIC, PARTIALLY_STOCHASTIC

    assert set(DETERMINISTIC) | set(PARTIALLY_STOCHASTIC) == {"climbing", "penalty-100", "penalty-25", "boutilier-10",
                                                               "boutilier-100", "chain",
                                                               "climbing-partially-stochastic", "boutilier-stochastic",
                                                               "chain-late-noise"}
    assert play_game(BENCH_LEARNERS["soan"], GAMES[game], 100, 1).mean() >= 0.95
