"""Call-sequence fuzzing of the FMI 2.0 API (hypothesis, stateful).

Random orders of every FMI function, with random arguments: values out of range, NaN and
infinite, tiny, huge, negative and wrong communication steps, unknown value references,
NULL arrays and the NULL handle, FMU states taken, restored and freed, random bytes and
damaged serializations to fmi2DeSerializeFMUstate.  Every call must return a status
(fmi2OK .. fmi2Fatal) and the process must survive; a second instance, stepped before and
after, must not be affected.  CI runs ``AIRJET_FUZZ_EXAMPLES`` (default 25) examples of up
to 40 calls; set it higher for a longer run.
"""

from __future__ import annotations

import ctypes
import math
import os

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

from conftest import fmu_path

EXAMPLES = int(os.environ.get("AIRJET_FUZZ_EXAMPLES", "25"))
PATH = fmu_path("strip")
MD = read_model_description(str(PATH))
FOLDER = extract(str(PATH))
VARS = MD.modelVariables
REAL_VR = [v.valueReference for v in VARS if v.type == "Real"]
INT_VR = [v.valueReference for v in VARS if v.type == "Integer"]
BOOL_VR = [v.valueReference for v in VARS if v.type == "Boolean"]
ALL_VR = [v.valueReference for v in VARS]
VRC = ctypes.c_uint
_quiet = fmi2CallbackLoggerTYPE(lambda *a: None)
CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = _quiet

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


CALLS: dict[str, int] = {}
WITNESS = new_slave("witness")
REFERENCE = reference_run(WITNESS)


class FMIFuzz(RuleBasedStateMachine):
    @initialize()
    def start(self):
        self.s = new_slave("fuzzed")
        self.f = self.s._functions
        self.c = self.s.component
        self.states = []
        self.t = 0.0

    def call(self, name, *args):
        CALLS[name] = CALLS.get(name, 0) + 1
        status = self.f[name](*args)
        assert status in (0, 1, 2, 3, 4), (name, status)
        return status

    @rule(tol=st.one_of(st.none(), floats), start=floats)
    def setup_experiment(self, tol, start):
        self.call("fmi2SetupExperiment", self.c, tol is not None, 0.0 if tol is None else tol,
                  start if math.isfinite(start) else start, 0, 0.0)

    @rule(name=st.sampled_from(["fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
                                "fmi2Reset", "fmi2CancelStep"]))
    def mode_change(self, name):
        self.call(name, self.c)

    @rule()
    def proper_start(self):
        """The standard sequence, so that the random calls also meet an initialized instance."""
        for name, args in (("fmi2Reset", ()), ("fmi2SetupExperiment", (0, 0.0, 0.0, 0, 0.0)),
                           ("fmi2EnterInitializationMode", ()), ("fmi2ExitInitializationMode", ())):
            self.call(name, self.c, *args)
        self.t = 0.0

    @rule(vr=vrs, value=floats)
    def set_real(self, vr, value):
        self.call("fmi2SetReal", self.c, (VRC * 1)(vr), 1, (ctypes.c_double * 1)(value))

    @rule(vr=st.one_of(st.sampled_from(INT_VR), vrs), value=st.integers(min_value=-2**31, max_value=2**31 - 1))
    def set_integer(self, vr, value):
        self.call("fmi2SetInteger", self.c, (VRC * 1)(vr), 1, (ctypes.c_int * 1)(value))

    @rule(vr=st.one_of(st.sampled_from(BOOL_VR), vrs), value=st.integers(min_value=-5, max_value=5))
    def set_boolean(self, vr, value):
        self.call("fmi2SetBoolean", self.c, (VRC * 1)(vr), 1, (ctypes.c_int * 1)(value))

    @rule(vr=vrs, kind=st.sampled_from(["fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean"]))
    def get(self, vr, kind):
        buf = (ctypes.c_double * 1)() if kind == "fmi2GetReal" else (ctypes.c_int * 1)()
        self.call(kind, self.c, (VRC * 1)(vr), 1, buf)

    @rule(kind=st.sampled_from(["fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger"]),
          n=st.sampled_from([0, 3]))
    def null_arrays(self, kind, n):
        self.call(kind, self.c, None, n, None)

    @rule(h=steps, exact=st.booleans(), t=floats)
    def do_step(self, h, exact, t):
        self.call("fmi2DoStep", self.c, self.t if exact else t, h, 1)
        now = ctypes.c_double()
        if self.f["fmi2GetRealStatus"](self.c, 2, ctypes.byref(now)) == 0:  # fmi2LastSuccessfulTime
            self.t = now.value

    @rule()
    def get_state(self):
        st_ = ctypes.c_void_p()
        if self.call("fmi2GetFMUstate", self.c, ctypes.byref(st_)) == 0:
            self.states.append(st_)

    @precondition(lambda self: self.states)
    @rule(data=st.data())
    def set_state(self, data):
        self.call("fmi2SetFMUstate", self.c, data.draw(st.sampled_from(self.states)))

    @precondition(lambda self: self.states)
    @rule(data=st.data())
    def free_state(self, data):
        st_ = data.draw(st.sampled_from(self.states))
        if self.call("fmi2FreeFMUstate", self.c, ctypes.byref(st_)) == 0:
            self.states.remove(st_)

    @rule(blob=st.binary(max_size=5000), damage=st.integers(min_value=0, max_value=4200), use_real=st.booleans())
    def deserialize(self, blob, damage, use_real):
        if use_real and self.states:
            size = ctypes.c_size_t()
            if self.call("fmi2SerializedFMUstateSize", self.c, self.states[-1], ctypes.byref(size)) != 0:
                return
            buf = (ctypes.c_char * size.value)()
            if self.call("fmi2SerializeFMUstate", self.c, self.states[-1], buf, size.value) != 0:
                return
            data = bytearray(buf.raw)
            data[damage % len(data)] ^= 0x5A
            blob = bytes(data)
        out = ctypes.c_void_p()
        if self.call("fmi2DeSerializeFMUstate", self.c, blob, len(blob), ctypes.byref(out)) == 0:
            self.states.append(out)

    @rule()
    def null_handle(self):
        for name in ("fmi2DoStep",):
            assert self.f[name](None, 0.0, 0.01, 1) == 3
        assert self.f["fmi2Reset"](None) == 3

    @invariant()
    def alive(self):
        assert self.f["fmi2GetVersion"]().decode() == "2.0"

    def teardown(self):
        for st_ in self.states:
            self.f["fmi2FreeFMUstate"](self.c, ctypes.byref(st_))
        self.f["fmi2FreeInstance"](self.c)
        # the other instance is untouched by whatever happened here
        assert reference_run(WITNESS) == REFERENCE


FMIFuzz.TestCase.settings = settings(max_examples=EXAMPLES, stateful_step_count=40, deadline=None,
                                     suppress_health_check=list(HealthCheck))
test_fmi2_call_sequences = FMIFuzz.TestCase


def test_the_fuzzer_called_every_kind_of_function():
    print(f"\nfuzz: {sum(CALLS.values())} FMI calls over {EXAMPLES} examples: {dict(sorted(CALLS.items()))}")
    for name in ("fmi2DoStep", "fmi2SetReal", "fmi2SetInteger", "fmi2DeSerializeFMUstate", "fmi2GetFMUstate",
                 "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2SetupExperiment"):
        assert CALLS.get(name, 0) > 0, name


def test_reference_is_a_real_trajectory():
    assert REFERENCE[-1] > REFERENCE[0] and len(set(np.round(REFERENCE, 12))) > 10
