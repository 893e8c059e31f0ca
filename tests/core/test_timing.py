"""When an agent decides and when its command acts: the on-change decision rule and the command delay.

Tiers: hand-made sequences (the held decision's return, discount and updates), conformance with the
FMI master's timing (``co_sim.interop.export.SampledController``, whose loop ``native_trajectory.npz``
records), determinism (a batch under delay 1 equals its runs one at a time, for every learner and
decision rule), and the choices' round trips through policy files, sweeps and summaries.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from airjet_ctrl.controller import Controller
from airjet_ctrl.learners import HystereticQ, LearnerConfig, QLearners, SOaN
from airjet_ctrl.local import N_LOCAL_OBS, OptionsController
from airjet_ctrl.randomness import CounterStream, episode_key
from co_sim.core.batch import BatchSimulation
from co_sim.core.errors import InputError
from co_sim.core.master import Simulation
from co_sim.core.tasks import get_task
from co_sim.interop.export import SampledController
from tests.ctrl.test_decentralized import Recording, bits, one_nozzle


def test_on_change_holds_the_action_and_learns_the_held_decision_once():
    """Observation 3 for three periods, then 4: one decision, held, learned once with the three periods'
    return and discount; every-period learns three transitions 3 -> 3, 3 -> 3, 3 -> 4."""
    cfg = LearnerConfig(alpha=0.5, gamma=0.9, epsilon=0.0)
    seq = [(bits(0, 1), 1.0), (bits(0, 1), 2.0), (bits(0, 1), 4.0), (bits(2), 8.0)]
    calls = {}
    for rule in ("every-period", "on-change"):
        L = Recording(1, N_LOCAL_OBS, 3, cfg)
        L.Q[0, 3] = [0.0, 0.0, 2.0]
        L.Q[0, 4] = [1.0, 0.0, 0.0]
        ctl = OptionsController(L, one_nozzle(), decide=rule, diagnostics=True)
        ctl.reset(np.random.default_rng(0))
        valves = []
        for (det, _), (det_next, r) in zip(seq, seq[1:]):
            valves.append(int(ctl.act(det)[0]))
            L.Q[0, 3] = [5.0, 0.0, 0.0]  # the greedy action of observation 3 changes after the first period
            ctl.learn(r, det_next, False, False)
        calls[rule] = [c for c in L.calls if c]
        counts = ctl.take_counts(0)
        if rule == "every-period":
            assert valves == [1, -1, -1] and counts["decisions"] == 3
            assert [c[0][:2] for c in calls[rule]] == [(3, 2), (3, 0), (3, 0)]
            assert counts["self_transitions"] == 2 and counts["updates"] == 3
        else:
            assert valves == [1, 1, 1] and counts["decisions"] == 1  # held, although 3's greedy action changed
            ((s, a, r, s2, g, term),) = calls[rule][0]
            assert len(calls[rule]) == 1 and (s, a, s2, term) == (3, 2, 4, False)
            assert r == pytest.approx(2.0 + 0.9 * 4.0 + 0.81 * 8.0) and g == pytest.approx(0.9 ** 3)
            assert counts["self_transitions"] == 0 and counts["periods"] == 3
            assert L.options == [[False]]


def test_on_change_passes_through_a_non_controlled_observation_as_an_option():
    cfg = LearnerConfig(alpha=0.5, gamma=0.5, epsilon=0.0)
    L = Recording(1, N_LOCAL_OBS, 3, cfg)
    ctl = OptionsController(L, one_nozzle(), decide="on-change")
    ctl.reset(np.random.default_rng(0))
    for det, r, nxt in ((bits(4), 1.0, bits()), (bits(), 2.0, bits(4)), (bits(4), 4.0, bits(4))):
        ctl.act(det)
        ctl.learn(r, nxt, False, False)
    (first,) = [c for c in L.calls if c]
    s, a, r, s2, g, term = first[0]
    # 16 -> (non-controlled) -> 16: the observation changed twice, one update with the option's return
    assert (s, s2, term) == (16, 16, False) and r == pytest.approx(1.0 + 0.5 * 2.0) and g == pytest.approx(0.25)
    assert L.options == [[True]]


def test_greedy_on_change_holds_its_action_too():
    cfg = LearnerConfig(alpha=0.5, gamma=0.9, epsilon=0.0)
    L = QLearners(1, N_LOCAL_OBS, 3, cfg)
    L.Q[0, 3] = [0.0, 0.0, 2.0]
    ctl = OptionsController(L, one_nozzle(), decide="on-change", learning=False)
    ctl.reset(np.random.default_rng(0))
    assert int(ctl.act(bits(0, 1))[0]) == 1
    L.Q[0, 3] = [5.0, 0.0, 0.0]
    assert int(ctl.act(bits(0, 1))[0]) == 1        # unchanged observation: held
    assert int(ctl.act(bits(2))[0]) == 0           # observation 4: all zero values, ties (greedy draws)... decided
    assert int(ctl.act(bits(0, 1))[0]) == -1       # back to 3: a new decision on the new values
    with pytest.raises(InputError, match="decide"):
        OptionsController(L, one_nozzle(), decide="sometimes")


class Probe(Controller):
    """A controller whose command is a function of its observation: records the samples it was given."""

    observation = "detectors"

    def __init__(self, n_nozzles):
        self.n_nozzles = n_nozzles
        self.samples = []

    def reset(self, rng=None):
        self.samples = []

    def act(self, obs):
        self.samples.append(np.array(obs))
        v = np.zeros(self.n_nozzles, np.int8)
        v[: int(np.sum(obs)) % self.n_nozzles] = 1
        v[::7] = -1
        return v


def test_delay_1_applies_each_command_one_period_after_its_sample_as_the_fmi_master_does():
    task = get_task("conveying-local")
    with Simulation(task, command_delay=1) as sim:
        probe = Probe(sim.layout.n_nozzles)
        ep = sim.run(probe, rng=CounterStream(episode_key(4, 0)), record_sensors=True)
        n = len(ep.valves)
        assert len(probe.samples) == n - 1                         # the sample at t_0 is not taken
        assert not ep.valves[:2].any()                             # closed over periods 0 and 1
        for k in range(2, n):                                      # period k: the command of the sample at t_(k-1)
            assert np.array_equal(probe.samples[k - 1 - 1], ep.sensors[k - 1])
            assert np.array_equal(ep.valves[k], Probe(sim.layout.n_nozzles).act(ep.sensors[k - 1]))
    with Simulation(task) as sim:  # AirJet's loop with the controller run as a Jacobi master runs its FMU
        native = sim.run(SampledController(Probe(sim.layout.n_nozzles)), rng=CounterStream(episode_key(4, 0)))
    assert np.array_equal(native.valves, ep.valves) and np.array_equal(native.state, ep.state)
    with pytest.raises(InputError, match="command_delay = 3: expected 0 or 1 or 2"):
        Simulation(task, command_delay=3)
    with pytest.raises(InputError, match="command_delay = 2: expected 0 or 1"):
        BatchSimulation(task, 2, command_delay=2)  # the batched master takes the readings' 0 and 1


def test_delay_2_applies_each_command_two_periods_after_its_sample():
    """The single-run master's command_delay = 2 (a reward FMU's period: the per-cell learning loop): period k gets
    the command of the sample at t_(k-2), closed over periods 0 to 2, and the controller learns what it sees."""
    task = get_task("conveying-local")
    with Simulation(task, command_delay=2) as sim:
        probe = Probe(sim.layout.n_nozzles)
        ep = sim.run(probe, rng=CounterStream(episode_key(4, 0)), record_sensors=True)
        n = len(ep.valves)
        assert len(probe.samples) == n - 1 and not ep.valves[:3].any()
        for k in range(3, n):
            assert np.array_equal(probe.samples[k - 2 - 1], ep.sensors[k - 2])
            assert np.array_equal(ep.valves[k], Probe(sim.layout.n_nozzles).act(ep.sensors[k - 2]))
        assert ep.valves[3:].any(), "the probe never opened a valve: the test tests nothing"


LEARNERS = {"q": lambda n, R: QLearners(n, 32, 3, LearnerConfig(epsilon=0.05), n_runs=R),
            "hysteretic": lambda n, R: HystereticQ(n, 32, 3, LearnerConfig(epsilon=0.05), beta=0.02, n_runs=R),
            "soan": lambda n, R: SOaN(n, 32, 3, LearnerConfig(epsilon=0.05), frequency="farsighted",
                                      target="optimistic", n_runs=R)}


@pytest.mark.parametrize("algo", list(LEARNERS))
@pytest.mark.parametrize("decide", ["every-period", "on-change"])
def test_a_batch_under_delay_1_gives_exactly_its_runs_one_at_a_time(algo, decide):
    task = get_task("conveying-local")
    keys = [[episode_key(9, r, k) for k in range(3)] for r in range(3)]
    with BatchSimulation(task, 3, command_delay=1) as b:
        ctl = OptionsController(LEARNERS[algo](b.layout.n_nozzles, 3), b.layout, decide=decide)
        res = b.run(ctl, keys, learn=True, keep="episode")
        tables = ctl.learners.tables().copy()
    with Simulation(task, command_delay=1) as sim:
        for r in (2, 0, 1):
            one = OptionsController(LEARNERS[algo](sim.layout.n_nozzles, 1), sim.layout, decide=decide)
            eps = [sim.run(one, rng=CounterStream(k), learn=True) for k in keys[r]]
            assert all(np.array_equal(a.state, e.state) and np.array_equal(a.valves, e.valves)
                       for a, e in zip(res[r], eps))
            assert np.array_equal(one.learners.tables()[0], tables[r])


def test_the_choices_round_trip_through_policy_files_sweeps_and_summaries(tmp_path):
    from co_sim.studies.readings import CHOICES
    from co_sim.studies.sweep import load_sweep, run_choices
    from co_sim.studies.table1 import table1

    choices = {"soan_frequency": "farsighted", "soan_bootstrap": "optimistic", "soan_new_max": "restart",
               "soan_evaluation": "swing", "soan_swing_threshold": 0.3, "soan_option": "skip-frequency",
               "soan_f0": 0.9, "soan_qmax_init": "q0", "soan_tol": 1e-5, "soan_alpha_f": 0.2,
               "decision_rule": "on-change", "command_delay": 1}
    from co_sim.studies.readings import READINGS
    reading = READINGS["weak-damping"].applied(choices=choices)
    summary = table1(tmp_path / "t1", runs=1, episodes=2, jobs=1, progress=False, reading=reading, evaluation=2)
    assert {k: summary["reading"]["choices"][k] for k in choices} == choices
    recorded = json.loads((tmp_path / "t1" / "summary.json").read_text())["reading"]["choices"]
    assert {k: recorded[k] for k in choices} == choices
    from co_sim.core.plant import Plant

    with Plant("surface") as p:
        layout = p.layout
    pol = OptionsController.load(tmp_path / "t1" / "policies" / "soan_run0.npz", layout)
    rule = pol.learners.rule
    assert (rule.frequency, rule.target, rule.new_max, rule.evaluation, rule.swing_threshold, rule.option, rule.f0,
            rule.qmax_init, rule.tol, rule.alpha_f) == ("farsighted", "optimistic", "restart", "swing", 0.3,
                                                        "skip-frequency", 0.9, "q0", 1e-5, 0.2)
    assert pol.decide == "on-change" and pol.meta["command_delay"] == 1
    q = OptionsController.load(tmp_path / "t1" / "policies" / "q_run0.npz", layout)
    assert q.decide == "on-change" and q.meta["command_delay"] == 1
    from co_sim.interop.export import exportable

    ex = exportable(str(tmp_path / "t1" / "policies" / "soan_run0.npz"))
    assert ex.trained_command_delay == 1 and ex.timing_note("ssp") is None
    # a sweep file's choices reach the run
    toml = tmp_path / "s.toml"
    toml.write_text('[sweep]\ntask = "conveying-local"\ncontroller = "soan"\nepisodes = 1\nseed = 1\n'
                    + "".join(f"choice.{k} = {json.dumps(v)}\n" for k, v in choices.items()))
    (run,), _ = load_sweep(toml)
    assert {k: run_choices(run)[k] for k in choices} == choices
    assert isinstance(run_choices(run)["command_delay"], int) and CHOICES["command_delay"].integer


def test_a_delay_0_policy_going_into_an_fmi_loop_gets_a_note(tmp_path):
    from co_sim.interop.export import exportable
    from co_sim.studies.table1 import table1

    table1(tmp_path / "t1", runs=1, episodes=1, jobs=1, progress=False, evaluation=0)
    ex = exportable(str(tmp_path / "t1" / "policies" / "q_run0.npz"))
    assert ex.trained_command_delay == 0
    assert "command_delay = 0" in ex.timing_note("fmu") and "command_delay=1" in ex.timing_note("ssp")
    assert ex.timing_note("c") is None


def test_export_to_an_fmi_loop_prints_the_timing_note_on_stdout(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from co_sim.studies.table1 import table1

    table1(tmp_path / "t1", runs=1, episodes=1, jobs=1, progress=False, evaluation=0)
    root = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", str(tmp_path / "t1" / "policies" / "q_run0.npz"),
                        "--as", "fmu", "--out", str(tmp_path / "fmu")], cwd=root, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "trained with command_delay = 0" in r.stdout and r.stderr == ""
    c = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", str(tmp_path / "t1" / "policies" / "q_run0.npz"),
                        "--as", "c", "--out", str(tmp_path / "c")], cwd=root, capture_output=True, text=True)
    assert c.returncode == 0 and "command_delay" not in c.stdout  # no FMI loop, no note
