"""Learning cells (co_sim.interop.cells, airjet_gen.learning_cells): the C that learns on a cell's chip.

* The exported learner is the training path's C, byte for byte (one source).
* One cell in C (``learning_cell.c`` through ``airjet_ctrl.native.LearningCell``) gives, call for
  call, the commands of its agent in the Python reference (``OptionsController`` on the Python
  path) and, at the end, its tables bit for bit: every cell learner, the SOaN variants, both
  decision rules, episodes ended by a terminal state and by the time limit.
* The exported replay harness passes on x86_64, on aarch64 under qemu-user and on bare-metal
  Cortex-M0+ and M4 under qemu-system-arm, where a period call stays within its instruction budget.
* ``airjet export --as c --learning`` writes it; its refusals write nothing.
"""

from __future__ import annotations

import copy
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from variants import SOAN_VARIANTS

from airjet_ctrl.learners import DistributedQ, HystereticQ, LearnerConfig, QLearners, RecursiveFMQ, SOaN, SOaNRule
from airjet_ctrl.local import N_LOCAL_OBS, OptionsController
from airjet_ctrl.native import CELL_FLAGS, LearningCell, NativeError
from airjet_ctrl.randomness import CounterStream, episode_key
from airjet_gen import learning_cells as gen
from airjet_gen.controllers import PLANT_SRC, ExportError
from co_sim.core.learner_path import library, put_on_path
from co_sim.interop import cells
from co_sim.studies.readings import DEFAULT_READING, READINGS
from co_sim.studies.training import make_local_controller

ROOT = Path(__file__).resolve().parents[2]
LIB = library()
START, END, TERMINAL = CELL_FLAGS["start"], CELL_FLAGS["end"], CELL_FLAGS["terminal"]
HAS_AARCH64 = shutil.which("aarch64-linux-gnu-gcc") is not None and shutil.which("qemu-aarch64") is not None
HAS_CORTEX_M = shutil.which("arm-none-eabi-gcc") is not None and shutil.which("qemu-system-arm") is not None


def _layout():
    from co_sim.core.plant import fmu_layout

    return fmu_layout("surface")




def _learners(kind: str, variant: dict | None = None):
    n = _layout().n_nozzles
    cfg = LearnerConfig(alpha=0.3, gamma=0.9, epsilon=0.2)
    return {"q": lambda: QLearners(n, N_LOCAL_OBS, 3, cfg),
            "hysteretic": lambda: HystereticQ(n, N_LOCAL_OBS, 3, cfg, beta=0.05),
            "soan": lambda: SOaN(n, N_LOCAL_OBS, 3, cfg, rule=SOaNRule(**(variant or {}))),
            "distributed-q": lambda: DistributedQ(n, N_LOCAL_OBS, 3, cfg, q0=-5.0),
            "rfmq": lambda: RecursiveFMQ(n, N_LOCAL_OBS, 3, cfg)}[kind]()


def _streams(rng, n_agents: int, periods: int) -> np.ndarray:
    """Each agent's omega per period: mostly held for a few periods, often 0 (non-controlled), sometimes new."""
    o = np.zeros((periods, n_agents), dtype=np.int64)
    cur = rng.integers(0, 32, n_agents)
    for k in range(periods):
        change = rng.random(n_agents) < 0.3
        cur = np.where(change, np.where(rng.random(n_agents) < 0.4, 0, rng.integers(1, 32, n_agents)), cur)
        o[k] = cur
    return o


def _drive_both(ctl: OptionsController, cell_agents, rng, episodes: int, seed: int = 4):
    """The Python reference and one C cell per agent of ``cell_agents`` through the same episodes.

    Returns the cells; asserts every command of every call equal on the way.
    """
    cells_ = [LearningCell(LIB, ctl.learners, i, (seed,), decide=ctl.decide) for i in cell_agents]
    for ep in range(episodes):
        length = int(rng.integers(3, 60))
        o = _streams(rng, ctl.n_nozzles, length + 1)
        ctl.reset(CounterStream(episode_key(seed, ep)))
        terminal = rng.random() < 0.5  # else the time limit
        for k in range(length + 1):
            if k == 0:
                flags, reward = START, 0.0
            else:
                reward = float(rng.normal())
                end = k == length
                ctl.learn_local(reward, o[k], terminal and end, (not terminal) and end)
                flags = (END | (TERMINAL if terminal else 0)) if end else 0
            py = ctl.act_local(o[k]) if not (k == length) else np.zeros(ctl.n_nozzles, np.int8)
            for cell, i in zip(cells_, cell_agents):
                got = cell.period(int(o[k, i]), reward, flags)
                assert got == int(py[i]), f"episode {ep}, call {k}, cell {i}: command {got}, reference {py[i]}"
    return cells_


def _assert_tables_equal(ctl: OptionsController, cell: LearningCell) -> None:
    L, i, t = ctl.learners, cell.agent, cell.tables()
    assert t["Q"].tobytes() == L.Q[i].tobytes(), f"cell {i}: Q"
    if isinstance(L, SOaN):
        for name in ("Qmax", "F", "E"):
            assert t[name].tobytes() == getattr(L, name)[i].tobytes(), f"cell {i}: {name}"
        assert (t["visited"] == L.visited[i]).all() and (t["greedy"] == L.last_greedy[i]).all()
    if isinstance(L, DistributedQ):
        assert (t["greedy"] == L.policy[i]).all()


CASES = ([("q", None), ("hysteretic", None), ("distributed-q", None), ("rfmq", None)]
         + [("soan", v) for v in SOAN_VARIANTS])


@pytest.mark.parametrize("decide", ["every-period", "on-change"])
@pytest.mark.parametrize("kind,variant", CASES, ids=[f"{k}-{i}" for i, (k, _) in enumerate(CASES)])
def test_a_cell_in_c_learns_as_its_agent_in_the_python_reference(kind, variant, decide):
    ctl = OptionsController(_learners(kind, variant), _layout(), decide=decide)
    put_on_path(ctl, "python")
    rng = np.random.default_rng(11)
    agents = [0, 17, 53, 95]
    done = _drive_both(ctl, agents, rng, episodes=12)
    assert ctl.learners.Q.any(), "the reference learned nothing: the case tests nothing"
    for cell in done:
        _assert_tables_equal(ctl, cell)


def test_a_fresh_cell_starts_from_the_python_learners_start_tables():
    """aj_learning_cell_init's tables (what a cell's firmware starts from) are the Python class's, bit for bit."""
    for kind, variant in CASES:
        L = _learners(kind, variant)
        if isinstance(L, DistributedQ):
            continue  # its q0 of -5 is a table, which a fresh cell does not take (it starts at 0)
        cell = LearningCell(LIB, L, 3, (), start="fresh")
        _assert_tables_equal(OptionsController(L, _layout()), cell)


def test_a_cell_refuses_what_it_cannot_hold():
    L = _learners("q")
    with pytest.raises(ValueError, match="agent = 96"):
        LearningCell(LIB, L, 96)
    with pytest.raises(ValueError, match="key_words"):
        LearningCell(LIB, L, 0, (1, 2, 3))
    from airjet_ctrl.learners import WatkinsQLambda

    with pytest.raises(NativeError, match="32 observations x 3 actions"):
        LearningCell(LIB, WatkinsQLambda(2, 10, 3, LearnerConfig()), 0)


def test_the_episode_key_in_c_is_the_python_one():
    import ctypes

    fn = LIB.lib.airjet_episode_key
    fn.restype = ctypes.c_uint64
    fn.argtypes = [ctypes.c_void_p, ctypes.c_int32]
    for words in [(1,), (0,), (7, 3), (2**63 - 1, 0, 5), (2**64 - 1,)]:
        arr = (ctypes.c_uint64 * len(words))(*words)
        assert fn(arr, len(words)) == episode_key(*words)


# -- the export ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def export_dir(tmp_path_factory):
    """A fresh SOaN cell export with a recorded run of about 1000 period calls (the Python path's reference)."""
    out = tmp_path_factory.mktemp("cells") / "c"
    ctl = make_local_controller("soan", _layout(), path="python")
    start = copy.deepcopy(ctl)
    record = cells.record_learning(ctl, READINGS[DEFAULT_READING], calls=1000, seed=1)
    cells.export_learning(out, start, continues=False, record=record)
    return out, record


def test_the_exported_learner_is_the_training_paths_source(export_dir):
    import ast

    tree = ast.parse((ROOT / "fmu_build" / "build.py").read_text())
    STEP_SOURCES = next(ast.literal_eval(node.value) for node in ast.walk(tree) if isinstance(node, ast.Assign)
                        and getattr(node.targets[0], "id", None) == "STEP_SOURCES")
    out, _ = export_dir
    for name in gen.SHARED_SOURCES:
        assert (out / name).read_bytes() == (PLANT_SRC / name).read_bytes(), f"{name} is not the training path's"
    # and the training path builds those very files into its learner step
    assert {"learn_cell.c", "learning_cell.c"} <= set(STEP_SOURCES)


def test_the_record_is_a_learning_run(export_dir):
    _, record = export_dir
    assert record.n_calls >= 1000 and record.provenance["episodes"] >= 2
    assert (record.flags == START).sum() == record.provenance["episodes"]
    assert ((record.flags & END) != 0).sum() == record.provenance["episodes"]
    cell = record.busiest_cell()
    assert (record.bits[:, cell] != 0).sum() > 100 and np.isin(record.commands[:, cell], (-1, 1)).any()
    assert record.tables["Q"][cell].any(), "the recorded cell learned nothing"


@pytest.mark.parametrize("target", ["x86_64", pytest.param("aarch64", marks=pytest.mark.skipif(
    not HAS_AARCH64, reason="aarch64 cross compiler or qemu-user missing (make system-deps)"))])
def test_the_replay_harness_passes_on_linux_targets(export_dir, target):
    out, record = export_dir
    r = cells.run_replay(out, target)
    assert r.passed, r.output
    assert r.commands_equal == (record.n_calls, record.n_calls) and r.values_equal == (512, 512)


def test_the_harness_fails_on_a_wrong_record(export_dir, tmp_path):
    """The harness is no rubber stamp: one observation of the cell changed in the record fails it."""
    out, record = export_dir
    bad = tmp_path / "c"
    shutil.copytree(out, bad, ignore=shutil.ignore_patterns("build-*"))
    wrong = copy.deepcopy(record)
    cell = record.busiest_cell()
    k = int(np.flatnonzero((wrong.bits[:, cell] != 0) & (wrong.flags == 0))[10])
    wrong.bits[k, cell] = wrong.bits[k, cell] % 31 + 1
    (bad / "cell_record.h").write_text(gen.record_source(wrong, record.busiest_cell()))
    r = cells.run_replay(bad, "x86_64")
    assert not r.passed and "result: FAIL" in r.output and r.values_equal[0] < 512


@pytest.mark.skipif(not HAS_CORTEX_M, reason="gcc-arm-none-eabi or qemu-system-arm missing (make system-deps)")
@pytest.mark.parametrize("target", ["cortex-m0plus", "cortex-m4"])
def test_the_replay_harness_passes_on_a_bare_metal_cortex_m(export_dir, target):
    out, record = export_dir
    r = cells.run_replay(out, target, count_instructions=True)
    assert r.passed, r.output
    assert r.values_equal == (512, 512)
    assert len(r.instructions) == record.n_calls
    # the budget: a learning period within 20,000 cycles, measured in qemu by instruction count
    assert max(r.instructions) <= 20_000, max(r.instructions)
    # the cell's state is its tables and little more; a period call's stack stays small
    assert r.cell_state_bytes <= 3 * 1024 + 1024 and r.period_stack_bytes <= 1024
    objects = r.sizes["objects"]
    assert objects["learn_cell.o"]["text"] + objects["learning_cell.o"]["text"] <= 8 * 1024


def test_the_cells_compile_with_werror_for_every_target(export_dir, tmp_path):
    out, _ = export_dir
    for target, (cc, _flags, _) in gen.TARGETS.items():
        if shutil.which(cc) is None:
            continue
        sizes = gen.compile_target(out, target)
        assert sizes["objects"]["learn_cell.o"]["text"] > 0


def test_a_continued_policy_starts_every_cell_from_its_tables(tmp_path):
    """--policy: the cells start from a trained policy's tables (written into the config) and replay the record."""
    reading = READINGS[DEFAULT_READING]
    ctl = make_local_controller("soan", _layout())
    cells.record_learning(ctl, reading, calls=300, seed=2)  # some training
    policy = tmp_path / "soan.npz"
    ctl.save(policy)
    continued = cells.continued_controller(policy, _layout())
    files = cells.export_cells(tmp_path / "o", continued, reading, source="policy soan.npz", seed=3, calls=300)
    out = tmp_path / "o" / "c"
    assert out / "README.md" in files and "policy soan.npz" in (out / "README.md").read_text()
    config = (out / "airjet_learning_config.c").read_text()
    assert "AIRJET_CELL_ONLY" in config and "start_Q_95" in config
    r = cells.run_replay(out, "x86_64")
    assert r.passed, r.output


def test_airjet_export_learning_writes_the_cells_and_refuses_what_it_cannot(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "co_sim.cli", "export", *args], capture_output=True, text=True,
                              cwd=ROOT)

    r = run("--as", "c", "--learning", "--learner", "hysteretic", "--calls", "200", "--out", str(tmp_path / "ok"))
    assert r.returncode == 0, r.stderr
    names = {p.name for p in (tmp_path / "ok" / "c").iterdir()}
    assert set(gen.SHARED_SOURCES) | set(gen.HARNESS) | {"README.md", "cell_record.h"} <= names
    assert "PASS" in (tmp_path / "ok" / "c" / "README.md").read_text()
    for args, message in [
        (["--as", "fmu", "--learning", "--calls", "10"], "--calls"),
        (["--as", "c", "--learning", "--episodes", "3"], "--episodes"),
        (["--as", "ssp", "--learning", "--episodes", "0"], "--episodes 0"),
        (["--as", "fmu", "--learning", "--per-cell"], "--per-cell"),
        (["pvf", "--as", "c", "--per-cell"], "--learning"),
        (["pvf", "--as", "c", "--learning"], "no positional source"),
        (["--as", "c", "--learning", "--calls", "0"], "--calls 0"),
        (["--as", "c", "--learning", "--policy", str(tmp_path / "missing.npz")], "missing.npz"),
        (["--as", "c", "--learner", "q"], "--learning"),
    ]:
        out = tmp_path / "refused"
        r = run(*args, "--out", str(out))
        assert r.returncode == 2 and message in r.stderr, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and not out.exists(), args


def test_the_generator_refuses_a_learner_that_is_no_cell():
    with pytest.raises(ExportError, match="learning cell takes"):
        gen.config_sources({"kind": 2, "n_states": 32, "n_actions": 3}, f0=1.0, on_change=False, n_cells=1)
    with pytest.raises(ExportError, match="32 observations x 3 actions"):
        gen.config_sources({"kind": 0, "n_states": 10, "n_actions": 3}, f0=1.0, on_change=False, n_cells=1)


def test_airjet_bundle_learning_gives_a_cell_designer_everything(tmp_path):
    """`airjet bundle --learning`: the C with its harness, both learning loops, and a README with the budget."""
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "bundle", "--learning", "--learner", "q", "--out",
                        str(tmp_path / "b")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    b = tmp_path / "b"
    for name in ("c/learn_cell.c", "c/cell_record.h", "c/cortex_m_start.c", "c/README.md",
                 "fmu/AirJetLearningController.fmu", "fmu/AirJetLearningLoop.ssp", "fmu/reference.npz",
                 "cells/AirJetLearningCell.fmu", "cells/AirJetReward.fmu", "cells/AirJetLearningCells.ssp"):
        assert (b / name).is_file(), name
    assert (b / "c" / "learn_cell.c").read_bytes() == (PLANT_SRC / "learn_cell.c").read_bytes()
    readme = (b / "README.md").read_text()
    assert "inputs and output" in readme and "Checking a port" in readme
    if HAS_CORTEX_M:  # the budget was measured, and the replay passed on both cores
        assert readme.count("| PASS |") == 2, readme
    assert not list(b.rglob("build-*")), "the harness's build folders were left in the bundle"
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "bundle", "--out", str(tmp_path / "n")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "--policy" in r.stderr and not (tmp_path / "n").exists()
