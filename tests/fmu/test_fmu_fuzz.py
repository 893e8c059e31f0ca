"""Call-sequence fuzzing of the FMI 2.0 API (hypothesis, stateful), checked against the standard's state machine.

Random orders of every FMI function, with random arguments: values out of range, NaN and
infinite, tiny, huge, negative and wrong communication steps, unknown value references,
NULL arrays and the NULL handle, FMU states taken, restored and freed, random bytes and
damaged serializations to fmi2DeSerializeFMUstate.  Every call must return a status
(fmi2OK .. fmi2Fatal) and the process must survive; a second instance, stepped before and
after, must not be affected.

The test tracks the instance's state in the co-simulation state machine of the FMI 2.0
standard (section 4.2.4, the table of the functions that may be called in each state) and
checks, after every call, that the FMU agrees with it:

- a call the table forbids in the current state returns fmi2Error (this FMU then keeps its
  state: the importer broke the calling sequence, the instance did not fail);
- an allowed call with valid arguments does not return fmi2Error, and moves the state as the
  standard says; an allowed call whose arguments are wrong (unknown value reference, an
  output or a fixed parameter set after initialization, NaN, a step size <= 0, a
  communication point that is not the FMU's time, NULL arrays, a damaged serialization)
  returns fmi2Error, and an fmi2Error moves the instance to the Error state (section 2.1.3);
- a call whose outcome depends on the model (parameters of random values) may go either way,
  and the tracked state follows the status it returned.

The invariants, checked after every rule: fmi2GetReal of the outputs answers fmi2OK with
finite x, y (and all outputs while only valid values were set) in the states where the
standard allows it and fmi2Error where it does not; fmi2GetRealStatus(fmi2LastSuccessfulTime)
answers in the states where it is allowed, equals the tracked time and never goes backwards
between the calls that may rewind it (fmi2Reset, fmi2SetFMUstate, initialization).

The fuzz test gathers its own coverage (every kind of function called, every reachable state
visited, calls both accepted and refused) and checks it after its run, so it does not depend
on the order of the tests.  CI runs ``AIRJET_FUZZ_EXAMPLES`` (default 300, about 7 s) examples
of up to 40 rules, derandomized (the same sequences every run); set ``AIRJET_FUZZ_RANDOM=1`` and
more examples for a longer run of new sequences.  300 examples is what makes the coverage check
independent of the seed: with 50, 2 of the seeds 0..9 missed a required outcome (fmi2GetReal
never accepted, fmi2EnterInitializationMode never refused); with 300, none of the ten did.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np
from conftest import fmu_path
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from hypothesis import HealthCheck, seed, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
    run_state_machine_as_test,
)

from airjet_ctrl import scratch

EXAMPLES = int(os.environ.get("AIRJET_FUZZ_EXAMPLES", "300"))
PATH = fmu_path("strip")
MD = read_model_description(str(PATH))
FOLDER = extract(str(PATH), unzipdir=scratch.folder("fuzz"))
VARS = MD.modelVariables
BY_VR = {v.valueReference: v for v in VARS}
REAL_VR = [v.valueReference for v in VARS if v.type == "Real"]
INT_VR = [v.valueReference for v in VARS if v.type == "Integer"]
BOOL_VR = [v.valueReference for v in VARS if v.type == "Boolean"]
ALL_VR = [v.valueReference for v in VARS]
OUTPUT_NAMES = ("x", "y", "theta", "vx", "vy", "omega", "F_Tx", "F_Ty", "M_T")
OUTPUT_VR = [next(v.valueReference for v in VARS if v.name == n) for n in OUTPUT_NAMES]
VRC = ctypes.c_uint
OK, WARNING, DISCARD, ERROR, FATAL = range(5)
LAST_SUCCESSFUL_TIME = 2  # fmi2StatusKind
_quiet = fmi2CallbackLoggerTYPE(lambda *a: None)
CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = _quiet

# --- the FMI 2.0 co-simulation state machine (standard, section 4.2.4) -----------------------
INSTANTIATED, INIT_MODE, STEP_COMPLETE, STEP_IN_PROGRESS, STEP_FAILED, STEP_CANCELED, TERMINATED, ERROR_STATE = (
    "Instantiated", "InitializationMode", "StepComplete", "StepInProgress", "StepFailed", "StepCanceled",
    "Terminated", "Error")
_AFTER_INIT = {STEP_COMPLETE, STEP_FAILED, STEP_CANCELED, TERMINATED, ERROR_STATE}
_GET = {INIT_MODE} | _AFTER_INIT
_ANY = {INSTANTIATED, INIT_MODE} | _AFTER_INIT  # every state of a live instance but StepInProgress
_SET = {INSTANTIATED, INIT_MODE, STEP_COMPLETE}
_STATUS = {STEP_COMPLETE, STEP_IN_PROGRESS, STEP_FAILED, TERMINATED}
#: the states in which each function may be called
ALLOWED = {
    "fmi2SetDebugLogging": _ANY | {STEP_IN_PROGRESS},
    "fmi2SetupExperiment": {INSTANTIATED},
    "fmi2EnterInitializationMode": {INSTANTIATED},
    "fmi2ExitInitializationMode": {INIT_MODE},
    "fmi2Terminate": {STEP_COMPLETE, STEP_FAILED},
    "fmi2Reset": _ANY,
    "fmi2GetReal": _GET, "fmi2GetInteger": _GET, "fmi2GetBoolean": _GET,
    "fmi2SetReal": _SET, "fmi2SetInteger": _SET, "fmi2SetBoolean": _SET,
    "fmi2GetFMUstate": _ANY, "fmi2SetFMUstate": _ANY, "fmi2FreeFMUstate": _ANY,
    "fmi2SerializedFMUstateSize": _ANY, "fmi2SerializeFMUstate": _ANY, "fmi2DeSerializeFMUstate": _ANY,
    "fmi2DoStep": {STEP_COMPLETE},
    "fmi2CancelStep": {STEP_IN_PROGRESS},
    "fmi2GetRealStatus": _STATUS,
}
#: the states a run of this FMU can reach (doStep is synchronous and never discards)
REACHABLE = {INSTANTIATED, INIT_MODE, STEP_COMPLETE, TERMINATED, ERROR_STATE}

floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1e-300, 1e300, 1e-3]))
steps = st.one_of(st.sampled_from([0.01, 0.005, 1e-12, 1e-300, 0.0, -0.01, math.nan, math.inf, 1.0, 1e300]),
                  st.floats(min_value=-1, max_value=2, allow_nan=False))
vrs = st.one_of(st.sampled_from(ALL_VR), st.integers(min_value=0, max_value=2**32 - 1))


def new_slave(name: str) -> FMU2Slave:
    s = FMU2Slave(guid=MD.guid, unzipDirectory=FOLDER, modelIdentifier=MD.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate(callbacks=CALLBACKS)
    return s


def reference_run(slave: FMU2Slave) -> list[float]:
    f = slave._functions
    c = slave.component
    assert f["fmi2Reset"](c) == 0
    assert f["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0) == 0
    assert f["fmi2EnterInitializationMode"](c) == 0
    assert f["fmi2ExitInitializationMode"](c) == 0
    # the two y-jets of the column 3 mm south of the part's start (9.5 mm) push it north
    vr = (VRC * 2)(*[v.valueReference for v in VARS if v.name in ("valve[13]", "valve[14]")])
    one = (ctypes.c_int * 2)(1, 1)
    out = (ctypes.c_double * 1)()
    y = (VRC * 1)(next(v.valueReference for v in VARS if v.name == "y"))
    ys = []
    for k in range(20):
        assert f["fmi2SetInteger"](c, vr, 2, one) == 0
        assert f["fmi2DoStep"](c, k * 0.01, 0.01, 1) == 0
        assert f["fmi2GetReal"](c, y, 1, out) == 0
        ys.append(out[0])
    return ys


WITNESS = new_slave("witness")
REFERENCE = reference_run(WITNESS)


@dataclass(frozen=True)
class Tracked:
    """What the test knows of the instance (and of each FMU state taken from it)."""

    state: str = INSTANTIATED
    time: float = 0.0  # the FMU's time once initialized, s
    start: float = 0.0  # the start time fmi2SetupExperiment set
    #: a value of unknown validity was accepted (a parameter, a huge input, a tolerance, a far start
    #: time): initialization and steps may then fail for the model's reasons, not the calling sequence's
    dirty: bool = False


class Coverage:
    """What one fuzz run did: calls per function, outcomes per function, states visited."""

    def __init__(self):
        self.calls: Counter = Counter()
        self.outcomes: Counter = Counter()  # (function, "accepted" | "refused in state" | "refused")
        self.states: Counter = Counter()


COVERAGE = Coverage()


class FMIFuzz(RuleBasedStateMachine):
    @initialize()
    def start(self):
        self.s = new_slave("fuzzed")
        self.f = self.s._functions
        self.c = self.s.component
        self.states: list[tuple[ctypes.c_void_p, Tracked]] = []
        self.m = Tracked()
        self.last_time = None  # the time last read, while nothing rewound it

    # --- the model of the state machine ------------------------------------------------------

    def call(self, name, *args, valid=None):
        """Call ``name`` and check its status against the tracked state.

        ``valid``: True for arguments the call must accept, False for arguments it must refuse,
        None when the outcome depends on the model.  Returns the status; on fmi2OK the caller
        applies the call's transition.
        """
        COVERAGE.calls[name] += 1
        status = self.f[name](*args)
        assert status in (OK, WARNING, DISCARD, ERROR, FATAL), (name, status)
        assert status != FATAL, name
        if self.m.state not in ALLOWED[name]:
            assert status == ERROR, f"{name} is forbidden in {self.m.state} but returned {status}"
            COVERAGE.outcomes[name, "refused in state"] += 1
            return status  # the instance keeps its state
        if valid is True:
            assert status in (OK, WARNING), f"{name} with valid arguments in {self.m.state} returned {status}"
        elif valid is False:
            assert status == ERROR, f"{name} with invalid arguments in {self.m.state} returned {status}"
        if status == ERROR:
            self.m = replace(self.m, state=ERROR_STATE)
            COVERAGE.outcomes[name, "refused"] += 1
        else:
            COVERAGE.outcomes[name, "accepted"] += 1
        return status

    def set_state(self, **changes):
        self.m = replace(self.m, **changes)

    def rewound(self):
        self.last_time = None

    # --- life cycle --------------------------------------------------------------------------

    @rule(tol=st.one_of(st.none(), floats), start=floats)
    def setup_experiment(self, tol, start):
        tol_ok = tol is None or 1e-12 <= tol <= 1e-2
        valid = True if tol_ok and -1e3 <= start <= 1e3 else False if (tol is not None and not tol > 0) or \
            not math.isfinite(start) else None
        if self.call("fmi2SetupExperiment", self.c, tol is not None, 0.0 if tol is None else tol, start, 0, 0.0,
                     valid=valid) == OK:
            self.set_state(start=start, dirty=self.m.dirty or tol is not None or abs(start) > 1e3)

    @rule(name=st.sampled_from(["fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
                                "fmi2Reset", "fmi2CancelStep"]))
    def mode_change(self, name):
        self.mode(name)

    def mode(self, name):
        valid = None if name == "fmi2ExitInitializationMode" and self.m.dirty else True
        if self.call(name, self.c, valid=valid) != OK:
            return
        if name == "fmi2EnterInitializationMode":
            self.set_state(state=INIT_MODE)
        elif name == "fmi2ExitInitializationMode":
            self.set_state(state=STEP_COMPLETE, time=self.m.start)
            self.rewound()
        elif name == "fmi2Terminate":
            self.set_state(state=TERMINATED)
        elif name == "fmi2Reset":
            self.m = Tracked()
            self.rewound()

    @precondition(lambda self: self.m.state == STEP_COMPLETE)
    @rule()
    def terminate_after_steps(self):
        self.mode("fmi2Terminate")
        assert self.m.state == TERMINATED

    @rule()
    def proper_start(self):
        """The standard sequence, so that the random calls also meet an initialized instance."""
        self.mode("fmi2Reset")
        if self.call("fmi2SetupExperiment", self.c, 0, 0.0, 0.0, 0, 0.0, valid=True) == OK:
            self.set_state(start=0.0)
        self.mode("fmi2EnterInitializationMode")
        self.mode("fmi2ExitInitializationMode")
        assert self.m.state == STEP_COMPLETE and self.m.time == 0.0

    @rule()
    def reset_into_initialization_mode(self):
        self.mode("fmi2Reset")
        if self.call("fmi2SetupExperiment", self.c, 0, 0.0, 0.0, 0, 0.0, valid=True) == OK:
            self.set_state(start=0.0)
        self.mode("fmi2EnterInitializationMode")
        assert self.m.state == INIT_MODE

    @rule(on=st.booleans(), categories=st.lists(st.sampled_from(MD.logCategories or ["logAll"]), max_size=3))
    def set_debug_logging(self, on, categories):
        names = [c.name if hasattr(c, "name") else c for c in categories]
        arr = (ctypes.c_char_p * max(len(names), 1))(*[n.encode() for n in names])
        self.call("fmi2SetDebugLogging", self.c, on, len(names), arr, valid=True)

    # --- values --------------------------------------------------------------------------

    def _set_validity(self, vr, kind, value):
        """Must the set of ``value`` to ``vr`` be accepted (True), refused (False), or either (None)?"""
        v = BY_VR.get(vr)
        if v is None or v.type != kind or v.causality == "output":
            return False
        if v.causality == "parameter" and self.m.state == STEP_COMPLETE:
            return False  # a fixed parameter after initialization
        if kind == "Real" and not math.isfinite(value):
            return False
        if kind == "Boolean":
            return True  # any fmi2Boolean is true or false
        lo = float(v.min) if v.min is not None else -math.inf
        hi = float(v.max) if v.max is not None else math.inf
        if not lo <= value <= hi:
            return False
        if v.causality == "input" and (kind == "Integer" or abs(value) <= 1e-3):
            return True  # a valve command, or a disturbance of at most 1 mN
        return None

    def _set(self, name, ctype, kind, vr, value):
        valid = self._set_validity(vr, kind, value)
        if self.call(name, self.c, (VRC * 1)(vr), 1, (ctype * 1)(value), valid=valid) == OK and valid is None:
            self.set_state(dirty=True)

    @rule(vr=st.one_of(st.sampled_from(REAL_VR), vrs), value=floats)
    def set_real(self, vr, value):
        self._set("fmi2SetReal", ctypes.c_double, "Real", vr, value)

    @rule(vr=st.sampled_from([v.valueReference for v in VARS if v.name in ("disturbance_fx", "disturbance_fy")]),
          value=st.floats(min_value=-1e-3, max_value=1e-3))
    def set_small_disturbance(self, vr, value):
        self._set("fmi2SetReal", ctypes.c_double, "Real", vr, value)

    @rule(vr=st.sampled_from([v.valueReference for v in VARS if v.name.startswith("valve[")]),
          value=st.integers(min_value=-1, max_value=1))
    def set_valve(self, vr, value):
        self._set("fmi2SetInteger", ctypes.c_int, "Integer", vr, value)

    @rule(vr=st.one_of(st.sampled_from(INT_VR), vrs), value=st.one_of(
        st.integers(min_value=-2, max_value=2), st.integers(min_value=-2**31, max_value=2**31 - 1)))
    def set_integer(self, vr, value):
        self._set("fmi2SetInteger", ctypes.c_int, "Integer", vr, value)

    @rule(vr=st.one_of(st.sampled_from(BOOL_VR), vrs), value=st.integers(min_value=-5, max_value=5))
    def set_boolean(self, vr, value):
        self._set("fmi2SetBoolean", ctypes.c_int, "Boolean", vr, value)

    @rule(vr=st.one_of(st.sampled_from(ALL_VR), vrs), kind=st.sampled_from(["Real", "Integer", "Boolean"]))
    def get(self, vr, kind):
        buf = (ctypes.c_double * 1)() if kind == "Real" else (ctypes.c_int * 1)()
        v = BY_VR.get(vr)
        valid = v is not None and v.type == kind
        if self.call(f"fmi2Get{kind}", self.c, (VRC * 1)(vr), 1, buf, valid=valid) == OK and kind == "Boolean":
            assert buf[0] in (0, 1), buf[0]

    @rule(kind=st.sampled_from(["fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger"]),
          n=st.sampled_from([0, 3]))
    def null_arrays(self, kind, n):
        # nvr = 0 with NULL arrays is a valid empty call; NULL arrays with nvr > 0 are not
        self.call(kind, self.c, None, n, None, valid=n == 0)

    # --- stepping ------------------------------------------------------------------------

    @rule(h=steps, exact=st.booleans(), t=floats)
    def do_step(self, h, exact, t):
        now = self.m.time
        point = now if exact else t
        off = not abs(point - now) <= 1e-6 * max(1.0, abs(now))
        if not (math.isfinite(h) and h > 0) or off:
            valid = False  # the standard asks h > 0 and the point where the last step ended
        elif exact and h <= 2 and not self.m.dirty:
            valid = True
        else:
            valid = None
        if self.call("fmi2DoStep", self.c, point, h, 1, valid=valid) == OK:
            # the step ends at the master's point + h, or stays where it is if that is not later
            self.set_state(time=max(point + h, now))

    @rule(h=st.sampled_from([0.01, 0.005, 0.02]))
    def step_from_the_current_time(self, h):
        """A step of valid size from where the last one ended, so that the random calls also meet a stepped instance."""
        self.do_step(h, True, self.m.time)

    @rule()
    def last_successful_time(self):
        now = ctypes.c_double()
        if self.call("fmi2GetRealStatus", self.c, LAST_SUCCESSFUL_TIME, ctypes.byref(now), valid=True) == OK:
            assert now.value == self.m.time, (now.value, self.m.time)

    # --- FMU states ----------------------------------------------------------------------

    @rule()
    def get_state(self):
        st_ = ctypes.c_void_p()
        if self.call("fmi2GetFMUstate", self.c, ctypes.byref(st_), valid=True) == OK:
            assert st_.value, "fmi2GetFMUstate returned fmi2OK and no state"
            self.states.append((st_, self.m))

    @precondition(lambda self: self.states)
    @rule(data=st.data())
    def set_fmu_state(self, data):
        st_, saved = data.draw(st.sampled_from(self.states))
        if self.call("fmi2SetFMUstate", self.c, st_, valid=True) == OK:
            self.m = saved
            self.rewound()

    @precondition(lambda self: self.states)
    @rule(data=st.data())
    def free_state(self, data):
        entry = data.draw(st.sampled_from(self.states))
        if self.call("fmi2FreeFMUstate", self.c, ctypes.byref(entry[0]), valid=True) == OK:
            assert not entry[0].value, "fmi2FreeFMUstate did not clear the pointer"
            self.states.remove(entry)

    @rule(blob=st.binary(max_size=5000), damage=st.integers(min_value=0, max_value=4200),
          source=st.sampled_from(["random", "intact", "damaged"]))
    def deserialize(self, blob, damage, source):
        saved = None
        if source != "random" and not self.states:
            self.get_state()
        if source != "random" and self.states:
            st_, saved = self.states[-1]
            size = ctypes.c_size_t()
            if self.call("fmi2SerializedFMUstateSize", self.c, st_, ctypes.byref(size), valid=True) != OK:
                return
            buf = (ctypes.c_char * size.value)()
            if self.call("fmi2SerializeFMUstate", self.c, st_, buf, size.value, valid=True) != OK:
                return
            data = bytearray(buf.raw)
            if source == "damaged":
                data[damage % len(data)] ^= 0x5A
            blob = bytes(data)
        else:
            source = "random"
        # random bytes and a damaged state must be refused; an intact one accepted, unless it
        # holds the Error state (which an FMU state restored from outside need not accept)
        valid = False if source != "intact" else None if saved.state == ERROR_STATE else True
        out = ctypes.c_void_p()
        if self.call("fmi2DeSerializeFMUstate", self.c, blob, len(blob), ctypes.byref(out), valid=valid) == OK:
            self.states.append((out, saved))

    @rule()
    def null_handle(self):
        COVERAGE.calls["NULL handle"] += 1
        assert self.f["fmi2DoStep"](None, 0.0, 0.01, 1) == ERROR
        assert self.f["fmi2Reset"](None) == ERROR

    # --- invariants ----------------------------------------------------------------------

    @invariant()
    def outputs_answer_as_the_state_allows(self):
        COVERAGE.states[self.m.state] += 1
        n = len(OUTPUT_VR)
        out = (ctypes.c_double * n)(*([math.nan] * n))
        status = self.f["fmi2GetReal"](self.c, (VRC * n)(*OUTPUT_VR), n, out)
        if self.m.state not in ALLOWED["fmi2GetReal"]:
            assert status == ERROR, f"fmi2GetReal in {self.m.state} returned {status}"
            return
        assert status == OK, f"fmi2GetReal of the outputs in {self.m.state} returned {status}"
        if self.m.state != ERROR_STATE:
            values = np.array(out[:])
            assert np.isfinite(values[:2]).all(), f"x, y = {values[:2]} in {self.m.state}"
            if not self.m.dirty:
                assert np.isfinite(values).all(), dict(zip(OUTPUT_NAMES, values))

    @invariant()
    def time_is_the_tracked_one_and_never_goes_backwards(self):
        now = ctypes.c_double(math.nan)
        status = self.f["fmi2GetRealStatus"](self.c, LAST_SUCCESSFUL_TIME, ctypes.byref(now))
        if self.m.state not in ALLOWED["fmi2GetRealStatus"]:
            assert status == ERROR, f"fmi2GetRealStatus in {self.m.state} returned {status}"
            return
        assert status == OK, f"fmi2GetRealStatus in {self.m.state} returned {status}"
        assert now.value == self.m.time, (now.value, self.m.time)
        if self.last_time is not None:
            assert now.value >= self.last_time, f"time went back from {self.last_time} to {now.value}"
        self.last_time = now.value

    @invariant()
    def alive(self):
        assert self.f["fmi2GetVersion"]().decode() == "2.0"

    def teardown(self):
        for st_, _ in self.states:
            assert self.f["fmi2FreeFMUstate"](self.c, ctypes.byref(st_)) == OK
        self.f["fmi2FreeInstance"](self.c)
        # the other instance is untouched by whatever happened here
        assert reference_run(WITNESS) == REFERENCE


# Derandomized by default, so that CI explores the same sequences each run and the coverage check
# cannot fail by chance; AIRJET_FUZZ_RANDOM=1 draws new sequences (with AIRJET_FUZZ_EXAMPLES=2000, say).
# The derandomized run uses a fixed seed, so that a failure reproduces whatever edit was made to the
# rules (hypothesis would otherwise seed it with a digest of the state machine's source); the
# coverage does not rest on it: `python benchmarks/fuzz_coverage_seeds.py` shows it held for each of the seeds 0..9 at
# 300 examples (and failed for 2 of them at 50).
RANDOM = os.environ.get("AIRJET_FUZZ_RANDOM", "0") == "1"
FUZZ_SEED = 0
SETTINGS = settings(max_examples=EXAMPLES, stateful_step_count=40, deadline=None,
                    suppress_health_check=list(HealthCheck), derandomize=not RANDOM)
if not RANDOM:
    FMIFuzz = seed(FUZZ_SEED)(FMIFuzz)

#: the functions every fuzz run must have called, and the ones it must have seen both accepted and refused
MUST_CALL = ("fmi2DoStep", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2GetReal", "fmi2GetInteger",
             "fmi2GetBoolean", "fmi2DeSerializeFMUstate", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
             "fmi2SerializeFMUstate", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
             "fmi2SetupExperiment", "fmi2Terminate", "fmi2Reset", "fmi2CancelStep", "fmi2GetRealStatus",
             "fmi2SetDebugLogging", "NULL handle")
MUST_ACCEPT_AND_REFUSE = ("fmi2DoStep", "fmi2SetReal", "fmi2SetInteger", "fmi2GetReal", "fmi2SetupExperiment",
                          "fmi2EnterInitializationMode")
#: the states every fuzz run must have visited (Terminated is reached too, but not in every run of 50 examples)
MUST_VISIT = {INSTANTIATED, INIT_MODE, STEP_COMPLETE, ERROR_STATE}


def test_fmi2_call_sequences_follow_the_standard_state_machine():
    """The fuzz run, then the check of its own coverage (independent of the other tests and their order)."""
    global COVERAGE
    COVERAGE = Coverage()
    run_state_machine_as_test(FMIFuzz, settings=SETTINGS)
    cov = COVERAGE
    print(f"\nfuzz: {sum(cov.calls.values())} FMI calls over {EXAMPLES} examples: {dict(sorted(cov.calls.items()))}"
          f"\nstates after a rule: {dict(cov.states)}")
    for name in MUST_CALL:
        assert cov.calls[name] > 0, name
    for name in MUST_ACCEPT_AND_REFUSE:
        assert cov.outcomes[name, "accepted"] > 0, (name, "never accepted")
        assert cov.outcomes[name, "refused"] + cov.outcomes[name, "refused in state"] > 0, (name, "never refused")
    assert MUST_VISIT <= set(cov.states) <= REACHABLE, set(cov.states)


@contextlib.contextmanager
def initialized_slave(name: str):
    """(functions, component) of a new instance in Step Mode at t = 0; freed afterwards."""
    s = new_slave(name)
    f, c = s._functions, s.component
    try:
        for fn, args in (("fmi2SetupExperiment", (0, 0.0, 0.0, 0, 0.0)), ("fmi2EnterInitializationMode", ()),
                         ("fmi2ExitInitializationMode", ())):
            assert f[fn](c, *args) == OK
        yield f, c
    finally:
        f["fmi2FreeInstance"](c)


def test_reference_is_a_real_trajectory():
    assert REFERENCE[-1] > REFERENCE[0] and len(set(np.round(REFERENCE, 12))) > 10


def test_a_step_that_leaves_the_state_non_finite_is_not_ok():
    """fmi2SetReal(disturbance_fx = 1e302) is accepted; the next step must not report fmi2OK with x = NaN."""
    with initialized_slave("overflow") as (f, c):
        fx = next(v.valueReference for v in VARS if v.name == "disturbance_fx")
        if f["fmi2SetReal"](c, (VRC * 1)(fx), 1, (ctypes.c_double * 1)(1.0231980041765603e302)) != OK:
            return  # refusing the value is a fix too
        status = f["fmi2DoStep"](c, 0.0, 0.01, 1)
        n = len(OUTPUT_VR)
        out = (ctypes.c_double * n)()
        assert f["fmi2GetReal"](c, (VRC * n)(*OUTPUT_VR), n, out) == OK
        assert status != OK or np.isfinite(out[:]).all(), dict(zip(OUTPUT_NAMES, out[:]))


def test_a_step_never_moves_the_time_backwards():
    with initialized_slave("backwards") as (f, c):
        status = f["fmi2DoStep"](c, -1.1083149798778504e-31, 9.785506207884572e-60, 1)
        now = ctypes.c_double()
        assert f["fmi2GetRealStatus"](c, LAST_SUCCESSFUL_TIME, ctypes.byref(now)) == OK
        assert status != OK or now.value >= 0.0, now.value


def _outputs(f, c):
    n = len(OUTPUT_VR)
    out = (ctypes.c_double * n)()
    assert f["fmi2GetReal"](c, (VRC * n)(*OUTPUT_VR), n, out) == OK
    return out[:]


def test_a_non_finite_step_is_an_error_and_leaves_the_fmu_where_it_was():
    """fmi2Error ("the communication step could not be carried out at all"): the state and time of the step's
    start, the Error state, from which fmi2SetFMUstate goes on (the message: tests/fmu/test_bad_input.py)."""
    with initialized_slave("overflow2") as (f, c):
        now = ctypes.c_double()
        assert f["fmi2DoStep"](c, 0.0, 0.01, 1) == OK
        saved = ctypes.c_void_p()
        assert f["fmi2GetFMUstate"](c, ctypes.byref(saved)) == OK
        before = _outputs(f, c)
        fx = next(v.valueReference for v in VARS if v.name == "disturbance_fx")
        # 1e304 N: finite, accepted, and its acceleration (1.5e309 m/s^2) overflows
        assert f["fmi2SetReal"](c, (VRC * 1)(fx), 1, (ctypes.c_double * 1)(1e304)) == OK
        assert f["fmi2DoStep"](c, 0.01, 0.01, 1) == ERROR
        after = _outputs(f, c)  # Error state: get is allowed, the values are those of the step's start
        assert np.isfinite(after).all() and after[:6] == before[:6]
        assert f["fmi2DoStep"](c, 0.01, 0.01, 1) == ERROR  # Error state: no step
        assert f["fmi2GetRealStatus"](c, LAST_SUCCESSFUL_TIME, ctypes.byref(now)) == ERROR  # not in Error
        assert f["fmi2SetFMUstate"](c, saved) == OK         # the standard's way on
        assert f["fmi2GetRealStatus"](c, LAST_SUCCESSFUL_TIME, ctypes.byref(now)) == OK and now.value == 0.01
        assert f["fmi2DoStep"](c, 0.01, 0.01, 1) == OK
        assert np.isfinite(_outputs(f, c)).all()
        assert f["fmi2FreeFMUstate"](c, ctypes.byref(saved)) == OK


def test_a_step_from_a_point_a_little_before_the_fmu_time_ends_at_the_masters_point_or_stays():
    with initialized_slave("early") as (f, c):
        now = ctypes.c_double()
        assert f["fmi2DoStep"](c, 0.0, 0.01, 1) == OK
        # a point 1e-12 s early (inside the tolerance) and a normal step: the step ends at the master's point
        assert f["fmi2DoStep"](c, 0.01 - 1e-12, 0.01, 1) == OK
        assert f["fmi2GetRealStatus"](c, LAST_SUCCESSFUL_TIME, ctypes.byref(now)) == OK
        assert now.value == (0.01 - 1e-12) + 0.01
        # a point early by more than the step: the time stays where it is, and the FMU goes on from there
        t = now.value
        assert f["fmi2DoStep"](c, t - 1e-12, 1e-13, 1) == OK
        assert f["fmi2GetRealStatus"](c, LAST_SUCCESSFUL_TIME, ctypes.byref(now)) == OK
        assert now.value == t
        assert f["fmi2DoStep"](c, t, 0.01, 1) == OK
