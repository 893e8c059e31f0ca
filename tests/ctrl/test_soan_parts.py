"""SOaN's parts, distributed Q-learning and recursive FMQ: hand-computed values and the properties their names claim."""

import numpy as np
import pytest

from airjet_ctrl.errors import InputError
from airjet_ctrl.learners import DistributedQ, LearnerConfig, RecursiveFMQ, SOaN, SOaNRule

CFG = LearnerConfig(alpha=0.1, gamma=0.9, epsilon=0.0)
ONE = np.zeros(1, np.int64)


def chain(rule: dict, n_agents: int, last_reward, episodes: int = 3000, eps: float = 0.05, seed: int = 0):
    """A two-step chain s0 -> s1 -> end, two actions; reward 0 on the first step and ``last_reward(actions, rng)``
    on the last; every agent explores with ``eps``.  Returns agent 0's F(s0, 0) and F(s1, 0)."""
    rng = np.random.default_rng(seed)
    L = SOaN(n_agents, 2, 2, CFG, alpha_f=0.05, **rule)
    for _ in range(episodes):
        s0, s1 = np.zeros(n_agents, np.int64), np.ones(n_agents, np.int64)
        a, _ = L.choose(s0, rng, eps)
        L.update(s0, a, 0.0, s1, CFG.gamma, False)
        a, _ = L.choose(s1, rng, eps)
        L.update(s1, a, last_reward(a, rng), s1, 0.0, True)
    return float(L.F[0, 0, 0]), float(L.F[0, 1, 0])


TODAY = {"frequency": "myopic", "evaluation": "interpolate"}  # the earlier reading (swung target)
FARSIGHTED = {"frequency": "farsighted", "target": "optimistic", "evaluation": "interpolate"}


def test_a_lone_agent_on_a_deterministic_chain_keeps_every_frequency_at_1():
    for rule in (TODAY, FARSIGHTED, {"frequency": "farsighted"}, {**TODAY, "target": "optimistic"}, {}):
        assert chain(rule, 1, lambda a, rng: 10.0 if a[0] == 0 else 1.0) == (1.0, 1.0), rule


def test_on_a_deterministic_cooperative_chain_the_farsighted_frequency_stays_with_the_later_pair():
    """The reward depends on both agents matching; the teammate explores 5 % of the time.  The later pair's F
    stays near 1 under every rule; the earlier pair's collapses under the myopic rule on swung targets (each drift
    of E(s1) reads as a miss) and stays with the later pair's under the farsighted rule."""
    match = lambda a, rng: 10.0 if (a == 0).all() else 0.0  # noqa: E731
    f0_today, f1_today = chain(TODAY, 2, match)
    f0_far, f1_far = chain(FARSIGHTED, 2, match)
    assert f1_today > 0.95 and f1_far > 0.95
    assert f0_today < 0.05
    assert f0_far > 0.9 and abs(f0_far - f1_far) < 0.06


def test_with_noise_only_at_the_later_state_the_earlier_frequency_tends_to_the_later_one():
    noisy = lambda a, rng: (10.0 if rng.random() < 0.5 else 0.0) if a[0] == 0 else 1.0  # noqa: E731
    f0, f1 = chain(FARSIGHTED, 1, noisy)
    assert 0.35 < f1 < 0.65 and abs(f0 - f1) < 0.05
    # the myopic frequency of the same optimistic targets never sees the later noise
    assert chain({**FARSIGHTED, "frequency": "myopic"}, 1, noisy)[0] == 1.0


def test_the_farsighted_step_by_hand():
    cfg = LearnerConfig(alpha=0.5, gamma=0.5, epsilon=0.0)
    L = SOaN(1, 2, 2, cfg, alpha_f=0.5, frequency="farsighted", target="optimistic")
    s0, s1 = np.zeros(1, np.int64), np.ones(1, np.int64)
    L.F[0, 1] = [0.4, 0.2]
    L.Qmax[0, 1] = [2.0, 1.0]
    L.visited[0, 1] = True
    L.last_greedy[0, 1] = 0
    L.update(s0, np.zeros(1, np.int64), 1.0, s1, 0.5, False)   # first visit: a hit; F -> F(s1, a* = 0) = 0.4
    assert L.Qmax[0, 0, 0] == 1.0 + 0.5 * 2.0 and L.F[0, 0, 0] == pytest.approx(1.0 + 0.5 * (0.4 - 1.0))
    L.update(s0, np.zeros(1, np.int64), 0.0, s1, 0.5, False)   # target 1 < Qmax 2: a miss, F -> 0
    assert L.F[0, 0, 0] == pytest.approx(0.7 * 0.5)
    L.update(s0, np.zeros(1, np.int64), 5.0, s1, 0.5, True)    # terminal hit (a new maximum): F -> 1
    assert L.Qmax[0, 0, 0] == 5.0 and L.F[0, 0, 0] == pytest.approx(0.35 + 0.5 * (1.0 - 0.35))


def test_restart_sets_f_to_1_on_a_new_maximum_and_nowhere_else():
    cfg = LearnerConfig(alpha=0.5, gamma=0.0, epsilon=0.0)
    L = SOaN(1, 1, 2, cfg, alpha_f=0.25, new_max="restart")
    a0 = np.zeros(1, np.int64)
    f = []
    for r in (4.0, 0.0, 0.0, 4.0, 6.0, 6.0, 1.0):  # first visit, miss, miss, hit, new max, hit, miss
        L.update(ONE, a0, r, ONE, 0.0, True)
        f.append(float(L.F[0, 0, 0]))
    assert f == pytest.approx([1.0, 0.75, 0.5625, 0.5625 + 0.25 * 0.4375, 1.0, 1.0, 0.75])
    # the same without restart: the new maximum counts as one more hit
    H = SOaN(1, 1, 2, cfg, alpha_f=0.25)
    for r in (4.0, 0.0, 0.0, 4.0, 6.0):
        H.update(ONE, a0, r, ONE, 0.0, True)
    assert float(H.F[0, 0, 0]) < 1.0


def test_the_swing_evaluation_is_optimistic_above_its_threshold_and_neutral_below():
    cfg = LearnerConfig(alpha=0.5, gamma=0.0, epsilon=0.0)
    L = SOaN(1, 1, 2, cfg, alpha_f=0.25, evaluation="swing", swing_threshold=0.7)
    a0 = np.zeros(1, np.int64)
    L.update(ONE, a0, 4.0, ONE, 0.0, True)   # F 1: E = Qmax = 4
    assert L.E[0, 0, 0] == 4.0
    L.update(ONE, a0, 0.0, ONE, 0.0, True)   # F 0.75 >= 0.7: still Qmax
    assert L.E[0, 0, 0] == 4.0
    L.update(ONE, a0, 0.0, ONE, 0.0, True)   # F 0.5625 < 0.7: Q = 0.5
    assert L.E[0, 0, 0] == L.Q[0, 0, 0] == 0.5


def test_an_options_transition_counts_as_the_rule_says():
    cfg = LearnerConfig(alpha=0.5, gamma=0.0, epsilon=0.0)
    a0 = np.zeros(1, np.int64)
    for option_rule, f_after, qmax_after in (("count", 0.75, 4.0), ("skip-frequency", 1.0, 4.0),
                                            ("neutral", 1.0, 4.0)):
        L = SOaN(1, 1, 2, cfg, alpha_f=0.25, option=option_rule)
        L.update(ONE, a0, 4.0, ONE, 0.0, True)                              # a plain transition
        L.update(ONE, a0, 0.0, ONE, 0.0, True, option=np.array([True]))    # an option's, a miss
        assert (float(L.F[0, 0, 0]), float(L.Qmax[0, 0, 0])) == (f_after, qmax_after), option_rule
        L.update(ONE, a0, 9.0, ONE, 0.0, True, option=np.array([True]))    # an option's, a new maximum
        assert float(L.Qmax[0, 0, 0]) == (4.0 if option_rule == "neutral" else 9.0), option_rule
        q = 0.5 * 4.0
        q += 0.5 * (0.0 - q)
        q += 0.5 * (9.0 - q)
        assert L.Q[0, 0, 0] == pytest.approx(q)  # Q learns in every case


def test_qmax_from_the_initial_values_is_never_below_q():
    """With the first target as Qmax (the earlier reading), a first bad outcome leaves Qmax below Q; from q0 it
    cannot: the optimistic estimate bounds the neutral one."""
    cfg = LearnerConfig(alpha=0.1, gamma=0.9, epsilon=0.0)
    rng = np.random.default_rng(3)
    first, q0 = SOaN(4, 5, 3, cfg, target="optimistic"), SOaN(4, 5, 3, cfg, target="optimistic", qmax_init="q0")
    below = 0
    for _ in range(500):
        s, s2, a = rng.integers(0, 5, 4), rng.integers(0, 5, 4), rng.integers(0, 3, 4)
        r, term = rng.choice([-3.0, 0.0, 1.0], 4), rng.random(4) < 0.2
        first.update(s, a, r, s2, 0.9, term)
        q0.update(s, a, r, s2, 0.9, term)
        assert (q0.Qmax >= q0.Q - 1e-12).all()
        below += int((first.Qmax < first.Q - 1e-9).any())
    assert below > 10


def test_distributed_q_never_lowers_a_value_and_changes_its_policy_only_when_the_maximum_rises():
    cfg = LearnerConfig(alpha=0.1, gamma=0.9, epsilon=0.0)
    L = DistributedQ(3, 4, 3, cfg, q0=-10.0)
    rng = np.random.default_rng(0)
    for _ in range(3000):
        s, s2, a = rng.integers(0, 4, 3), rng.integers(0, 4, 3), rng.integers(0, 3, 3)
        before, pol, best = L.Q.copy(), L.policy.copy(), L.Q.max(axis=2)
        L.update(s, a, rng.normal(size=3), s2, 0.9, rng.random(3) < 0.3)
        assert (L.Q >= before).all()
        rose = L.Q.max(axis=2) > best
        assert np.array_equal(L.policy != pol, rose & (L.policy != pol))   # changes only where the max rose
        for i in np.flatnonzero(rose.any(axis=1)):
            assert L.policy[i, s[i]] == a[i]
    # the greedy action is the policy's, not the argmax of tied values
    L.Q[0, 0] = [5.0, 5.0, 5.0]
    L.policy[0, 0] = 2
    assert DistributedQ.greedy(L, np.zeros(3, np.int64))[0] == 2


def test_recursive_fmq_by_hand_on_a_matrix_game():
    cfg = LearnerConfig(alpha=0.5, gamma=0.0, epsilon=0.0)
    L = RecursiveFMQ(1, 1, 3, cfg, alpha_f=0.5)
    a0 = np.zeros(1, np.int64)
    for r, (q, qmax, f) in zip((2.0, 0.0, 2.0, 4.0), ((1.0, 2.0, 1.0), (0.5, 2.0, 0.5), (1.25, 2.0, 0.75),
                                                      (2.625, 4.0, 1.0))):
        L.update(ONE, a0, r, ONE, 0.0, True)
        assert (L.Q[0, 0, 0], L.Qmax[0, 0, 0], L.F[0, 0, 0]) == pytest.approx((q, qmax, f))
        assert L.E[0, 0, 0] == pytest.approx(f * qmax + (1 - f) * q)


def test_the_rule_round_trips_through_its_array_and_reads_the_earlier_four_values():
    rule = SOaNRule(alpha_f=0.2, frequency="farsighted", target="optimistic", new_max="restart", evaluation="swing",
                    swing_threshold=0.3, option="neutral", f0=0.5, qmax_init="q0", tol=1e-4, alpha_max=0.5)
    assert SOaNRule.from_array(rule.to_array()) == rule
    earlier = SOaNRule(alpha_f=0.05, frequency="myopic", evaluation="interpolate")  # what earlier files learned with
    assert SOaNRule.from_array([0.05, 1.0, 1e-6, 1.0]) == earlier
    assert SOaNRule.from_array([0.05, 1.0, 1e-6, 0.0]).target == "optimistic"
    L = SOaN(2, 3, 3, CFG, rule=rule)
    M = SOaN(2, 3, 3, CFG)
    M.load_state_dict(L.state_dict())
    assert M.rule == rule
    with pytest.raises(InputError, match="frequency = 'far'"):
        SOaNRule(frequency="far")
    with pytest.raises(InputError, match="f0"):
        SOaNRule(f0=2.0)
    with pytest.raises(InputError, match="parts are"):
        SOaN(1, 1, 2, CFG, farsighted=True)
    with pytest.raises(InputError, match="index 7"):
        SOaNRule.from_array([0.05, 1.0, 1e-6, 1.0, 7, 0, 0, 0.5, 0, 1.0, 0])
