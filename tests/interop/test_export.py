"""Controllers exported for partners: freestanding C, controller FMUs, SSP closed loops, bundles.

* The C gives the Python controller's commands bit for bit on >= 10,000 recorded
  observations of each kind (fully decentralized SOaN, semi-decentralized tabular, static
  field, dynamic field of both tasks), compiled for x86_64 and for aarch64 (run under qemu).
* The closed loop of the SSP in libcosim and in fmpy's SSP runner gives the native master's
  trajectory (under the Jacobi timing, co_sim.interop.export.SampledController): the same
  commands every period and positions within 1e-12 relative, over a full episode, for a
  trained SOaN policy and for the static field.
* The controller FMUs pass fmpy's validation and FMU Manipulation Toolbox's check, and
  survive bad calls; bad policy files are refused by ``airjet export`` before anything is
  written; the per-cell controller compiles for a Cortex-M.
"""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from airjet_ctrl.controller import Controller
from airjet_ctrl.frozen import FrozenLocalPolicy, FrozenTabularPolicy, freeze, greedy_actions
from airjet_ctrl.learners import LearnerConfig, QLearners, SOaN
from airjet_ctrl.local import OptionsController
from airjet_ctrl.policy_files import PolicyFileError
from airjet_ctrl.randomness import CounterStream, episode_key
from airjet_ctrl.tabular import TabularController, column_agents
from airjet_ctrl.tiles import stabilization_tiling
from airjet_gen import controllers as gen
from co_sim.core.master import Simulation
from co_sim.core.tasks import get_task
from co_sim.interop import export as partner

N_RECORDS = 10_000
QEMU = ("aarch64-linux-gnu-gcc", "qemu-aarch64")
need_cross = pytest.mark.skipif(any(shutil.which(t) is None for t in QEMU),
                                reason="aarch64 cross compiler or qemu-user missing (make system-deps)")


class Recorder(Controller):
    """Records what a controller is given and what it answers."""

    def __init__(self, inner):
        self.inner, self.n_nozzles, self.observation = inner, inner.n_nozzles, inner.observation
        self.records: list = []

    def reset(self, rng=None):
        self.inner.reset(rng)
        self._first = True

    def act(self, obs):
        a = np.array(self.inner.act(obs))
        self.records.append((self._first, np.array(obs, dtype=float), a))
        self._first = False
        return a


def record(controller, task: str, n: int = N_RECORDS, seed: int = 3):
    """At least ``n`` (reset flag, observation, command) records of the controller driving the plant."""
    rec = Recorder(controller)
    with Simulation(get_task(task)) as sim:
        k = 0
        while len(rec.records) < n:
            sim.run(rec, rng=CounterStream(episode_key(seed, 0, k)))
            k += 1
    return rec.records


def replay_input(records, n_detectors: int) -> bytes:
    rows = []
    for first, obs, _ in records:
        state = np.zeros(6) if n_detectors else obs
        det = obs.astype(np.uint8) if n_detectors else np.zeros(0, np.uint8)
        rows.append(bytes([int(first)]) + state.astype("<f8").tobytes() + det.tobytes())
    return b"".join(rows)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A trained SOaN policy file, written by `airjet table1` (one run of 30 episodes)."""
    out = tmp_path_factory.mktemp("table1")
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "table1", "--runs", "1", "--episodes", "30", "--jobs", "1",
                        "--eval-episodes", "2", "--no-progress", "--out", str(out / "t")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return out / "t" / "policies"


def _random_tabular():
    """The stabilization task's tabular controller (the strip's 10 column agents, 41 x 41 states), random tables."""
    rng = np.random.default_rng(5)
    with Simulation(get_task("stabilization")) as sim:
        layout = sim.layout
    tiling = stabilization_tiling()
    agents = column_agents(layout)
    learners = QLearners(int(agents.max()) + 1, tiling.n_states, 3, LearnerConfig())
    learners.Q[...] = rng.normal(size=learners.Q.shape)
    return freeze(TabularController(learners, tiling, agents, "y", learning=False))


def _kind(name, trained_dir):
    """(controller, task) of each exported kind."""
    if name == "local-soan":
        return partner.exportable(str(trained_dir / "soan_run0.npz")).controller, "conveying-local"
    if name == "tabular":
        return _random_tabular(), "stabilization"
    src, task = {"static-field": ("pvf", "stabilization"), "dynamic-conveying": ("dvf", "conveying"),
                 "dynamic-stabilization": ("dvf", "stabilization")}[name]
    return partner.exportable(src, task).controller, task


def _period(task: str) -> float:
    """The sample period of the task's plant FMU, s (its DefaultExperiment stepSize)."""
    with Simulation(get_task(task)) as sim:
        return sim.period


KINDS = ["local-soan", "tabular", "static-field", "dynamic-conveying", "dynamic-stabilization"]


@pytest.mark.parametrize("kind", KINDS)
def test_exported_c_gives_the_python_commands_on_recorded_observations(kind, trained, tmp_path):
    controller, task = _kind(kind, trained)
    records = record(controller, task)
    gen.write_c(controller, tmp_path / "c", {"source": kind}, period=_period(task))
    n_det = gen.tables_of(controller).n_detectors
    (tmp_path / "in.bin").write_bytes(replay_input(records, n_det))
    want = np.array([a for _, _, a in records], dtype=np.int8)
    assert len(records) >= N_RECORDS and (want != 0).any()
    targets = [("gcc", [])]
    if all(shutil.which(t) for t in QEMU):
        targets.append(("aarch64-linux-gnu-gcc", ["qemu-aarch64", "-L", "/usr/aarch64-linux-gnu"]))
    for cc, runner in targets:
        exe = tmp_path / f"replay-{cc}"
        gen.compile_c(tmp_path / "c", exe, cc)
        subprocess.run([*runner, str(exe), str(tmp_path / "in.bin"), str(tmp_path / "out.bin")], check=True)
        got = np.fromfile(tmp_path / "out.bin", dtype=np.int8).reshape(len(records), -1)
        mismatches = np.flatnonzero((got != want).any(axis=1))
        print(f"\n{kind} on {cc}: {len(records)} observations, {int((want != 0).sum())} open commands, "
              f"{len(mismatches)} mismatching periods")
        assert len(mismatches) == 0, f"{cc}: first mismatch at record {mismatches[0]}"


def test_the_replay_tool_detects_a_changed_table(trained, tmp_path):
    """The comparison above can fail (one command of one cell changed in the C gives a mismatch)."""
    controller, task = _kind("local-soan", trained)
    records = record(controller, task, n=2000)
    obs = [o for _, o, _ in records]
    i, omega = next((i, int(o[i])) for o in [controller.observations(x) for x in obs]
                    for i in range(len(o)) if o[i] != 0)
    changed = controller.commands.copy()
    changed[i, omega] = 1 if changed[i, omega] != 1 else -1
    gen.write_c(FrozenLocalPolicy(changed, controller.layout), tmp_path / "c", {"source": "changed"},
                period=_period(task))
    (tmp_path / "in.bin").write_bytes(replay_input(records, controller.layout.n_detectors))
    gen.compile_c(tmp_path / "c", tmp_path / "replay")
    subprocess.run([str(tmp_path / "replay"), str(tmp_path / "in.bin"), str(tmp_path / "out.bin")], check=True)
    got = np.fromfile(tmp_path / "out.bin", dtype=np.int8).reshape(len(records), -1)
    want = np.array([a for _, _, a in records], dtype=np.int8)
    assert (got != want).any()


def test_frozen_ties_follow_the_documented_rule():
    """Hand-made values (a unique maximum, ties with closed, ties without closed, all equal, SOaN's memory)."""
    q = QLearners(1, 5, 3, LearnerConfig())
    q.Q[0] = [[0, 1, 3], [1, 1, 0], [2, 0, 2], [0, 0, 0], [5, 4, 5 - 1e-9]]
    assert greedy_actions(q).tolist() == [[2, 1, 0, 1, 0]]
    s = SOaN(1, 3, 3, LearnerConfig())
    s.E[0] = [[1, 0, 1], [1, 0, 1], [0, 2, 2 - 1e-7]]
    s.last_greedy[0] = [2, -1, 2]
    # row 0: -1 and +1 tie, +1 was SOaN's last choice; row 1: no memory, first of the tie; row 2: +1 within tol
    assert greedy_actions(s).tolist() == [[2, 0, 2]]


def test_local_policy_files_round_trip_and_are_refused_on_another_layout(trained, tmp_path):
    with Simulation(get_task("conveying-local")) as sim:
        surface = sim.layout
    for algo in ("q", "hysteretic", "soan"):  # every policy table1 writes loads, with its learner's parameters
        loaded = OptionsController.load(trained / f"{algo}_run0.npz", surface)
        assert loaded.learners.kind == algo and freeze(loaded).commands.shape == (surface.n_nozzles, 32)
    assert OptionsController.load(trained / "hysteretic_run0.npz", surface).learners.beta == 0.01
    ctl = OptionsController.load(trained / "soan_run0.npz", surface)
    assert ctl.learners.kind == "soan" and ctl.meta["task"] == "conveying-local"
    ctl.save(tmp_path / "again.npz")
    again = OptionsController.load(tmp_path / "again.npz", surface)
    assert np.array_equal(freeze(again).commands, freeze(ctl).commands)
    with Simulation(get_task("stabilization")) as sim:
        strip = sim.layout
    with pytest.raises(PolicyFileError, match="learned on layout 'surface'"):
        OptionsController.load(trained / "soan_run0.npz", strip)
    with pytest.raises(PolicyFileError, match="not a semi-decentralized"):
        TabularController.load(trained / "soan_run0.npz")


def _close(a, b):
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-12)


@pytest.mark.parametrize("source", ["soan", "static-field"])
def test_the_ssp_closed_loop_gives_the_native_trajectory_in_libcosim_and_fmpy(source, trained, tmp_path):
    pytest.importorskip("libcosimpy")
    args = [str(trained / "soan_run0.npz")] if source == "soan" else ["pvf", "--task", "stabilization"]
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", *args, "--as", "ssp", "--out",
                        str(tmp_path / "x")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    ssp = tmp_path / "x" / "AirJetClosedLoop.ssp"
    native = np.load(tmp_path / "x" / "native_trajectory.npz")
    n = len(native["valves"])
    state = native["state"][1:] / np.array([1e3, 1e3, 1, 1e3, 1e3, 1])  # after each period, SI
    assert (native["valves"] != 0).any() and np.abs(state[-1, :2] - state[0, :2]).max() > 1e-4
    for name, run in (("libcosim", partner.run_ssp_libcosim), ("fmpy", partner.run_ssp_fmpy)):
        got = run(ssp, n)
        # the controller's output after step k is the plant's command over period k + 1
        assert np.array_equal(got["valves"][:-1], native["valves"][1:]), name
        rel = _close(got["state"][:, :2], state[:, :2])
        print(f"\n{source} in {name}: {n} periods, same commands, max relative position difference {rel.max():.1e}")
        assert rel.max() <= 1e-12, name


def test_the_sampled_controller_is_one_period_late_and_blind_at_the_first_step():
    class Echo(Controller):
        n_nozzles = 1

        def act(self, obs):
            return np.array([obs[0]], dtype=np.int8)

    s = partner.SampledController(Echo())
    s.reset()
    assert [int(s.act(np.array([v]))[0]) for v in (1, -1, 1, 0, -1)] == [0, 0, -1, 1, 0]


@pytest.mark.parametrize("kind", ["local-soan", "tabular", "static-field", "dynamic-conveying"])
def test_controller_fmus_pass_fmpy_validation_and_the_fmu_toolbox_check(kind, trained, tmp_path):
    from fmpy.validation import validate_fmu

    controller, task = _kind(kind, trained)
    fmu = gen.build_fmu(controller, tmp_path / "c.fmu", {"source": kind}, partner._fmi2_include(),
                        period=_period(task), work=tmp_path / "work")
    assert validate_fmu(str(fmu)) == []
    tool = shutil.which("fmutool") or str(ROOT / ".venv" / "bin" / "fmutool")
    r = subprocess.run([tool, "-input", str(fmu), "-check"], capture_output=True, text=True)
    assert "compliant with FMI-2.0" in r.stdout + r.stderr and "No semantic error" in r.stdout + r.stderr


def test_the_controller_fmu_refuses_bad_calls_without_crashing(trained, tmp_path):
    """Bad calls to a controller FMU (a NULL, garbage or freed instance, a step before initialization, an unknown
    value reference, setting an output, a negative step size): an error status each; the instance goes on and
    gives the Python controller's commands."""
    import ctypes

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    controller, task = _kind("local-soan", trained)
    fmu = gen.build_fmu(controller, tmp_path / "c.fmu", {"source": "t"}, partner._fmi2_include(),
                        period=_period(task), work=tmp_path / "work")
    md = read_model_description(str(fmu))
    d = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    lib = ctypes.CDLL(f"{d}/binaries/linux64/AirJetController.so")
    lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    assert lib.fmi2DoStep(None, 0.0, 0.01, 1) == 3  # NULL instance: fmi2Error
    assert lib.fmi2DoStep(0xDEADBEEF, 0.0, 0.01, 1) == 3  # garbage: refused by the registry, not read
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="AirJetController", instanceName="c")
    s.instantiate()
    with pytest.raises(Exception):
        s.doStep(0.0, 0.01)  # before initialization
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    with pytest.raises(Exception):
        s.setBoolean([10_000], [True])  # not a variable
    with pytest.raises(Exception):
        s.setInteger([md.modelVariables[-1].valueReference], [1])  # the valves are outputs
    with pytest.raises(Exception):
        s.doStep(0.0, -1.0)
    sensors = [v.valueReference for v in md.modelVariables if v.name.startswith("sensor[")]
    valves = [v.valueReference for v in md.modelVariables if v.name.startswith("valve[")]
    s.setBoolean(sensors, [True] * len(sensors))
    s.doStep(0.0, 0.01)
    assert s.getInteger(valves) == [0] * len(valves)  # the first step samples nothing
    s.doStep(0.01, 0.01)
    every = np.ones(controller.layout.n_detectors, bool)
    assert s.getInteger(valves) == controller.act(every).tolist()
    s.terminate()
    handle = s.component
    lib.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
    lib.fmi2FreeInstance(handle)
    assert lib.fmi2DoStep(handle, 0.02, 0.01, 1) == 3  # a freed instance: refused, not read


def _flip_byte(src, dst):
    data = bytearray(src.read_bytes())
    data[len(data) // 2] ^= 0xFF
    dst.write_bytes(bytes(data))
    return dst


@pytest.mark.parametrize("case, make, message", [
    ("`airjet export` of a policy with one byte flipped", lambda t, d: _flip_byte(t / "soan_run0.npz", d / "bad.npz"),
     "(checksum mismatch|not a readable)"),
    ("`airjet export` of an .npz that is not a policy",
     lambda t, d: (np.savez(d / "foreign.npz", Q=np.zeros(3)), d / "foreign.npz")[1], "no policy record"),
    ("`airjet export` of a text file named .npz", lambda t, d: (d / "text.npz").write_text("hello") and d / "text.npz",
     "not a readable .npz"),
    ("`airjet export` of a missing file (not a built-in name either)", lambda t, d: d / "missing.npz",
     "expected a policy file"),
])
def test_export_refuses_a_corrupted_or_foreign_policy_and_writes_nothing(case, make, message, trained, tmp_path):
    bad = make(trained, tmp_path)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", str(bad), "--as", "fmu", "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert __import__("re").search(message, r.stderr), r.stderr
    assert not out.exists()


def test_table1_to_partner_bundle_in_one_command(trained, tmp_path):
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "bundle", "--policy", str(trained / "soan_run0.npz"),
                        "--out", str(tmp_path / "b")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    b = tmp_path / "b"
    for name in ("README.md", "AirJetController.fmu", "AirJetClosedLoop.ssp", "AirJetSurface.fmu",
                 "native_trajectory.npz", "c/airjet_policy.h", "c/airjet_cell.c", "c/README.md"):
        assert (b / name).is_file(), name
    header = (b / "c" / "airjet_policy.h").read_text()
    assert "source_sha256: " in header and "reading: weak-damping" in header and '"algo": "soan"' in header
    readme = (b / "README.md").read_text()
    assert "CosimExecution.from_ssp_file" in readme and "simulate_ssp" in readme and "mm/s" in readme


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None,
                    reason="gcc-arm-none-eabi missing (make system-deps installs it where apt-get can)")
def test_the_cell_controller_compiles_for_a_cortex_m(trained, tmp_path):
    controller, _ = _kind("local-soan", trained)
    sizes = gen.cell_firmware(controller, tmp_path / "cell")
    print(f"\nper cell on {sizes['target']}: code {sizes['code_bytes']} B, table {sizes['table_bytes']} B")
    assert sizes["table_bytes"] == 32 and 0 < sizes["code_bytes"] <= 256


def test_the_exported_tables_carry_every_command_of_the_frozen_policy(trained):
    """The tables the C reads are the frozen policy's (a changed policy changes them)."""
    controller, task = _kind("tabular", trained)
    text = gen.c_sources(controller, {}, period=_period(task))["airjet_policy.c"]
    other = FrozenTabularPolicy(controller.tiling, -controller.commands, controller.agent_of_nozzle, "y")
    assert gen.c_sources(other, {}, period=_period(task))["airjet_policy.c"] != text
    assert text.count(",") >= controller.commands.size


@pytest.mark.parametrize("source", ["soan", "static-field"])
def test_fmi3_controller_fmus_close_the_loop_with_the_fmi3_plants(source, trained, tmp_path):
    """FMI 3.0 with arrays and with scalars (beside the plant's fmi3-scalar build) give valid FMUs and the native
    trajectory."""
    from fmpy.validation import validate_fmu

    from co_sim.core.plant import fmu_home

    args = [str(trained / "soan_run0.npz")] if source == "soan" else ["pvf", "--task", "stabilization"]
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", *args, "--as", "fmu", "--out",
                        str(tmp_path / "x")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    ex = partner.exportable(*args[:1], args[2] if len(args) > 1 else None)
    episode, params = partner.native_closed_loop(ex)
    state = episode.state[1:] / np.array([1e3, 1e3, 1, 1e3, 1e3, 1])
    tool = shutil.which("fmutool") or str(ROOT / ".venv" / "bin" / "fmutool")
    for sub in ("fmi3", "fmi3-scalar"):
        fmu = tmp_path / "x" / sub / "AirJetController.fmu"
        assert validate_fmu(str(fmu)) == [], sub
        check = subprocess.run([tool, "-input", str(fmu), "-check"], capture_output=True, text=True)
        assert "compliant with FMI-3.0" in check.stdout + check.stderr, sub
        got = partner.run_fmi3_closed_loop(fmu_home()[0] / sub / ex.plant_fmu.name, fmu, params, len(episode.valves))
        assert np.array_equal(got["valves"], episode.valves), sub
        rel = _close(got["state"][:, :2], state[:, :2])
        print(f"\n{source}, {sub}: {len(episode.valves)} periods, same commands, max relative position "
              f"difference {rel.max():.1e}")
        assert rel.max() <= 1e-12, sub


def test_each_cells_file_holds_that_nozzles_row_and_the_cell_call_gives_the_period_command(trained, tmp_path):
    """cells/cell_NNN.c is nozzle NNN's 32 commands; airjet_cell_command on it equals the per-period call."""
    controller, task = _kind("local-soan", trained)
    files = gen.write_c(controller, tmp_path / "c", {"source": "t"}, period=_period(task))
    cells = sorted((tmp_path / "c" / "cells").glob("cell_*.c"))
    assert len(cells) == controller.n_nozzles and set(cells) <= set(files)
    for i, path in enumerate(cells):
        row = path.read_text().split("{")[1].split("}")[0]
        assert [int(v) for v in row.split(",")] == controller.commands[i].tolist(), path.name
    # one cell's firmware on the host: every omega through airjet_cell_command
    main = tmp_path / "c" / "cell_main.c"
    main.write_text('#include <stdio.h>\n#include "airjet_cell.h"\nextern const int8_t airjet_cell_table[32];\n'
                    'int main(void) { unsigned b; for (b = 0; b < 32; ++b) printf("%d ", '
                    'airjet_cell_command(airjet_cell_table, (uint8_t)b)); return 0; }\n')
    i = int(np.argmax(np.abs(controller.commands).sum(axis=1)))  # the busiest cell
    exe = tmp_path / "cell"
    subprocess.run(["gcc", *gen.CFLAGS, f"-I{tmp_path / 'c'}", str(main), str(tmp_path / "c" / "airjet_cell.c"),
                    str(cells[i]), "-o", str(exe)], check=True)
    out = [int(v) for v in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()]
    assert out == controller.commands[i].tolist() and any(out)


def test_sigterm_on_bundle_stops_in_one_line_and_leaves_nothing(trained, tmp_path):
    """SIGTERM to `airjet bundle` while it builds: exit 143, one line "stopped by SIGTERM", nothing left in --out (no
    staging folder, no half-written file)."""
    import signal
    import time

    out = tmp_path / "b"
    p = subprocess.Popen([sys.executable, "-m", "co_sim.cli", "bundle", "--policy", str(trained / "soan_run0.npz"),
                          "--out", str(out)], cwd=ROOT, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 30
    while not (out.exists() and any(out.iterdir())) and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.02)  # until the staging folder exists: the bundle is being written
    p.send_signal(signal.SIGTERM)
    err = p.communicate(timeout=60)[1].decode()
    assert p.returncode == 143 and err.strip().endswith("stopped by SIGTERM") and err.strip().count("\n") == 0, err
    assert not out.exists() or list(out.iterdir()) == []


def test_a_built_in_controller_is_exported_for_the_reading_and_parameters_given(tmp_path):
    """`airjet export dvf --reading strong-damping`: the dynamic field designed on that plant, and recorded so."""
    def export(*extra):
        out = tmp_path / ("o" + str(len(list(tmp_path.iterdir()))))
        r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", "dvf", "--task", "stabilization", "--as", "c",
                            *extra, "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
        assert r.returncode == 0, r.stderr
        return (out / "c" / "airjet_policy.h").read_text(), (out / "c" / "airjet_policy.c").read_text()

    weak_h, weak_c = export()
    strong_h, strong_c = export("--reading", "strong-damping")
    heavy_h, heavy_c = export("--param", "m=1e-5")
    assert "reading: weak-damping" in weak_h and "reading: strong-damping" in strong_h
    assert '"K": 2.75' in strong_h and '"m": 1e-05' in heavy_h
    assert len({weak_c, strong_c, heavy_c}) == 3  # the gains follow the plant


def test_export_of_a_policy_refuses_a_reading_or_parameters(trained, tmp_path):
    """`airjet export POLICY --param K=1`: one line (a policy carries the reading it was trained under), exit 2, no
    --out."""
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", str(trained / "soan_run0.npz"), "--as", "c",
                        "--param", "K=1", "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "a policy file carries the reading it was trained under" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()


def _strip_with_step(folder, step: str):
    """``folder`` as an FMU home (AIRJET_FMU_DIR) whose strip FMU's DefaultExperiment stepSize is ``step``."""
    import re
    import zipfile

    from co_sim.core.plant import fmu_home

    home = fmu_home()[0]
    folder.mkdir()
    (folder / "libairjet_step.so").symlink_to(home / "libairjet_step.so")
    with zipfile.ZipFile(home / "AirJetStrip.fmu") as zin, zipfile.ZipFile(folder / "AirJetStrip.fmu", "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text, n = re.subn(r'\sstepSize="[^"]*"', f' stepSize="{step}"', data.decode())
                assert n == 1
                data = text.encode()
            zout.writestr(item, data)
    return folder


def test_every_exported_file_states_the_plant_fmus_period(tmp_path):
    """A plant FMU stepped every 0.02 s: the controller FMUs' default step, the SSP's step (and fmpy's run of it),
    the C header and the READMEs say 0.02 s, the FMU's period (no 0.01 s typed on the way)."""
    import os
    import xml.etree.ElementTree as ET
    import zipfile

    from fmpy import read_model_description

    env = {**os.environ, "AIRJET_FMU_DIR": str(_strip_with_step(tmp_path / "fmus", "0.02"))}

    def export(as_):
        out = tmp_path / as_
        r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", "pvf", "--task", "stabilization", "--as",
                            as_, "--out", str(out)], capture_output=True, text=True, cwd=ROOT, env=env)
        assert r.returncode == 0, r.stderr
        return out

    fmu = export("fmu")
    for name in ("AirJetController.fmu", "fmi3/AirJetController.fmu", "fmi3-scalar/AirJetController.fmu"):
        assert read_model_description(str(fmu / name)).defaultExperiment.stepSize == "0.02", name
    ssp = export("ssp")
    with zipfile.ZipFile(ssp / "AirJetClosedLoop.ssp") as z:
        ssd = ET.fromstring(z.read("SystemStructure.ssd"))
    steps = [e.get("baseStepSize") for e in ssd.iter() if e.tag.endswith("FixedStepAlgorithm")]
    assert steps == ["0.02"] and "stepped every 0.02 s" in ET.tostring(ssd, encoding="unicode")
    native = np.load(ssp / "native_trajectory.npz")
    assert np.allclose(np.diff(native["t"]), 0.02)
    got = partner.run_ssp_fmpy(ssp / "AirJetClosedLoop.ssp", len(native["valves"]))
    assert np.array_equal(got["valves"][:-1], native["valves"][1:])
    state = native["state"][1:] / np.array([1e3, 1e3, 1, 1e3, 1e3, 1])
    assert _close(got["state"][:, :2], state[:, :2]).max() <= 1e-12
    c = export("c") / "c"
    assert "T = 0.02 s" in (c / "airjet_policy.h").read_text() and "every 0.02 s" in (c / "README.md").read_text()
    assert not any("0.01" in p.read_text() for p in (c / "airjet_policy.h", c / "README.md"))


def test_the_exporter_has_one_error_class_the_projects_taxonomy():
    """One ExportError (airjet_gen.controllers'), an AirJetError and a ValueError, re-exported by co_sim's export."""
    from airjet_ctrl.errors import AirJetError

    assert partner.ExportError is gen.ExportError and "ExportError" in partner.__all__
    assert issubclass(gen.ExportError, AirJetError) and issubclass(gen.ExportError, ValueError)
    class Unknown(Controller):
        n_nozzles = 1

        def act(self, obs):
            return np.zeros(1, dtype=np.int8)

    with pytest.raises(partner.ExportError, match="cannot export a Unknown"):
        gen.tables_of(Unknown())
    with pytest.raises(partner.ExportError, match="period"):
        gen.c_sources(partner.exportable("pvf", "stabilization").controller, {}, period=0.0)
    defined = [path.relative_to(ROOT) for path in _project_modules()
               for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
               if isinstance(node, ast.ClassDef) and node.name == "ExportError"]
    assert [str(p) for p in defined] == ["airjet_gen/controllers.py"]


def _project_modules():
    """Every Python module of the project's packages and of its generator (co_sim, airjet_ctrl, airjet_gen,
    fmu_build)."""
    return sorted(p for folder in ("co_sim", "airjet_ctrl", "airjet_gen", "fmu_build")
                  for p in (ROOT / folder).rglob("*.py") if "__pycache__" not in p.parts)


def _loads_code_by_path(tree) -> list[str]:
    """What a module does to load code from a file path: importlib's spec_from_file_location, sys.path edits."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr == "spec_from_file_location":
            found.append(f"line {node.lineno}: importlib.util.spec_from_file_location")
        elif isinstance(node, ast.ImportFrom) and any(a.name == "spec_from_file_location" for a in node.names):
            found.append(f"line {node.lineno}: from {node.module} import spec_from_file_location")
        elif (isinstance(node, ast.Attribute) and node.attr in ("insert", "append", "extend", "remove", "pop")
              and isinstance(node.value, ast.Attribute) and node.value.attr == "path"
              and isinstance(node.value.value, ast.Name) and node.value.value.id == "sys"):
            found.append(f"line {node.lineno}: sys.path.{node.attr}")
        elif isinstance(node, (ast.Assign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                base = t.value if isinstance(t, ast.Subscript) else t
                if (isinstance(base, ast.Attribute) and base.attr == "path" and isinstance(base.value, ast.Name)
                        and base.value.id == "sys"):
                    found.append(f"line {node.lineno}: sys.path assigned")
    return found


def test_no_module_of_the_project_loads_code_by_file_path():
    """A module of co_sim, airjet_ctrl, the generator airjet_gen or fmu_build's scripts: imports by name only, no
    importlib.util.spec_from_file_location, no sys.path.insert / append (nor any other edit of sys.path)."""
    modules = _project_modules()
    assert any(p.name == "controllers.py" and p.parent.name == "airjet_gen" for p in modules)
    found = {str(p.relative_to(ROOT)): hits for p in modules
             if (hits := _loads_code_by_path(ast.parse(p.read_text(encoding="utf-8"))))}
    assert found == {}
    # the check sees what it is for
    sample = "import importlib.util, sys\nsys.path.insert(0, 'x')\nimportlib.util.spec_from_file_location('m', 'p')\n"
    assert len(_loads_code_by_path(ast.parse(sample))) == 2
