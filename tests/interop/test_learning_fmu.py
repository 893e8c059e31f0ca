"""The learning controller FMU (co_sim.interop.cells, controller_src/fmi2_learning.c): cells that learn in a master.

* In a Jacobi loop of fmpy's FMU2Slave whose clock counts periods (as AirJet's master does), 50
  learning episodes of conveying-local give AirJet's own loop under command_delay = 1 bit for bit:
  every state, every command and, at the end, every table.
* In libcosim, from the SSP: the same commands every period of the 50 episodes; its nanosecond
  clock moves the plant's states by less than a stated bound, and the tables by a few units in
  their last places.
* FMU states hold the tables: a run saved, serialized, restored into a fresh instance and
  continued gives the run that was not interrupted.
* Tables files that are missing, foreign or truncated are refused with fmi2Error, never a crash.
* Hostile call sequences (hypothesis) never crash it; after every accepted step its commands are
  those of a mirror of 96 C cells driven from Python.
"""

from __future__ import annotations

import copy
import ctypes
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from fmi_fuzz import ERROR, INIT, INSTANTIATED, OK, ONLY_IN2, TERMINATED, CheckedCalls
from fmi_fuzz import QUIET_CALLBACKS as CALLBACKS
from fmi_fuzz import VR2 as VR
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, rule, run_state_machine_as_test

from airjet_ctrl import scratch
from airjet_ctrl.cell_tables import read_cell_tables, read_tables
from airjet_ctrl.native import CELL_FLAGS, LearningCell
from airjet_ctrl.randomness import episode_key
from co_sim.core.learner_path import library
from co_sim.core.plant import find_fmu, fmu_layout
from co_sim.interop import cells
from co_sim.studies.readings import DEFAULT_READING, READINGS
from co_sim.studies.training import make_local_controller

READING = READINGS[DEFAULT_READING]
EPISODES = 50


@pytest.fixture(scope="module")
def learning(tmp_path_factory):
    """A fresh SOaN surface's learning FMU, its SSP, and the controller it was made from."""
    tmp = tmp_path_factory.mktemp("learning")
    ctl = make_local_controller("soan", fmu_layout("surface"), choices=READING.choices)
    fmu = cells.build_learning_fmu(tmp / "AirJetLearningController.fmu", ctl, READING, continues=False)
    ssp = cells.learning_ssp(tmp / "loop.ssp", fmu, READING)
    return ctl, fmu, ssp, tmp


@pytest.fixture(scope="module")
def reference(learning):
    """AirJet's own loop: 50 learning episodes under command_delay = 1, and the tables after them."""
    ctl = copy.deepcopy(learning[0])
    runs = cells.native_learning(ctl, READING, EPISODES)
    return runs, ctl.learners


def _tables_equal(t: dict, L) -> dict:
    return {k: int((t[k] != getattr(L, k)[: L.n_agents]).sum()) for k in ("Q", "Qmax", "F", "E", "visited")}


def test_fifty_learning_episodes_in_an_fmi_loop_are_airjets_loop_bit_for_bit(learning, reference, tmp_path):
    _, fmu, _, _ = learning
    runs, L = reference
    fmi, tables = cells.run_learning_fmpy(find_fmu("surface"), fmu, READING, EPISODES, tmp_path)
    assert len(fmi) == EPISODES
    for k, (a, b) in enumerate(zip(fmi, runs)):
        # the FMU loop runs the one step in which the cells find the episode over: one period more than AirJet's
        assert len(a["valves"]) == len(b["valves"]) + 1, k
        assert a["valves"][:-1].tobytes() == b["valves"].tobytes(), f"episode {k}: commands"
        assert a["state"][:-1].tobytes() == b["state"].tobytes(), f"episode {k}: states"
    t = read_tables(tables)
    assert (t["episodes"] == EPISODES).all()
    assert _tables_equal(t, L) == dict.fromkeys(("Q", "Qmax", "F", "E", "visited"), 0)
    assert (t["greedy"] == L.last_greedy[: L.n_agents]).all()
    assert sum(len(b["valves"]) for b in runs) > 1000 and np.abs(L.Q).max() > 0  # the episodes learned


def test_fifty_learning_episodes_in_libcosim_give_airjets_commands(learning, reference, tmp_path):
    _, _, ssp, _ = learning
    runs, L = reference
    starts = [cells.episode_parameters(READING, 1, k) for k in range(EPISODES)]
    fmi, tables = cells.run_learning_libcosim(ssp, starts, tmp_path)
    worst = 0.0
    for k, (a, b) in enumerate(zip(fmi, runs)):
        assert len(a["valves"]) == len(b["valves"]) + 1, k
        assert a["valves"][:-1].tobytes() == b["valves"].tobytes(), f"episode {k}: commands"
        worst = max(worst, float(np.abs(a["state"][:-1] - b["state"]).max()))
    # libcosim's clock keeps integer nanoseconds: its communication points are not k * 0.01 s to the bit, and the
    # plant integrates to them (measured: 9.5e-10 mm over the 50 episodes)
    assert worst < 1e-8, worst
    t = read_tables(tables)
    for name in ("Q", "Qmax", "E"):
        assert np.allclose(t[name], getattr(L, name)[: L.n_agents], rtol=1e-11, atol=1e-12), name
    assert (t["visited"] == L.visited[: L.n_agents]).all() and (t["episodes"] == EPISODES).all()


def _slave(fmu: Path, folder: str, name: str = "ctrl") -> FMU2Slave:
    md = read_model_description(str(fmu), validate=False)
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    return s


def _vrs(fmu: Path) -> dict:
    return {v.name: v.valueReference for v in read_model_description(str(fmu), validate=False).modelVariables}


def _drive(s: FMU2Slave, vr: dict, rng, steps: int, start: int = 0) -> list[list[int]]:
    """Random detector bits and positions inside the surface; the valves after each step."""
    sensors = [vr[f"sensor[{j + 1}]"] for j in range(100)]
    valves = [vr[f"valve[{i + 1}]"] for i in range(96)]
    out = []
    for k in range(start, start + steps):
        s.setBoolean(sensors, [bool(b) for b in rng.random(100) < 0.2])
        s.setReal([vr["x"], vr["y"]], [0.0075 + 0.001 * math.sin(k), 0.0075])
        s.doStep(k * 0.01, 0.01)
        out.append(s.getInteger(valves))
    return out


def test_the_fmu_state_holds_the_tables(learning, tmp_path):
    _, fmu, _, _ = learning
    folder = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    vr = _vrs(fmu)
    whole = _slave(fmu, folder, "whole")
    whole.enterInitializationMode()
    whole.exitInitializationMode()
    straight = _drive(whole, vr, np.random.default_rng(3), 80)
    # the same first 40 steps, then: state out, serialized, into a fresh instance, which goes on
    again = _slave(fmu, folder, "again")
    again.enterInitializationMode()
    again.exitInitializationMode()
    rng = np.random.default_rng(3)
    head = _drive(again, vr, rng, 40)
    state = again.getFMUstate()
    blob = again.serializeFMUstate(state)
    again.freeFMUstate(state)
    fresh = _slave(fmu, folder, "fresh")
    fresh.enterInitializationMode()
    fresh.exitInitializationMode()
    restored = fresh.deSerializeFMUstate(blob)
    fresh.setFMUstate(restored)
    fresh.freeFMUstate(restored)
    tail = _drive(fresh, vr, rng, 40, start=40)
    assert head + tail == straight
    assert any(any(v != 0 for v in row) for row in straight), "the cells never opened a valve: the test tests nothing"
    for s in (whole, again, fresh):
        s.terminate()
        s.freeInstance()


def test_tables_files_that_do_not_fit_are_refused(learning, tmp_path):
    """Learning FMU, `tables_in` missing, truncated, one byte too long or foreign: fmi2Error at initialization."""
    _, fmu, _, _ = learning
    folder = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    vr = _vrs(fmu)
    good = tmp_path / "good.bin"
    s = _slave(fmu, folder)
    s.setString([vr["tables_out"]], [str(good)])
    s.enterInitializationMode()
    s.exitInitializationMode()
    _drive(s, vr, np.random.default_rng(1), 5)
    s.terminate()  # the episode has not ended: fmi2Terminate writes the file
    s.freeInstance()
    assert good.stat().st_size > 96 * 3000 and not Path(str(good) + ".part").exists()
    (tmp_path / "short.bin").write_bytes(good.read_bytes()[:-1])
    (tmp_path / "long.bin").write_bytes(good.read_bytes() + b"\0")
    (tmp_path / "foreign.bin").write_bytes(b"\1" * good.stat().st_size)
    for bad in ("missing.bin", "short.bin", "long.bin", "foreign.bin"):
        s = _slave(fmu, folder)
        s.setString([vr["tables_in"]], [str(tmp_path / bad)])
        s.enterInitializationMode()
        with pytest.raises(Exception, match="fmi2ExitInitializationMode"):
            s.exitInitializationMode()
        s.freeInstance()
    s = _slave(fmu, folder)  # and the good one is taken
    s.setString([vr["tables_in"]], [str(good)])
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.terminate()
    s.freeInstance()


# -- hostile call sequences -------------------------------------------------------------------------

COVERAGE: Counter = Counter()


class _Mirror:
    """The FMU's run as fmi2_learning.c's header comment states it, over 96 C cells driven from Python (the oracle)."""

    def __init__(self, ctl, layout):
        self.ctl, self.layout = ctl, layout
        self.reset()

    def reset(self):
        lib = library()
        self.cells = [LearningCell(lib, self.ctl.learners, i, (1,), decide=self.ctl.decide, start="fresh")
                      for i in range(self.layout.n_nozzles)]
        self.seed, self.max_periods, self.steps, self.started, self.done = 1, 1000, 0, False, False
        self.valves = [0] * self.layout.n_nozzles

    def begin(self):
        for c in self.cells:
            c._cell.key_words[0] = self.seed

    def step(self, sensors, x, y):
        area, xt = self.layout.area, 0.5 * (self.layout.area[0] + self.layout.area[1])
        x, y = x * 1e3, y * 1e3
        self.steps += 1
        if self.steps == 1 or self.done:
            return
        left = not (area[0] <= x <= area[1] and area[2] <= y <= area[3])
        if not self.started:
            if left or self.steps - 1 >= self.max_periods:
                self.done = True
                return
            flags, reward, self.started = CELL_FLAGS["start"], 0.0, True
        else:
            reward = (10.0 * math.exp(-((x - xt) * (x - xt)) / 2.0) if y >= area[3]
                      else (-3.0 if (x < area[0] or x > area[1] or y < area[2]) else 0.0))
            limit = not left and self.steps - 1 >= self.max_periods
            flags = (CELL_FLAGS["end"] | (CELL_FLAGS["terminal"] if left else 0)) if (left or limit) else 0
            self.done = bool(flags)
        view = self.layout.view
        for i, c in enumerate(self.cells):
            bits = sum(1 << b for b in range(5) if view[i, b] >= 0 and sensors[view[i, b]])
            self.valves[i] = c.period(bits, reward, flags)


def _machine(fmu: Path, ctl):
    md = read_model_description(str(fmu))
    folder = extract(str(fmu), unzipdir=scratch.folder("fuzz"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    layout = fmu_layout("surface")
    sensors = [vr[f"sensor[{j + 1}]"] for j in range(layout.n_detectors)]
    valves = [vr[f"valve[{i + 1}]"] for i in range(layout.n_nozzles)]
    all_vr = sorted(vr.values())

    class LearningFuzz(CheckedCalls, RuleBasedStateMachine):
        ONLY_IN, COVERAGE = ONLY_IN2, COVERAGE

        @initialize()
        def start(self):
            self.s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName="fuzzed")
            self.s.instantiate(callbacks=CALLBACKS)
            self.f, self.c = self.s._functions, self.s.component
            self.state, self.time = INSTANTIATED, 0.0
            self.inputs, self.xy = np.zeros(len(sensors), bool), [0.0075, 0.0075]
            self.mirror = _Mirror(ctl, layout)
            self.saved = []

        def teardown(self):
            if hasattr(self, "c"):
                for st_ in self.saved:
                    self.f["fmi2FreeFMUstate"](self.c, ctypes.byref(st_[0]))
                self.f["fmi2FreeInstance"](self.c)

        @rule()
        def setup_and_initialize(self):
            if self.initialize2():
                self.mirror.begin()

        @rule(h=st.sampled_from([0.01, 0.01, 0.01, 0.0, -0.01, math.nan, math.inf]))
        def do_step(self, h):
            valid = h > 0 and not math.isinf(h) if not math.isnan(h) else False
            status = self.call("fmi2DoStep", self.c, self.time, h, 1, valid=valid)
            if status == OK:
                self.mirror.step(self.inputs, *self.xy)
                self.time += h
                out = (ctypes.c_int * len(valves))()
                assert self.call("fmi2GetInteger", self.c, (VR * len(valves))(*valves), len(valves), out) == OK
                assert list(out) == self.mirror.valves
                done = ctypes.c_int()
                self.call("fmi2GetBoolean", self.c, (VR * 1)(vr["done"]), 1, ctypes.byref(done))
                assert bool(done.value) == self.mirror.done

        @rule()
        def terminate(self):
            if self.call("fmi2Terminate", self.c) == OK:
                self.state = TERMINATED

        @rule()
        def reset(self):
            assert self.call("fmi2Reset", self.c) == OK
            self.state, self.time = INSTANTIATED, 0.0
            self.inputs[:] = False
            self.mirror.reset()

        @rule(bits=st.lists(st.booleans(), min_size=len(sensors), max_size=len(sensors)))
        def set_sensors(self, bits):
            arr = (ctypes.c_int * len(sensors))(*bits)
            if self.call("fmi2SetBoolean", self.c, (VR * len(sensors))(*sensors), len(sensors), arr) == OK:
                self.inputs[:] = bits

        @rule(x=st.sampled_from([0.0075, 0.0, 0.0149, -1.0, 0.016, math.nan, math.inf]),
              y=st.sampled_from([0.0075, 0.0149, 0.0151, -0.001, math.nan]))
        def set_position(self, x, y):
            if self.call("fmi2SetReal", self.c, (VR * 2)(vr["x"], vr["y"]), 2, (ctypes.c_double * 2)(x, y)) == OK:
                self.xy = [x, y]

        @rule(seed=st.sampled_from([0, 1, 7, -1, 2**31 - 1]), limit=st.sampled_from([1, 3, 1000, 0, -5]))
        def set_parameters(self, seed, limit):
            refs = (VR * 2)(vr["seed"], vr["max_periods"])
            status = self.call("fmi2SetInteger", self.c, refs, 2, (ctypes.c_int * 2)(seed, limit))
            if status == OK:
                assert self.state in (INSTANTIATED, INIT) and seed >= 0 and limit >= 1
                self.mirror.seed, self.mirror.max_periods = seed, limit
            else:
                assert status == ERROR

        @rule(path=st.sampled_from(["", "/nonexistent/dir/t.bin", "x" * 2000]), which=st.sampled_from(
            ["tables_in", "tables_out"]))
        def set_tables_path(self, path, which):
            status = self.call("fmi2SetString", self.c, (VR * 1)(vr[which]), 1, (ctypes.c_char_p * 1)(path.encode()))
            if status == OK and path and which == "tables_in":  # a file that is not there: refused at initialization
                self.call("fmi2SetString", self.c, (VR * 1)(vr[which]), 1, (ctypes.c_char_p * 1)(b""))
            if status == OK and path and which == "tables_out":
                self.call("fmi2SetString", self.c, (VR * 1)(vr[which]), 1, (ctypes.c_char_p * 1)(b""))

        @rule(refs=st.lists(st.one_of(st.sampled_from(all_vr), st.integers(0, 2**32 - 1)), max_size=3),
              kind=st.sampled_from(["Real", "Integer", "Boolean", "String"]), null=st.booleans())
        def hostile_get(self, refs, kind, null):
            n = len(refs)
            buf = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int,
                   "String": ctypes.c_char_p}[kind] * max(1, n)
            self.call(f"fmi2Get{kind}", self.c, None if null else (VR * max(1, n))(*refs), n, None if null else buf())

        @rule(refs=st.lists(st.integers(0, 2**32 - 1).filter(lambda v: v > 400), min_size=1, max_size=3),
              kind=st.sampled_from(["Real", "Integer", "Boolean", "String"]))
        def hostile_set(self, refs, kind):
            n = len(refs)
            buf = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int,
                   "String": ctypes.c_char_p}[kind] * n
            assert self.call(f"fmi2Set{kind}", self.c, (VR * n)(*refs), n, buf()) == ERROR

        @rule()
        def save_state(self):
            s = ctypes.c_void_p()
            if self.call("fmi2GetFMUstate", self.c, ctypes.byref(s)) == OK:
                self.saved.append((s, copy.deepcopy(self._mirror_state())))

        @rule(data=st.data())
        def restore_state(self, data):
            if not self.saved:
                return
            s, m = data.draw(st.sampled_from(self.saved))
            if self.call("fmi2SetFMUstate", self.c, s) == OK:
                self._restore_mirror(m)

        @rule(data=st.data())
        def serialize_round_trip(self, data):
            if not self.saved:
                return
            s, m = data.draw(st.sampled_from(self.saved))
            size = ctypes.c_size_t()
            assert self.call("fmi2SerializedFMUstateSize", self.c, s, ctypes.byref(size)) == OK
            buf = (ctypes.c_char * size.value)()
            assert self.call("fmi2SerializeFMUstate", self.c, s, buf, size.value) == OK
            cut = data.draw(st.sampled_from([size.value, size.value - 1, 16]))
            back = ctypes.c_void_p()
            status = self.call("fmi2DeSerializeFMUstate", self.c, buf, cut, ctypes.byref(back))
            assert (status == OK) == (cut == size.value)
            if status == OK:
                self.saved.append((back, m))

        @rule(handle=st.sampled_from([None, 0x10, 0xDEADBEEF]))
        def garbage_handles(self, handle):
            assert self.f["fmi2DoStep"](handle, 0.0, 0.01, 1) == ERROR
            assert self.f["fmi2Reset"](handle) == ERROR
            assert self.call("fmi2SetFMUstate", self.c, handle) == ERROR

        def _mirror_state(self):
            m = self.mirror
            return {"cells": [bytes(c._cell) for c in m.cells], **{k: getattr(m, k) for k in (
                "seed", "max_periods", "steps", "started", "done")}, "valves": list(m.valves),
                "mode": self.state}  # an FMU state holds the FMU's mode (issue 40)

        def _restore_mirror(self, saved):
            m = self.mirror
            for c, raw in zip(m.cells, saved["cells"]):
                ctypes.memmove(ctypes.addressof(c._cell), raw, len(raw))
            for k in ("seed", "max_periods", "steps", "started", "done"):
                setattr(m, k, saved[k])
            m.valves = list(saved["valves"])
            self.state = saved["mode"]

    return LearningFuzz


def test_learning_fmu_call_sequences_never_crash_and_learn_as_the_c_cells(learning):
    """Learning FMU, hostile call sequences (states, handles, value references, FMU states cut short): an error
    status, never a crash; its commands stay those of 96 C cells."""
    ctl, fmu, _, _ = learning
    run_state_machine_as_test(_machine(fmu, ctl), settings=settings(
        max_examples=60, stateful_step_count=40, deadline=None, derandomize=True,
        suppress_health_check=list(HealthCheck)))
    for name in ("fmi2DoStep", "fmi2SetInteger", "fmi2SetFMUstate", "fmi2DeSerializeFMUstate"):
        assert COVERAGE[name, OK] and COVERAGE[name, ERROR], (name, COVERAGE[name, OK], COVERAGE[name, ERROR])
    assert episode_key(1, 0) != episode_key(0, 0)  # the seed parameter names other episodes (the mirror's words)


def test_the_exported_learning_loop_runs_in_libcosim_as_its_readme_says(tmp_path):
    """`airjet export --as ssp --learning`: the SSP, run episode by episode from episodes.csv, gives reference.npz."""
    import csv
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", "--as", "ssp", "--learning", "--learner",
                        "hysteretic", "--episodes", "4", "--seed", "5", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, cwd=root)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "o"
    with open(out / "episodes.csv") as f:
        rows = [{k: (int(v) if k == "seed" else float(v)) for k, v in row.items() if k != "episode"}
                for row in csv.DictReader(f)]
    ref = np.load(out / "reference.npz")
    runs, tables = cells.run_learning_libcosim(out / "AirJetLearningLoop.ssp", rows, tmp_path, seed=5)
    for k, run in enumerate(runs):
        assert run["valves"][:-1].tobytes() == ref[f"valves_{k}"].tobytes(), k
    assert np.allclose(read_tables(tables)["Q"], ref["tables_Q"], rtol=1e-11, atol=1e-12)
    assert "tables_in" in (out / "README.md").read_text()


@pytest.fixture(scope="module")
def per_cell(learning):
    ctl, _, _, tmp = learning
    cell = cells.build_learning_fmu(tmp / "AirJetLearningCell.fmu", ctl, READING, continues=False,
                                    kind="AirJetLearningCell")
    reward = cells.build_learning_fmu(tmp / "AirJetReward.fmu", ctl, READING, continues=False, kind="AirJetReward")
    return cell, reward, cells.per_cell_ssp(tmp / "cells.ssp", cell, reward, READING)


def test_one_fmu_per_cell_in_libcosim_learns_as_airjets_loop_with_the_rewards_period(learning, per_cell, tmp_path):
    """98 FMUs (the plant, the reward, 96 cells) in libcosim, 50 episodes: the commands of AirJet's loop under
    command_delay = 2 (the reward FMU's output lags the detectors by a period in a Jacobi master) every period."""
    ctl = copy.deepcopy(learning[0])
    runs = cells.native_learning(ctl, READING, EPISODES, command_delay=2)
    starts = [cells.episode_parameters(READING, 1, k) for k in range(EPISODES)]
    fmi, tables = cells.run_per_cell_libcosim(per_cell[2], starts, tmp_path)
    worst = 0.0
    for k, (a, b) in enumerate(zip(fmi, runs)):
        # the cells make the episode's last call two steps after the plant's last period of it
        assert len(a["valves"]) == len(b["valves"]) + 2, k
        assert a["valves"][:-2].tobytes() == b["valves"].tobytes(), f"episode {k}: commands"
        worst = max(worst, float(np.abs(a["state"][:-2] - b["state"]).max()))
    assert worst < 1e-8, worst  # libcosim's nanosecond clock, as for the one-FMU loop
    t = read_cell_tables(tables)
    L = ctl.learners
    assert (t["episodes"] == EPISODES).all() and (t["visited"] == L.visited[: L.n_agents]).all()
    for name in ("Q", "Qmax", "E"):
        assert np.allclose(t[name], getattr(L, name)[: L.n_agents], rtol=1e-11, atol=1e-12), name
    assert (t["greedy"] == L.last_greedy[: L.n_agents]).all()


def test_the_per_cell_fmus_refuse_what_they_cannot_be(per_cell, tmp_path):
    """Learning cell FMU, `cell` off the surface, `flags` over 7, a fixed parameter while stepping; reward FMU,
    `max_periods` 0: fmi2Error."""
    cell, reward, _ = per_cell
    folder = extract(str(cell), unzipdir=str(tmp_path / "c"))
    vr = _vrs(cell)
    s = _slave(cell, folder)
    with pytest.raises(Exception, match="fmi2SetInteger"):
        s.setInteger([vr["cell"]], [96])  # the surface has cells 0 .. 95
    with pytest.raises(Exception, match="fmi2SetInteger"):
        s.setInteger([vr["flags"]], [8])
    s.setInteger([vr["cell"]], [95])
    s.enterInitializationMode()
    s.exitInitializationMode()
    with pytest.raises(Exception, match="fmi2SetInteger"):
        s.setInteger([vr["cell"]], [3])  # fixed: not while stepping
    s.terminate()
    s.freeInstance()
    folder = extract(str(reward), unzipdir=str(tmp_path / "r"))
    vr = _vrs(reward)
    r = _slave(reward, folder)
    with pytest.raises(Exception, match="fmi2SetInteger"):
        r.setInteger([vr["max_periods"]], [0])
    r.enterInitializationMode()
    r.exitInitializationMode()
    calls = []
    for k, y in enumerate([0.0075, 0.0075, 0.0075, 0.0160]):  # the centre leaves the surface northwards
        r.setReal([vr["x"], vr["y"]], [0.0075, y])
        r.doStep(k * 0.01, 0.01)
        calls.append((r.getBoolean([vr["call"]])[0], r.getInteger([vr["flags"]])[0], r.getReal([vr["reward"]])[0]))
    assert calls == [(False, 0, 0.0), (True, CELL_FLAGS["start"], 0.0), (True, 0, 0.0),
                     (True, CELL_FLAGS["end"] | CELL_FLAGS["terminal"], 10.0)]
    r.terminate()
    r.freeInstance()


def test_the_first_learning_episode_in_fmpys_ssp_runner_gives_airjets_commands(learning, reference):
    """fmpy's ``simulate_ssp`` (its parameter sets take no String: one episode, from fresh tables)."""
    _, _, ssp, _ = learning
    runs, _ = reference
    n = len(runs[0]["valves"])
    r = cells.run_learning_fmpy_ssp(ssp, cells.episode_parameters(READING, 1, 0), n)
    assert r["valves"].tobytes() == runs[0]["valves"].tobytes()
    assert np.abs(r["state"] - runs[0]["state"]).max() < 1e-8  # its clock adds the step to a float
    assert np.isin(runs[0]["valves"], (-1, 1)).any()


def test_fifty_learning_episodes_of_the_fmi3_learning_fmu_are_airjets_loop_bit_for_bit(learning, reference, tmp_path):
    """FMI 3.0: the learning FMU (sensor and valve arrays) with the plant's FMI 3.0 build, fmpy's FMU3Slave."""
    ctl, _, _, tmp = learning
    plant3 = Path(find_fmu("surface")).parent / "fmi3" / "AirJetSurface.fmu"
    if not plant3.exists():
        pytest.skip(f"{plant3}: the plant's FMI 3.0 build is not there (make fmus builds it)")
    fmu3 = cells.build_learning_fmu(tmp / "AirJetLearningController3.fmu", ctl, READING, continues=False,
                                    kind="AirJetLearningController3")
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu3)) == []
    runs, L = reference
    starts = [cells.episode_parameters(READING, 1, k) for k in range(EPISODES)]
    fmi, tables = cells.run_learning_fmi3(plant3, fmu3, starts, tmp_path)
    for k, (a, b) in enumerate(zip(fmi, runs)):
        assert a["valves"][:-1].tobytes() == b["valves"].tobytes(), f"episode {k}: commands"
        assert a["state"][:-1].tobytes() == b["state"].tobytes(), f"episode {k}: states"
    t = read_tables(tables)
    assert _tables_equal(t, L) == dict.fromkeys(("Q", "Qmax", "F", "E", "visited"), 0)


def test_the_fmi3_fmu_state_holds_the_tables(learning, tmp_path):
    """FMI 3.0: a run's state out, serialized, into a fresh instance, continued: the run that was not interrupted."""
    from fmpy.fmi3 import FMU3Slave

    ctl, _, _, tmp = learning
    fmu3 = cells.build_learning_fmu(tmp_path / "l3.fmu", ctl, READING, continues=False,
                                    kind="AirJetLearningController3")
    md = read_model_description(str(fmu3), validate=False)
    folder = extract(str(fmu3), unzipdir=str(tmp_path / "x"))
    vr = {v.name: v.valueReference for v in md.modelVariables}

    def slave(name):
        s = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        s.instantiate()
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        return s

    def drive(s, rng, steps, start=0):
        out = []
        for k in range(start, start + steps):
            s.setBoolean([vr["sensor"]], [bool(b) for b in rng.random(100) < 0.2])
            s.setFloat64([vr["x"], vr["y"]], [0.0075 + 0.001 * math.sin(k), 0.0075])
            s.doStep(k * 0.01, 0.01)
            out.append(list(s.getInt8([vr["valve"]], nValues=96)))
        return out

    whole = slave("whole")
    straight = drive(whole, np.random.default_rng(3), 60)
    again, rng = slave("again"), np.random.default_rng(3)
    head = drive(again, rng, 30)
    state = again.getFMUState()
    blob = again.serializeFMUState(state)
    again.freeFMUState(state)
    fresh = slave("fresh")
    restored = fresh.deserializeFMUState(blob)
    fresh.setFMUState(restored)
    fresh.freeFMUState(restored)
    assert head + drive(fresh, rng, 30, start=30) == straight
    assert any(any(v != 0 for v in row) for row in straight)
    assert fresh.getFloat64([vr["time"]])[0] == pytest.approx(0.6)
    for s in (whole, again, fresh):
        s.terminate()
        s.freeInstance()
