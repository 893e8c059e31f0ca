"""Fully decentralized control: local observations, options (eqs. 14-17), hysteretic Q-learning, SOaN, matrix games."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT

from airjet_ctrl import Layout
from airjet_ctrl.learners import HystereticQ, LearnerConfig, QLearners, SOaN
from airjet_ctrl.local import N_LOCAL_OBS, OptionsController, local_observations


def test_local_observation_bits_on_the_surface():
    lay = Layout.from_json(ROOT / "fmu_build" / "layouts" / "surface.json")
    (i,) = np.flatnonzero(np.all(lay.nozzle_xy == (6.75, 6.75), axis=1))  # view: detectors 43..47
    det = np.zeros(lay.n_detectors, bool)
    assert local_observations(det, lay.view)[i] == 0  # nothing covered: the non-controlled observation
    det[[44 - 1, 46 - 1]] = True  # the 2nd and 4th of its view
    assert local_observations(det, lay.view)[i] == 0b01010
    # a nozzle at the border has missing detectors, which read 0
    (j,) = np.flatnonzero(np.all(lay.nozzle_xy == (0.75, 2.25), axis=1))
    # y-jet in cell (0, 1): its view is rows -1 .. 3 of column 0, row -1 is off the surface
    assert lay.view[j, 0] == -1 and local_observations(np.ones(lay.n_detectors, bool), lay.view)[j] == 0b11110


class Recording(QLearners):
    """Q-learning that logs every update (state, action, return, next state, discount, terminal, mask)."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.calls = []
        self.options = []

    def update(self, s, a, r, s_next, discount, terminal, next_explored=None, mask=None, agents=None, option=None):
        n = len(s)
        rows = np.flatnonzero(np.ones(n, bool) if mask is None else mask)
        self.calls.append([(int(s[k]), int(a[k]), float(np.broadcast_to(r, (n,))[k]), int(s_next[k]),
                            float(np.broadcast_to(discount, (n,))[k]), bool(np.broadcast_to(terminal, (n,))[k]))
                           for k in rows])
        self.options.append(None if option is None else [bool(option[k]) for k in rows])
        return super().update(s, a, r, s_next, discount, terminal, next_explored, mask, agents)


def one_nozzle():
    return Layout("one", (0, 10, 0, 10), np.array([[5.0, 5.0]]), np.array([0]), np.zeros((5, 2)),
                  np.array([[0, 1, 2, 3, 4]]))


def bits(*on):
    d = np.zeros(5, bool)
    d[list(on)] = True
    return d


def test_options_eqs_14_to_17_on_a_hand_made_sequence():
    """Controlled, controlled, non-controlled twice, controlled again, then the end of the episode."""
    cfg = LearnerConfig(alpha=0.5, gamma=0.9, epsilon=0.0)
    L = Recording(1, N_LOCAL_OBS, 3, cfg)
    L.Q[0, 3] = [0.0, 0.0, 2.0]   # in observation 3 (detectors 0 and 1) the greedy action is 2 (valve +1)
    L.Q[0, 4] = [1.0, 0.0, 0.0]   # in observation 4 (detector 2) it is 0 (valve -1)
    ctl = OptionsController(L, one_nozzle())
    ctl.reset(np.random.default_rng(0))
    seq = [(bits(0, 1), 0.5), (bits(0, 1), 1.0), (bits(), 2.0), (bits(), 4.0), (bits(2), 8.0)]
    valves = []
    for (det, _), (det_next, r) in zip(seq, seq[1:]):
        valves.append(int(ctl.act(det)[0]))
        ctl.learn(r, det_next, False, False)
    valves.append(int(ctl.act(bits(2))[0]))
    # the agent acts greedily where controlled and keeps its valve closed where not
    assert valves == [1, 1, 0, 0, -1]
    calls = [c for c in L.calls if c]
    # eq. (14): controlled -> controlled, plain transition (3, a=2) -> 3, reward 1.0, discount gamma
    assert calls[0] == [(3, 2, 1.0, 3, 0.9, False)]
    # eqs. (15)-(16): no update while the option runs; eq. (17): one update of (3, 2) with
    # r_bar = 2 + 0.9 * 4 + 0.81 * 8 = 12.08 and gamma_bar = 0.9^3, bootstrapping from observation 4
    assert len(calls) == 2
    s, a, r, s2, g, term = calls[1][0]
    assert (s, a, s2, term) == (3, 2, 4, False)
    assert r == pytest.approx(2.0 + 0.9 * 4.0 + 0.81 * 8.0) and g == pytest.approx(0.9 ** 3)
    # the Q values, by hand: first update Q(3,2) = 2 + 0.5 (1 + 0.9 * 2 - 2) = 2.4
    q32 = 2.0 + 0.5 * (1.0 + 0.9 * 2.0 - 2.0)
    q32 += 0.5 * (12.08 + 0.729 * 1.0 - q32)
    assert L.Q[0, 3, 2] == pytest.approx(q32)
    # the episode ends (terminal) from a controlled observation: a terminal update of (4, 0)
    ctl.learn(-3.0, bits(2), True, False)
    assert L.calls[-1] == [(4, 0, -3.0, 4, 0.9, True)]


def test_options_terminal_inside_an_option_delivers_its_return():
    cfg = LearnerConfig(alpha=1.0, gamma=0.5, epsilon=0.0)
    L = Recording(1, N_LOCAL_OBS, 3, cfg)
    ctl = OptionsController(L, one_nozzle())
    ctl.reset(np.random.default_rng(0))
    ctl.act(bits(4))
    ctl.learn(1.0, bits(), False, False)   # opens the option: r_bar = 1, gamma_bar = 0.5
    ctl.act(bits())
    ctl.learn(-3.0, bits(), True, False)   # the part leaves the surface while non-controlled
    (call,) = [c for c in L.calls if c]
    s, a, r, s2, g, term = call[0]
    assert s == 16 and term and r == pytest.approx(1.0 + 0.5 * -3.0)


def test_hysteretic_rates_and_beta_equal_alpha_is_q_learning():
    cfg = LearnerConfig(alpha=0.1)
    h = HystereticQ(2, 1, 2, cfg, beta=0.01)
    s = np.zeros(2, np.int64)
    h.update(s, np.array([0, 1]), np.array([1.0, -1.0]), s, 0.0, True)
    assert h.Q[0, 0, 0] == pytest.approx(0.1) and h.Q[1, 0, 1] == pytest.approx(-0.01)
    rng = np.random.default_rng(0)
    a, b = HystereticQ(3, 4, 3, cfg, beta=0.1), QLearners(3, 4, 3, cfg)
    for _ in range(200):
        st, s2 = rng.integers(0, 4, (2, 3))
        act, r = rng.integers(0, 3, 3), rng.normal(size=3)
        a.update(st, act, r, s2, 0.9, False)
        b.update(st, act, r, s2, 0.9, False)
    assert np.array_equal(a.Q, b.Q)
    with pytest.raises(ValueError, match="beta"):
        HystereticQ(1, 1, 1, cfg, beta=0.5)


def test_soan_rules_by_hand():
    cfg = LearnerConfig(alpha=0.5, gamma=0.0, epsilon=0.0)
    L = SOaN(1, 1, 2, cfg, alpha_f=0.25, frequency="myopic", evaluation="interpolate")  # the earlier reading
    s = np.zeros(1, np.int64)
    a0 = np.zeros(1, np.int64)
    L.update(s, a0, 4.0, s, 0.0, True)        # first visit: Qmax = 4, F stays 1, Q = 2
    assert (L.Qmax[0, 0, 0], L.F[0, 0, 0], L.Q[0, 0, 0]) == (4.0, 1.0, 2.0)
    L.update(s, a0, 0.0, s, 0.0, True)        # a miss: Qmax stays 4, F = 0.75, Q = 1
    assert (L.Qmax[0, 0, 0], L.F[0, 0, 0], L.Q[0, 0, 0]) == (4.0, 0.75, 1.0)
    assert L.values(s)[0, 0] == pytest.approx(0.75 * 4 + 0.25 * 1)
    L.update(s, a0, 6.0, s, 0.0, True)        # raised: Qmax = 6, the hit counts (F = 0.8125)
    assert (L.Qmax[0, 0, 0], L.F[0, 0, 0]) == (6.0, 0.8125)
    # policy selection: with both actions tied, the previous greedy action is kept
    T = SOaN(1, 1, 2, cfg)
    T.last_greedy[0, 0] = 1
    assert T.greedy(s)[0] == 1


def test_short_table1_end_to_end(tmp_path):
    from co_sim.cli import main

    assert main(["table1", "--runs", "2", "--episodes", "4", "--jobs", "2", "--eval-episodes", "3", "--no-progress",
                 "--out", str(tmp_path)]) == 0
    text = (tmp_path / "table1.md").read_text()
    assert "## After learning (3 fixed evaluation starts, the same for every run)" in text
    for label in ("Q-learning", "Hysteretic Q-learning", "SOaN", "63 %", "19 %", "81 %"):
        assert label in text
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [r["key"] for r in summary["table"]] == ["q", "hysteretic", "soan"]
    assert all(len(r["runs"]) == 2 and 0 <= r["mean"] <= 100 for r in summary["table"])
    assert (tmp_path / "figure15.png").stat().st_size > 20_000
    assert len((tmp_path / "table1.csv").read_text().splitlines()) == 1 + 3 * 2 * 4
