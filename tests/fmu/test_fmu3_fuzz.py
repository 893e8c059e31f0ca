"""Call-sequence fuzzing of the FMI 3.0 API (hypothesis, stateful), as ``test_fmu_fuzz.py`` does for FMI 2.0.

Random orders of the FMI 3.0 functions on a raw instance of the surface FMU, with hostile
arguments: unknown value references, the time and outputs set, values NaN, infinite, huge,
valve arrays of the wrong size or out of range, NULL arrays, ``nValues`` that do not match,
steps of every sign and size and communication points off the FMU's time, FMU states taken,
overwritten, restored, freed, freed twice, serialized, damaged and deserialized, garbage state
handles, unknown log categories and the functions the FMU does not provide.

Every call must return a status (never fmi3Fatal) and the process must survive (the ASan and
UBSan build runs this file too, ``tests/test_reliability.py``).  The calling sequence is checked
against the FMI 3.0 co-simulation state machine for the functions whose states it fixes
without doubt: fmi3EnterInitializationMode in Instantiated, fmi3ExitInitializationMode in
Initialization Mode, fmi3DoStep and fmi3Terminate in Step Mode: called elsewhere they return
fmi3Error and change nothing; called there with valid arguments they succeed and move the
state.  After an fmi3Error the instance must still reset.  A second instance, stepped before
and after the run, must not be affected.  ``AIRJET_FUZZ3_EXAMPLES`` (default 150) sets the
number of examples, derandomized in CI.
"""

from __future__ import annotations

import ctypes
import math
import os
from collections import Counter

import numpy as np
from conftest import BUILD
from fmi_fuzz import ERROR, INIT, INSTANTIATED, OK, ONLY_IN3, TERMINATED, UNKNOWN, CheckedCalls
from fmi_fuzz import STEP3 as STEP
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, precondition, rule, run_state_machine_as_test

from airjet_ctrl import scratch

EXAMPLES = int(os.environ.get("AIRJET_FUZZ3_EXAMPLES", "150"))
PATH = BUILD / "fmi3" / "AirJetStrip.fmu"  # the smaller model: more calls per second
MD = read_model_description(str(PATH))
FOLDER = extract(str(PATH), unzipdir=scratch.folder("fuzz3"))
VARS = {v.name: v for v in MD.modelVariables}
N_VALVES = int(VARS["valve"].dimensions[0].start)
N_SENSORS = int(VARS["sensor"].dimensions[0].start)
FLOAT_VR = [v.valueReference for v in MD.modelVariables if v.type == "Float64"]
ALL_VR = [v.valueReference for v in MD.modelVariables]
VR = ctypes.c_uint32
floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1e-300, 1e300, 7e-3]))
vrs = st.one_of(st.sampled_from(ALL_VR), st.integers(min_value=0, max_value=2**32 - 1))
COVERAGE: Counter = Counter()


def new_slave(name: str) -> FMU3Slave:
    s = FMU3Slave(guid=MD.guid, unzipDirectory=FOLDER, modelIdentifier=MD.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate(loggingOn=False, logMessage=lambda *a: None)
    return s


def reference_run(s: FMU3Slave) -> list[float]:
    """A fixed short run of an instance (reset first): its y after each step."""
    f, c = s._functions, s.component
    assert f["fmi3Reset"](c) == OK
    assert f["fmi3EnterInitializationMode"](c, False, 0.0, 0.0, False, 0.0) == OK
    assert f["fmi3ExitInitializationMode"](c) == OK
    valves = (ctypes.c_int8 * N_VALVES)(*([1] * N_VALVES))
    flags = [ctypes.c_bool() for _ in range(3)] + [ctypes.c_double()]
    y = (VR * 1)(VARS["y"].valueReference)
    out = (ctypes.c_double * 1)()
    ys = []
    for k in range(10):
        assert f["fmi3SetInt8"](c, (VR * 1)(VARS["valve"].valueReference), 1, valves, N_VALVES) == OK
        assert f["fmi3DoStep"](c, k * 0.01, 0.01, True, *(ctypes.byref(x) for x in flags)) == OK
        assert f["fmi3GetFloat64"](c, y, 1, out, 1) == OK
        ys.append(out[0])
    return ys


WITNESS = new_slave("witness")
REFERENCE = reference_run(WITNESS)


class FMI3Fuzz(CheckedCalls, RuleBasedStateMachine):
    # after any error the standard leaves the mode to the FMU (a refusal or the error state): reset to know
    ONLY_IN, COVERAGE, UNKNOWN_AFTER = ONLY_IN3, COVERAGE, None

    @initialize()
    def start(self):
        self.s = new_slave("fuzzed")
        self.f, self.c = self.s._functions, self.s.component
        self.state, self.time = INSTANTIATED, 0.0
        self.states: list[ctypes.c_void_p] = []  # taken; some freed since (kept: hostile reuse)

    def teardown(self):
        if hasattr(self, "s"):
            self.s.freeInstance()

    # --- the calling sequence --------------------------------------------------------------
    @rule(start_time=st.sampled_from([0.0, 0.0, 1.0, -1.0, math.nan]), tolerance=st.sampled_from([0.0, 1e-6, 2.0]),
          tol_defined=st.booleans())
    def enter_init(self, start_time, tolerance, tol_defined):
        valid = self.state == INSTANTIATED and start_time == 0.0 and (not tol_defined or 0.0 < tolerance < 1.0)
        st_ = self.call("fmi3EnterInitializationMode", self.c, tol_defined, tolerance, start_time, False, 0.0,
                        valid=True if valid else None)
        if st_ == OK:
            self.state, self.time = INIT, start_time

    @rule()
    def initialize_fully(self):
        """What importers do after an error: reset, enter and leave Initialization Mode, set the valves and step,
        all with valid arguments (the hostile rules then start from a live Step Mode)."""
        self.reset()
        self.enter_init(0.0, 1e-6, False)
        self.exit_init()
        self.set_valves(N_VALVES, [1, 0, -1])
        self.do_step(0.01, 0.0, False)

    @rule()
    def exit_init(self):
        if self.call("fmi3ExitInitializationMode", self.c, valid=None) == OK:
            self.state = STEP

    @rule(h=st.sampled_from([0.01, 0.01, 0.01, 0.005, 1e-12, 0.0, -0.01, math.nan, math.inf, 0.3]),
          off=st.sampled_from([0.0, 0.0, 0.0, 0.0, 1e-3, -1.0, math.nan]),
          null_flags=st.sampled_from([False, False, False, True]))
    def do_step(self, h, off, null_flags):
        flags = [ctypes.c_bool() for _ in range(3)] + [ctypes.c_double()]
        refs = [None] * 4 if null_flags else [ctypes.byref(x) for x in flags]
        valid = self.state == STEP and off == 0.0 and h in (0.01, 0.005, 1e-12) and not null_flags
        st_ = self.call("fmi3DoStep", self.c, self.time + off, h, True, *refs, valid=True if valid else None)
        if st_ == OK:
            self.state, self.time = STEP, self.time + off + h

    @rule()
    def terminate(self):
        if self.call("fmi3Terminate", self.c) == OK:
            self.state = TERMINATED

    @rule()
    def reset(self):
        assert self.call("fmi3Reset", self.c) == OK  # from every state, a failed one included
        self.state, self.time = INSTANTIATED, 0.0

    # --- values ----------------------------------------------------------------------------
    @rule(refs=st.lists(vrs, max_size=4), values=st.lists(floats, max_size=6), null=st.booleans())
    def set_float64(self, refs, values, null):
        v = (ctypes.c_double * max(1, len(values)))(*values)
        self.call("fmi3SetFloat64", self.c, None if null else (VR * max(1, len(refs)))(*refs), len(refs),
                  None if null else v, len(values))

    @rule(refs=st.lists(vrs, max_size=4), n=st.integers(min_value=0, max_value=200), null=st.booleans())
    def get_float64(self, refs, n, null):
        out = (ctypes.c_double * max(1, n))()
        status = self.call("fmi3GetFloat64", self.c, None if null else (VR * max(1, len(refs)))(*refs), len(refs),
                           None if null else out, n)
        if status == OK and n:
            assert all(math.isfinite(x) or math.isnan(x) for x in out[:n])

    @rule(n=st.sampled_from([N_VALVES, N_VALVES, N_VALVES - 1, N_VALVES + 1, 0]),
          values=st.lists(st.one_of(st.sampled_from([-1, 0, 1]), st.sampled_from([-1, 0, 1]),
                                    st.integers(min_value=-128, max_value=127)), min_size=1, max_size=3))
    def set_valves(self, n, values):
        arr = (ctypes.c_int8 * max(1, n))(*[values[i % len(values)] for i in range(max(1, n))])
        self.call("fmi3SetInt8", self.c, (VR * 1)(VARS["valve"].valueReference), 1, arr, n)

    @rule(n=st.sampled_from([N_SENSORS, N_SENSORS - 1, 0]))
    def get_sensors(self, n):
        out = (ctypes.c_bool * max(1, n))()
        self.call("fmi3GetBoolean", self.c, (VR * 1)(VARS["sensor"].valueReference), 1, out, n)

    @rule(cats=st.lists(st.sampled_from(["logEvents", "logAll", "nonsense", ""]), max_size=3), on=st.booleans())
    def set_debug_logging(self, cats, on):
        arr = (ctypes.c_char_p * max(1, len(cats)))(*[c.encode() for c in cats])
        self.call("fmi3SetDebugLogging", self.c, on, len(cats), arr)

    @rule(name=st.sampled_from(["fmi3EnterEventMode", "fmi3EnterStepMode", "fmi3EnterConfigurationMode",
                                "fmi3UpdateDiscreteStates"]))
    def unsupported(self, name):
        if name == "fmi3UpdateDiscreteStates":
            flags = [ctypes.c_bool() for _ in range(5)] + [ctypes.c_double()]
            assert self.call(name, self.c, *(ctypes.byref(x) for x in flags)) == ERROR
        else:
            assert self.call(name, self.c) == ERROR

    # --- FMU states ------------------------------------------------------------------------
    @rule(overwrite=st.booleans())
    def get_state(self, overwrite):
        s = ctypes.c_void_p(self.states[-1].value) if overwrite and self.states else ctypes.c_void_p()
        if self.call("fmi3GetFMUState", self.c, ctypes.byref(s)) == OK:
            self.states.append(s)

    @precondition(lambda self: self.states)
    @rule(pick=st.integers(min_value=0, max_value=10**6))
    def set_state(self, pick):
        s = self.states[pick % len(self.states)]
        if self.call("fmi3SetFMUState", self.c, s) == OK:
            self.state = UNKNOWN  # the mode and time are the state's: known again after a reset

    @precondition(lambda self: self.states)
    @rule(pick=st.integers(min_value=0, max_value=10**6), by_value=st.booleans())
    def free_state(self, pick, by_value):
        s = self.states[pick % len(self.states)]
        stale = ctypes.c_void_p(s.value)
        arg = ctypes.cast(stale, ctypes.c_void_p) if by_value and stale.value else ctypes.byref(stale)
        self.call("fmi3FreeFMUState", self.c, arg)  # a freed one stays in the list: hostile reuse

    @rule(handle=st.sampled_from([0x10, 0xDEADBEEF, 2**48 + 8]))
    def garbage_state(self, handle):
        assert self.call("fmi3SetFMUState", self.c, ctypes.c_void_p(handle)) == ERROR

    @precondition(lambda self: self.states)
    @rule(pick=st.integers(min_value=0, max_value=10**6),
          damage=st.sampled_from(["none", "none", "flip", "truncate", "random", "empty"]), seed=st.integers(0, 2**16))
    def serialize_and_restore(self, pick, damage, seed):
        s = self.states[pick % len(self.states)]
        size = ctypes.c_size_t()
        if self.call("fmi3SerializedFMUStateSize", self.c, s, ctypes.byref(size)) != OK:
            return
        buf = (ctypes.c_uint8 * size.value)()
        if self.call("fmi3SerializeFMUState", self.c, s, buf, size.value) != OK:
            return
        data = bytearray(bytes(buf))
        rng = np.random.default_rng(seed)
        if damage == "flip":
            data[int(rng.integers(len(data)))] ^= 1 << int(rng.integers(8))
        elif damage == "truncate":
            data = data[: int(rng.integers(len(data)))]
        elif damage == "random":
            data = bytearray(rng.bytes(len(data)))
        elif damage == "empty":
            data = bytearray()
        out = ctypes.c_void_p()
        raw = (ctypes.c_uint8 * max(1, len(data))).from_buffer_copy(bytes(data) or b"\0")
        status = self.call("fmi3DeserializeFMUState", self.c, raw, len(data), ctypes.byref(out))
        if damage == "none":
            assert status == OK
        elif damage in ("truncate", "empty", "random"):
            assert status == ERROR
        if status == OK:
            self.states.append(out)


def test_fmi3_call_sequences_never_crash_and_follow_the_state_machine():
    settings_ = settings(max_examples=EXAMPLES, stateful_step_count=40, deadline=None, derandomize=True,
                         suppress_health_check=list(HealthCheck))
    run_state_machine_as_test(FMI3Fuzz, settings=settings_)
    # the run did what it is for: every kind of call, refusals and successes of the sequence functions
    for name in ("fmi3DoStep", "fmi3EnterInitializationMode", "fmi3SetFMUState", "fmi3DeserializeFMUState",
                 "fmi3FreeFMUState", "fmi3SetInt8"):
        assert COVERAGE[name, OK] and COVERAGE[name, ERROR], (name, COVERAGE[name, OK], COVERAGE[name, ERROR])
    assert reference_run(WITNESS) == REFERENCE  # the other instance never saw any of it
    print(f"\n{sum(v for k, v in COVERAGE.items() if isinstance(k, str))} FMI 3.0 calls in {EXAMPLES} examples")
