"""Call-sequence fuzzing of an exported controller FMU (FMI 2.0), the new FMI entry point of ``airjet export``.

A fully decentralized controller (random frozen tables over the surface's 100 detectors and 96
valves) is built into its FMU, and hypothesis drives the raw FMI 2.0 functions in random orders:
unknown value references, NULL arrays, the outputs set, setString, steps of every sign, FMU states
taken, serialized, restored (an older one too) and freed, the functions it does not provide, calls in
every state.  Every call returns a status,
never fmi2Fatal; fmi2EnterInitializationMode, fmi2ExitInitializationMode and fmi2DoStep are
refused outside their states (FMI 2.0, section 4.2.4); and after every accepted step from the
second on, the valve outputs are the Python controller's commands for the detector inputs set
(the FMU's timing, co_sim.interop.export).
"""

from __future__ import annotations

import ctypes
import math
from collections import Counter

import numpy as np
import pytest
from fmi_fuzz import ERROR, INIT, INSTANTIATED, OK, ONLY_IN2, TERMINATED, CheckedCalls
from fmi_fuzz import QUIET_CALLBACKS as CALLBACKS
from fmi_fuzz import STEP2 as STEP
from fmi_fuzz import VR2 as VR
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, rule, run_state_machine_as_test

from airjet_ctrl import scratch
from airjet_ctrl.frozen import FrozenLocalPolicy
from airjet_gen import controllers as gen
from co_sim.core.master import Simulation
from co_sim.core.tasks import get_task
from co_sim.interop import export as partner

COVERAGE: Counter = Counter()


@pytest.fixture(scope="module")
def controller_fmu(tmp_path_factory):
    with Simulation(get_task("conveying-local")) as sim:
        layout, period = sim.layout, sim.period
    commands = np.random.default_rng(11).integers(-1, 2, (layout.n_nozzles, 32))
    commands[:, 0] = 0
    policy = FrozenLocalPolicy(commands, layout)
    tmp = tmp_path_factory.mktemp("controller")
    fmu = gen.build_fmu(policy, tmp / "c.fmu", {"source": "fuzz"}, partner._fmi2_include(), period=period,
                        work=tmp / "work")
    return fmu, policy


def _machine(fmu, policy):
    md = read_model_description(str(fmu))
    period = float(md.defaultExperiment.stepSize)
    folder = extract(str(fmu), unzipdir=scratch.folder("fuzz"))
    sensors = [v.valueReference for v in md.modelVariables if v.name.startswith("sensor[")]
    valves = [v.valueReference for v in md.modelVariables if v.name.startswith("valve[")]
    all_vr = sensors + valves

    class ControllerFuzz(CheckedCalls, RuleBasedStateMachine):
        ONLY_IN, COVERAGE, UNKNOWN_AFTER = ONLY_IN2, COVERAGE, ("fmi2DoStep",)

        @initialize()
        def start(self):
            self.s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier="AirJetController",
                               instanceName="fuzzed")
            self.s.instantiate(callbacks=CALLBACKS)
            self.f, self.c = self.s._functions, self.s.component
            self.state, self.time, self.steps = INSTANTIATED, 0.0, 0
            self.inputs = np.zeros(len(sensors), bool)

        def teardown(self):
            if hasattr(self, "snapshot"):
                self.f["fmi2FreeFMUstate"](self.c, ctypes.byref(ctypes.c_void_p(self.snapshot[0])))
            if hasattr(self, "c"):
                self.f["fmi2FreeInstance"](self.c)

        @rule(periods=st.integers(0, 3))
        def setup_and_initialize(self, periods):
            """Initialized, then stepped a few periods (hypothesis's swarm of rules may leave do_step out)."""
            if self.initialize2():
                for _ in range(periods):
                    self.do_step(0.01)

        @rule()
        def enter_init(self):
            if self.call("fmi2EnterInitializationMode", self.c) == OK:
                self.state = INIT

        @rule()
        def exit_init(self):
            if self.call("fmi2ExitInitializationMode", self.c) == OK:
                self.state = STEP

        @rule(h=st.sampled_from([0.01, 0.01, 0.02, 0.0, -0.01, math.nan, math.inf]))
        def do_step(self, h):
            valid = h > 0 and not math.isinf(h) if not math.isnan(h) else False
            status = self.call("fmi2DoStep", self.c, self.time, h, 1, valid=valid)
            if status == OK:  # the sample instants of [t, t + h), t on the grid: h / T of them
                self.state, self.steps = STEP, self.steps + round(h / period)
                self.time += h
                out = (ctypes.c_int * len(valves))()
                assert self.call("fmi2GetInteger", self.c, (VR * len(valves))(*valves), len(valves), out) == OK
                want = policy.act(self.inputs) if self.steps > 1 else np.zeros(len(valves), int)
                assert list(out) == want.tolist()

        @rule()
        def terminate(self):
            if self.call("fmi2Terminate", self.c) == OK:
                self.state = TERMINATED

        @rule()
        def reset(self):
            assert self.call("fmi2Reset", self.c) == OK
            self.state, self.time, self.steps = INSTANTIATED, 0.0, 0
            self.inputs[:] = False

        @rule(bits=st.lists(st.booleans(), min_size=len(sensors), max_size=len(sensors)))
        def set_sensors(self, bits):
            arr = (ctypes.c_int * len(sensors))(*bits)
            if self.call("fmi2SetBoolean", self.c, (VR * len(sensors))(*sensors), len(sensors), arr) == OK:
                self.inputs[:] = bits

        @rule(refs=st.lists(st.one_of(st.sampled_from(all_vr), st.integers(0, 2**32 - 1)), max_size=3),
              kind=st.sampled_from(["Real", "Integer", "Boolean", "String"]), get=st.booleans(), null=st.booleans())
        def hostile_value_call(self, refs, kind, get, null):
            n = len(refs)
            buf = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int,
                   "String": ctypes.c_char_p}[kind] * max(1, n)
            self.call(f"fmi2{'Get' if get else 'Set'}{kind}", self.c, None if null else (VR * max(1, n))(*refs), n,
                      None if null else buf())

        @rule(restore=st.booleans())
        def fmu_state(self, restore):
            """A state taken (kept as the model's snapshot), or the snapshot serialized, deserialized into a new
            state and restored: the model goes back to the snapshot's mode and step count."""
            if not restore or not hasattr(self, "snapshot"):
                s = ctypes.c_void_p(getattr(self, "snapshot", (None,))[0])
                assert self.call("fmi2GetFMUstate", self.c, ctypes.byref(s)) == OK  # any state, the old one reused
                self.snapshot = (s.value, self.state, self.steps)
                return
            s, n = ctypes.c_void_p(self.snapshot[0]), ctypes.c_size_t()
            assert self.call("fmi2SerializedFMUstateSize", self.c, s, ctypes.byref(n)) == OK
            blob = (ctypes.c_char * n.value)()
            assert self.call("fmi2SerializeFMUstate", self.c, s, blob, n) == OK
            copy = ctypes.c_void_p()
            assert self.call("fmi2DeSerializeFMUstate", self.c, blob, n, ctypes.byref(copy)) == OK
            assert self.call("fmi2SetFMUstate", self.c, copy) == OK
            assert self.call("fmi2FreeFMUstate", self.c, ctypes.byref(copy)) == OK and copy.value is None
            self.state, self.steps = self.snapshot[1:]

        @rule(name=st.sampled_from(["fmi2CancelStep", "fmi2GetStatus"]))
        def unsupported(self, name):
            if name == "fmi2CancelStep":
                assert self.call(name, self.c) == ERROR
            else:
                out = ctypes.c_int()
                assert self.call(name, self.c, 0, ctypes.byref(out)) == ERROR

        @rule(handle=st.sampled_from([None, 0x10, 0xDEADBEEF]))
        def garbage_instance(self, handle):
            assert self.f["fmi2DoStep"](handle, 0.0, 0.01, 1) == ERROR
            assert self.f["fmi2Reset"](handle) == ERROR

    return ControllerFuzz


def test_controller_fmu_call_sequences_never_crash_and_give_the_python_commands(controller_fmu):
    fmu, policy = controller_fmu
    run_state_machine_as_test(_machine(fmu, policy), settings=settings(
        max_examples=120, stateful_step_count=30, deadline=None, derandomize=True,
        suppress_health_check=list(HealthCheck)))
    for name in ("fmi2DoStep", "fmi2EnterInitializationMode", "fmi2SetBoolean", "fmi2SetFMUstate"):
        assert COVERAGE[name, OK] and (COVERAGE[name, ERROR] or name == "fmi2SetFMUstate"), (name, COVERAGE[name, OK])
    print(f"\n{sum(v for k, v in COVERAGE.items() if isinstance(k, str))} calls to the controller FMU")
