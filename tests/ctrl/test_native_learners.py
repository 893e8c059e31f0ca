"""The learners' C step (airjet_ctrl.native) against the Python classes, bit for bit.

Two copies of one controller, one on each path, see the same observations, rewards, ends,
masks of active runs and episode restarts; after every period their valve commands and every
array they hold (tables, traces, kept greedy actions, policies, the options' bookkeeping) must
be equal to the bit.  Observations and detectors are drawn so that the agents meet every case:
states near and across tile borders, non-controlled observations (options), repeated
observations (on-change), terminal and truncated transitions, runs that leave early.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from variants import SOAN_VARIANTS

from airjet_ctrl import Layout
from airjet_ctrl.learners import (
    DistributedQ,
    HystereticQ,
    LearnerConfig,
    QLearners,
    RecursiveFMQ,
    SOaN,
    SOaNRule,
    WatkinsQLambda,
    field_bias,
)
from airjet_ctrl.local import N_LOCAL_OBS, OptionsController
from airjet_ctrl.native import NativeError, attach, supported
from airjet_ctrl.randomness import episode_key
from airjet_ctrl.tabular import TabularController, nozzle_agents
from airjet_ctrl.tiles import TileCoding, conveying_tiling
from co_sim.core.learner_path import library, put_on_path

LIB = library()
# the drawn observations hold NaN and infinite positions (the tiles' edge cases): numpy warns on the Python path
pytestmark = pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")


def _layout() -> Layout:
    from co_sim.core.plant import fmu_layout

    return fmu_layout("surface")


def _state_arrays(ctl) -> dict:
    L = ctl.learners
    names = [n for n in ("Q", "Qmax", "F", "E", "visited", "last_greedy", "policy", "_cell", "_e") if hasattr(L, n)]
    out = {f"L.{n}": getattr(L, n) for n in names}
    for n in ("_keys", "_k", "_started", "_prev", "_has_prev", "_pending", "_s", "_a", "_o", "held", "option",
              "s_bar", "a_bar", "r_bar", "g_bar", "_counts"):
        if hasattr(ctl, n):
            out[n] = getattr(ctl, n)
    return out


def _assert_same(py, c, where: str) -> None:
    a, b = _state_arrays(py), _state_arrays(c)
    for name in a:
        x, y = np.asarray(a[name]), np.asarray(b[name])
        assert x.dtype == y.dtype and x.shape == y.shape, (where, name)
        # bit for bit: the bytes, so that -0.0 and NaN payloads count too
        assert x.tobytes() == y.tobytes(), f"{where}: {name} differs at {np.argwhere(x != y)[:3].tolist()}"


def _drive(py, c, R: int, periods: int, rng: np.random.Generator, make_obs, n_obs_cols=None) -> int:
    """Step both controllers through the same random lockstep; returns how many episodes ended."""
    keys = iter(range(10**6))
    for ctl in (py, c):
        ctl.reset_runs(np.arange(R), np.array([episode_key(1, r) for r in range(R)], dtype=np.uint64))
    obs = make_obs(rng, R)
    ended_total = 0
    for k in range(periods):
        active = None if rng.random() < 0.5 else rng.random(R) < 0.8
        va = py.act_batch(obs, active)
        vb = c.act_batch(obs, active)
        assert va.tobytes() == vb.tobytes(), f"period {k}: valves differ"
        _assert_same(py, c, f"period {k} act")
        nxt = make_obs(rng, R, obs)
        rewards = rng.choice([0.0, 1.0, -1.0, -3.0, 10.0 * np.exp(-rng.random())], size=R)
        term = rng.random(R) < 0.04
        trunc = ~term & (rng.random(R) < 0.03)
        if active is not None:
            term &= active
            trunc &= active
        py.learn_batch(rewards, nxt, term, trunc, active)
        c.learn_batch(rewards, nxt, term, trunc, active)
        _assert_same(py, c, f"period {k} learn")
        ended = np.flatnonzero(term | trunc)
        if len(ended):
            ended_total += len(ended)
            new = np.array([episode_key(2, next(keys)) for _ in ended], dtype=np.uint64)
            for ctl in (py, c):
                ctl.reset_runs(ended, new)
        obs = nxt
    return ended_total


def _obs_maker(tiling):
    lo, hi = np.array(tiling.low[:2]), np.array(tiling.high[:2])

    def make(rng, R, prev=None):
        obs = np.zeros((R, 6))
        if prev is None:
            obs[:, :2] = rng.uniform(lo - 1, hi + 1, size=(R, 2))
        else:  # small moves (the displacement axes), sometimes a jump, sometimes a NaN or an infinite value
            obs[:, :2] = prev[:, :2] + rng.normal(0, 0.3, size=(R, 2))
            jump = rng.random(R) < 0.05
            obs[jump, :2] = rng.uniform(lo - 1, hi + 1, size=(int(jump.sum()), 2))
        odd = rng.random(R) < 0.01
        obs[odd, 0] = rng.choice([np.nan, np.inf, -np.inf, 1e300], size=int(odd.sum()))
        return obs

    return make


def _small_tiling() -> TileCoding:
    """The conveying tiling's axes with fewer cells (the tables of 32 runs stay small)."""
    t = conveying_tiling()
    return TileCoding(t.names, t.low, t.high, (5, 4, 3, 3))


def _tabular(learner_cls, R, *, bias: bool, lam: float = 0.7, epsilon: float = 0.2):
    tiling = _small_tiling()
    lay = _layout()
    cfg = LearnerConfig(alpha=0.3, gamma=0.9, epsilon=epsilon, lam=lam if learner_cls is WatkinsQLambda else 0.0)
    q0 = None
    if bias:
        rng = np.random.default_rng(3)
        q0 = field_bias(rng.integers(0, 3, lay.n_nozzles), tiling.n_states, 3, 1.0)
    L = learner_cls(lay.n_nozzles, tiling.n_states, 3, cfg, q0, n_runs=R)
    return TabularController(L, tiling, nozzle_agents(lay), "xy")


@pytest.mark.parametrize("learner_cls", [QLearners, WatkinsQLambda])
@pytest.mark.parametrize("R", [1, 5, 32])
def test_broadcast_state_learners_equal_the_python_classes(learner_cls, R):
    py = _tabular(learner_cls, R, bias=learner_cls is WatkinsQLambda)
    c = copy.deepcopy(py)
    attach(c, LIB)
    assert (py.path, c.path) == ("python", "c")
    ended = _drive(py, c, R, 150 if R < 32 else 60, np.random.default_rng(R), _obs_maker(py.tiling))
    assert ended > 0
    assert np.abs(py.learners.Q).sum() > 0  # something was learned


def test_qlambda_traces_are_cut_at_the_threshold_on_both_paths():
    py = _tabular(WatkinsQLambda, 5, bias=False, lam=0.95, epsilon=0.0)
    c = copy.deepcopy(py)
    attach(c, LIB)
    _drive(py, c, 5, 200, np.random.default_rng(7), _obs_maker(py.tiling))
    e = py.learners._e
    assert ((e == 0) | (e >= py.learners.config.trace_threshold)).all() and (e > 0).any()


def _detector_maker(lay: Layout):
    D = lay.n_detectors

    def make(rng, R, prev=None):
        if prev is None or rng.random() < 0.3:
            out = np.zeros((R, D), dtype=bool)
            centre = rng.integers(0, D, size=R)
            for r in range(R):  # a part covers a few neighbouring detectors, or none
                if rng.random() < 0.85:
                    out[r, max(0, centre[r] - 3):centre[r] + 3] = rng.random(min(D, centre[r] + 3)
                                                                            - max(0, centre[r] - 3)) < 0.7
            return out
        out = prev.copy()  # mostly the same bits (on-change's held decisions), a few flipped
        flip = rng.random(out.shape) < 0.01
        out[flip] = ~out[flip]
        return out

    return make




def _local(kind: str, R: int, decide: str, variant: dict | None = None, diagnostics: bool = True):
    lay = _layout()
    cfg = LearnerConfig(alpha=0.3, gamma=0.9, epsilon=0.2)
    n = lay.n_nozzles
    L = {"q": lambda: QLearners(n, N_LOCAL_OBS, 3, cfg, n_runs=R),
         "hysteretic": lambda: HystereticQ(n, N_LOCAL_OBS, 3, cfg, beta=0.05, n_runs=R),
         "soan": lambda: SOaN(n, N_LOCAL_OBS, 3, cfg, n_runs=R, rule=SOaNRule(**(variant or {}))),
         "distributed-q": lambda: DistributedQ(n, N_LOCAL_OBS, 3, cfg, q0=-5.0, n_runs=R),
         "rfmq": lambda: RecursiveFMQ(n, N_LOCAL_OBS, 3, cfg, n_runs=R)}[kind]()
    return OptionsController(L, lay, decide=decide, diagnostics=diagnostics)  # its counts compared too


@pytest.mark.parametrize("kind", ["q", "hysteretic", "distributed-q", "rfmq"])
@pytest.mark.parametrize("decide", ["every-period", "on-change"])
@pytest.mark.parametrize("R", [1, 5, 32])
def test_local_learners_equal_the_python_classes(kind, decide, R):
    py = _local(kind, R, decide)
    c = copy.deepcopy(py)
    attach(c, LIB)
    _drive(py, c, R, 120 if R < 32 else 50, np.random.default_rng(11 + R), _detector_maker(py.layout))
    assert np.abs(py.learners.Q).sum() > 0


def _variant_id(v: dict) -> str:
    return ",".join(f"{k}={x}" for k, x in v.items()) or "default"


@pytest.mark.parametrize("variant", SOAN_VARIANTS, ids=_variant_id)
@pytest.mark.parametrize("decide", ["every-period", "on-change"])
def test_every_soan_variant_equals_the_python_class(variant, decide):
    for R in (1, 5, 32):
        py = _local("soan", R, decide, variant)
        c = copy.deepcopy(py)
        attach(c, LIB)
        _drive(py, c, R, 100 if R < 32 else 40, np.random.default_rng(R), _detector_maker(py.layout))
        assert py.learners.visited.any() and (py.learners.last_greedy >= 0).any()


def test_a_controller_switches_path_between_periods_and_keeps_its_numbers():
    """Python, then C, then Python again on one controller: the same arrays as the Python path all along."""
    py = _local("soan", 5, "every-period")
    mixed = copy.deepcopy(py)
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    make = _detector_maker(py.layout)
    for phase, path in enumerate(("python", "c", "python", "c")):
        assert put_on_path(mixed, path) == path
        _drive(py, mixed, 5, 30, rng_a if phase % 2 == 0 else rng_b, make)


def test_a_loaded_rule_reaches_the_c_step():
    """load_state_dict replaces SOaN's rule: the C step takes the new one."""
    py = _local("soan", 1, "every-period", {"frequency": "myopic"})
    other = _local("soan", 1, "every-period", {"frequency": "farsighted", "evaluation": "interpolate"})
    c = copy.deepcopy(py)
    attach(c, LIB)
    for ctl in (py, c):
        ctl.learners.load_state_dict(other.learners.state_dict())
    assert c._native.c_learners.rule.farsighted == 0  # not yet synchronized ...
    _drive(py, c, 1, 60, np.random.default_rng(2), _detector_maker(py.layout))
    assert c._native.c_learners.rule.farsighted == 1 and c._native.c_learners.rule.evaluation_swing == 0


def test_what_has_no_c_step_says_why():
    lay = _layout()
    tiling = _small_tiling()
    soan = TabularController(SOaN(lay.n_nozzles, tiling.n_states, 3), tiling, nozzle_agents(lay), "xy")
    assert "no C step" in supported(soan, LIB)
    with pytest.raises(NativeError, match="no C step"):
        attach(soan, LIB)
    assert put_on_path(soan, "auto") == "python"
    with pytest.raises(NativeError):
        put_on_path(soan, "c")


def test_the_counts_of_the_diagnostics_are_counted_on_the_c_path():
    py = _local("soan", 5, "on-change")
    c = copy.deepcopy(py)
    attach(c, LIB)
    _drive(py, c, 5, 80, np.random.default_rng(4), _detector_maker(py.layout))
    counts = [c.take_counts(r) for r in range(5)]
    assert counts == [py.take_counts(r) for r in range(5)]
    assert all(n["decisions"] > 0 and n["updates"] > 0 for n in counts)
    assert any(n["e_differs_from_q"] > 0 for n in counts) and any(n["self_transitions"] > 0 for n in counts)


def test_a_foreign_library_is_refused_by_name(tmp_path):
    from airjet_ctrl.native import NativeLibrary

    bogus = tmp_path / "libnothing.so"
    bogus.write_bytes(b"not a library")
    with pytest.raises(NativeError, match="libnothing.so"):
        NativeLibrary(bogus)


def test_table1_gives_the_same_table_on_both_paths_and_records_which_ran(tmp_path):
    import json

    from co_sim.cli import main

    out = {}
    for path in ("python", "c"):
        folder = tmp_path / path
        assert main(["--learner-path", path, "table1", "--runs", "2", "--episodes", "3", "--eval-episodes", "2",
                     "--jobs", "1", "--no-progress", "--out", str(folder)]) == 0
        out[path] = ((folder / "table1.csv").read_text(), json.loads((folder / "summary.json").read_text()))
    assert out["python"][0] == out["c"][0]
    assert out["python"][1]["learner_path"] == ["python"] and out["c"][1]["learner_path"] == ["c"]
    assert out["python"][1]["table"] == out["c"][1]["table"]


def test_an_unknown_learner_path_is_refused_by_name(monkeypatch):
    from co_sim.core.errors import InputError as CoSimInputError
    from co_sim.core.learner_path import default_path

    monkeypatch.setenv("AIRJET_LEARNER_PATH", "fortran")
    with pytest.raises(CoSimInputError, match="AIRJET_LEARNER_PATH = 'fortran'"):
        default_path()


def test_a_progress_line_says_when_the_python_path_runs(monkeypatch):
    from co_sim.core.learner_path import default_path, progress_note

    assert progress_note("c") == "" and progress_note("c", "python") == " (python path)"
    monkeypatch.setenv("AIRJET_LEARNER_PATH", "python")
    assert progress_note(default_path()) == " (python path)"


def test_a_copy_of_a_controller_on_the_c_path_learns_on_its_own_tables():
    """copy.deepcopy (and pickle) give the copy its own C step: learning in the copy leaves the original as it was."""
    import pickle

    original = _local("soan", 2, "every-period")
    attach(original, LIB)
    before = {k: np.array(v) for k, v in _state_arrays(original).items()}
    for copy_ in (copy.deepcopy(original), pickle.loads(pickle.dumps(original))):
        assert copy_.path == "c" and copy_._native is not original._native
        reference = _local("soan", 2, "every-period")
        _drive(reference, copy_, 2, 40, np.random.default_rng(8), _detector_maker(original.layout))
        after = _state_arrays(original)
        assert all(np.array_equal(before[k], after[k]) for k in before), "the copy wrote into the original"
