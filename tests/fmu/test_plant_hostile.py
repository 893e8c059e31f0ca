"""Hostile input to ``co_sim.Plant`` and to the FMUs' state and parameter functions.

Each test's docstring states, on its first line, the case and the behaviour (collected into
``docs/BAD_INPUT.md``).  Every refusal happens before any FMI call that could change the
instance, and names the argument, the value and what is expected.
"""

from __future__ import annotations

import ctypes
import math
import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import BUILD, ROOT, fmu_path
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

from airjet_ctrl import scratch
from co_sim import Plant
from co_sim.core.errors import FMIError, InputError


@pytest.fixture
def strip():
    with Plant("strip") as p:
        p.reset()
        yield p


@pytest.fixture
def surface():
    with Plant("surface") as p:
        p.reset()
        yield p


# -- 1. snapshots: only this plant's own, live ones ------------------------------------------

def test_restore_state_of_an_integer_is_refused_not_a_segfault():
    """`Plant("strip").restore_state(12345)`: InputError "restore_state: 12345 is not a snapshot of this plant (...)",
    no segfault."""
    code = ("from co_sim import Plant\nfrom co_sim.core.errors import InputError\n"
            "p = Plant('strip'); p.reset()\n"
            "try:\n"
            "    p.restore_state(12345)\n"
            "except InputError as exc:\n"
            "    print('REFUSED', exc)\n"
            "p.step([0] * p.layout.n_nozzles); print('STILL ALIVE', p.time)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, f"exit {out.returncode}: {out.stderr[-2000:]}"
    assert ("REFUSED restore_state: 12345 is not a snapshot of this plant (expected a value returned by "
            "save_state or deserialize_state)") in out.stdout
    assert "STILL ALIVE 0.01" in out.stdout


@pytest.mark.parametrize("bad", [12345, None, "state", b"\x00" * 64, 3.5, ctypes.c_void_p(12345), object()],
                         ids=["int", "None", "str", "bytes", "float", "c_void_p", "object"])
@pytest.mark.parametrize("method", ["restore_state", "free_state", "serialize_state"])
def test_snapshot_methods_refuse_anything_that_is_not_a_snapshot(strip, method, bad):
    """restore_state / free_state / serialize_state of a non-snapshot (int, None, str, bytes, a raw pointer): InputError
    naming the method and the value; the plant goes on."""
    with pytest.raises(InputError, match=rf"^{method}: .* is not a snapshot of this plant \(expected a value "
                                         r"returned by save_state or deserialize_state\)$"):
        getattr(strip, method)(bad)
    strip.step(np.zeros(strip.layout.n_nozzles, dtype=np.int32))
    assert strip.time == pytest.approx(0.01)


def test_snapshot_methods_refuse_a_raw_fmu_state_handle(strip):
    """A raw FMU-state handle taken through `Plant.call("getFMUstate")`: refused by restore_state (only the plant's
    Snapshot objects are accepted)."""
    raw = strip.call("getFMUstate")
    with pytest.raises(InputError, match="is not a snapshot of this plant"):
        strip.restore_state(raw)
    strip.call("freeFMUstate", raw)


@pytest.mark.parametrize("method", ["restore_state", "free_state", "serialize_state"])
def test_a_freed_snapshot_is_refused(strip, method):
    """A snapshot used after free_state (restore, free again, serialize): InputError "the snapshot was freed", no
    use-after-free."""
    snap = strip.save_state()
    strip.free_state(snap)
    with pytest.raises(InputError, match=rf"^{method}: .*the snapshot was freed by free_state"):
        getattr(strip, method)(snap)
    strip.step(np.zeros(strip.layout.n_nozzles, dtype=np.int32))


def test_a_snapshot_of_another_plant_is_refused(strip, surface):
    """A strip plant's snapshot restored into a surface plant (or into another strip plant): InputError "a snapshot of
    another plant"; the part stays where it was."""
    snap = strip.save_state()
    before = surface.outputs.copy()
    with pytest.raises(InputError, match=r"^restore_state: .* is a snapshot of another plant \(AirJetStrip"):
        surface.restore_state(snap)
    np.testing.assert_array_equal(surface.outputs, before)
    assert surface.outputs[0] != pytest.approx(1.0) and surface.outputs[1] != pytest.approx(1.0)
    with Plant("strip") as twin:
        twin.reset()
        with pytest.raises(InputError, match="is a snapshot of another plant"):
            twin.restore_state(snap)
        with pytest.raises(InputError, match="is a snapshot of another plant"):
            twin.free_state(snap)
        with pytest.raises(InputError, match="is a snapshot of another plant"):
            twin.serialize_state(snap)
        # the supported way across instances: bytes, then deserialize_state of the receiver
        twin.restore_state(twin.deserialize_state(strip.serialize_state(snap)))
        assert twin.time == strip.time
    strip.restore_state(snap)  # still the owner's, still alive
    strip.free_state(snap)


def test_own_snapshots_still_round_trip(strip):
    """save_state, restore_state, serialize_state, deserialize_state, free_state of the plant's own snapshots: accepted,
    same trajectory."""
    valves = np.zeros(strip.layout.n_nozzles, dtype=np.int32)
    valves[::2] = 1
    strip.step(valves)
    snap = strip.save_state()
    assert "Snapshot" in repr(snap)
    strip.step(valves)
    first = strip.outputs.copy()
    strip.restore_state(snap)
    strip.step(valves)
    np.testing.assert_array_equal(strip.outputs, first)
    again = strip.deserialize_state(strip.serialize_state(snap))
    strip.restore_state(again)
    strip.step(valves)
    np.testing.assert_array_equal(strip.outputs, first)
    strip.free_state(snap)
    strip.free_state(again)


# -- 2. a state of another model, in C ------------------------------------------------------

class RawSlave:
    """An FMI 2.0 slave through fmpy's raw calls, with its own log."""

    def __init__(self, name: str):
        path = fmu_path(name)
        self.md = read_model_description(str(path), validate=False)
        self.dir = scratch.folder("raw")
        extract(str(path), self.dir)
        self.log: list[str] = []
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self._logger = fmi2CallbackLoggerTYPE(self._on_log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(self.callbacks))
        except ImportError:  # pragma: no cover
            pass
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=False)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def _on_log(self, env, instance, status, category, message):
        self.log.append(message.decode("utf-8", "replace") if message else "")

    def reals(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def close(self):
        self.fmu.freeInstance()


def test_fmi2_set_fmu_state_refuses_a_state_of_another_model():
    """fmi2SetFMUstate on a surface instance with a strip instance's FMU state: fmi2Error, log "FMUstate is not a live
    state of AirJetSurface (freed, of another FMU, or not a state)" (the surface's registry does not hold it, so it is
    not read), the instance unchanged (x, y not 1 m)."""
    strip, surface = RawSlave("strip"), RawSlave("surface")
    try:
        state = strip.fmu.getFMUstate()
        before = surface.reals("x", "y", "vx", "vy")
        with pytest.raises(FMICallException) as info:
            surface.fmu.setFMUstate(state)
        assert info.value.status == 3  # fmi2Error
        assert any(re.search(r"fmi2SetFMUstate: FMUstate is not a live state of AirJetSurface \(freed, of another FMU, "
                             r"or not a state\)", m) for m in surface.log), surface.log
        assert surface.reals("x", "y", "vx", "vy") == before
        # the same refusal for the other state functions, and the owner still uses its state
        for call in (lambda: surface.fmu.serializeFMUstate(state), lambda: surface.fmu.freeFMUstate(state)):
            with pytest.raises(FMICallException):
                call()
        strip.fmu.setFMUstate(state)
        strip.fmu.freeFMUstate(state)
    finally:
        strip.close()
        surface.close()


def test_fmi3_set_fmu_state_refuses_a_state_of_another_model():
    """fmi3SetFMUState on a surface instance with a strip instance's FMU state: fmi3Error, log "FMUState is not a live
    state of AirJetSurface (freed, of another FMU, ...)", the instance unchanged."""
    from fmpy.fmi3 import FMU3Slave
    slaves, logs = {}, {}
    for name in ("strip", "surface"):
        path = BUILD / "fmi3" / f"AirJet{name.capitalize()}.fmu"
        md = read_model_description(str(path), validate=False)
        d = scratch.folder("raw3")
        extract(str(path), d)
        logs[name] = []
        s = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        s.instantiate(loggingOn=True,
                      logMessage=lambda env, status, cat, msg, _n=name: logs[_n].append(msg.decode()))
        s.enterInitializationMode()
        s.exitInitializationMode()
        slaves[name] = (s, {v.name: v.valueReference for v in md.modelVariables})
    try:
        (st, _), (su, vr) = slaves["strip"], slaves["surface"]
        state = st.getFMUState()
        before = su.getFloat64([vr["x"], vr["y"]])
        with pytest.raises(FMICallException) as info:
            su.setFMUState(state)
        assert info.value.status == 3
        assert any(re.search(r"fmi3SetFMUState: FMUState is not a live state of AirJetSurface \(freed, of another FMU",
                             m) for m in logs["surface"]), logs["surface"]
        assert su.getFloat64([vr["x"], vr["y"]]) == before
        st.setFMUState(state)
        st.freeFMUState(state)
    finally:
        for s, _ in slaves.values():
            s.freeInstance()


# -- 3. valve commands and the step size ----------------------------------------------------

def _valves(p, value=0, dtype=np.int32):
    v = np.zeros(p.layout.n_nozzles, dtype=dtype)
    v[:] = value
    return v


def _with(p, index, value, dtype=float):
    v = np.zeros(p.layout.n_nozzles, dtype=dtype)
    v[index] = value
    return v


VALVE_CASES = [
    ("fraction 0.7", lambda p: _with(p, 3, 0.7), r"valves\[3\] = 0\.7"),
    ("2**32 + 1 (wraps to 1 in int32)", lambda p: _with(p, 5, 2**32 + 1, np.int64), r"valves\[5\] = 4294967297"),
    ("NaN", lambda p: _with(p, 0, math.nan), r"valves\[0\] = nan"),
    ("+2", lambda p: _with(p, 7, 2, np.int32), r"valves\[7\] = 2"),
    ("-2 as int64", lambda p: _with(p, 1, -2, np.int64), r"valves\[1\] = -2"),
    ("2 in a list", lambda p: [0] * (p.layout.n_nozzles - 1) + [2], r"valves\[37\] = 2"),
    ("255 as uint8", lambda p: _with(p, 2, 255, np.uint8), r"valves\[2\] = 255"),
    ("infinite", lambda p: _with(p, 4, math.inf), r"valves\[4\] = inf"),
    ("a scalar (no broadcasting)", lambda p: 1, r"valves = 1: expected .*shape \(38,\)"),
    ("a numpy scalar", lambda p: np.int32(0), r"valves = 0: expected .*shape \(38,\)"),
    ("a shorter array", lambda p: np.zeros(10, dtype=np.int32), r"valves of shape \(10,\): expected .*shape \(38,\)"),
    ("a length-1 array", lambda p: np.ones(1, dtype=np.int32), r"valves of shape \(1,\): expected"),
    ("a longer array", lambda p: np.zeros(96, dtype=np.int32), r"valves of shape \(96,\): expected"),
    ("a 2-D array", lambda p: np.zeros((1, 38), dtype=np.int32), r"valves of shape \(1, 38\): expected"),
    ("strings", lambda p: ["1"] * p.layout.n_nozzles, r"valves.*: expected .*integers"),
    ("None", lambda p: None, r"valves = None: expected"),
    ("complex", lambda p: np.zeros(38, dtype=complex), r"valves.*complex.*: expected"),
    ("objects", lambda p: [object()] * 38, r"valves.*: expected"),
]


@pytest.mark.parametrize("case,make,message", VALVE_CASES, ids=[c[0] for c in VALVE_CASES])
@pytest.mark.parametrize("method", ["step", "set_valves"])
def test_inexact_valve_commands_are_refused(strip, method, case, make, message):
    """Plant.step / set_valves with a valve command that is not exactly -1, 0 or +1 per nozzle (0.7, 2**32+1, NaN, a
    scalar, a wrong shape, a string): InputError naming the index and value; nothing is stepped or written."""
    strip.step(_valves(strip, 1))
    t, before = strip.time, strip.outputs.copy()
    with pytest.raises(InputError, match=rf"^{method}: {message}") as info:
        getattr(strip, method)(make(strip))
    assert "{-1, 0, 1}" in str(info.value)
    assert strip.time == t
    np.testing.assert_array_equal(strip.outputs, before)
    assert strip.call("getInteger", [strip.vr("valve[1]")]) == [1]  # the previous commands are still in force
    strip.step(_valves(strip, 0))  # and the plant goes on (no error state)
    assert strip.time == pytest.approx(t + strip.period)


@pytest.mark.parametrize("valves", [
    lambda n: np.ones(n, dtype=np.int32), lambda n: -np.ones(n, dtype=np.int64), lambda n: np.zeros(n),
    lambda n: [1, -1] * (n // 2), lambda n: np.ones(n, dtype=np.int8), lambda n: np.ones(n, dtype=bool),
    lambda n: np.ones(2 * n, dtype=np.int64)[::2], lambda n: np.ones(n, dtype=np.float32) * -1,
], ids=["int32", "int64", "float zeros", "list", "int8", "bool", "strided", "float32"])
def test_exact_valve_commands_are_accepted(strip, valves):
    """Plant.step with integer (or integer-valued) commands in {-1, 0, 1} of shape (M,), in any numeric dtype or a list:
    accepted, the same as int32."""
    v = valves(strip.layout.n_nozzles)
    strip.step(v)
    got = strip.call("getInteger", [strip.vr(f"valve[{i + 1}]") for i in range(strip.layout.n_nozzles)])
    np.testing.assert_array_equal(got, np.asarray(v).astype(int))


@pytest.mark.parametrize("h", [0.0, -0.01, math.nan, math.inf, "0.01", True],
                         ids=["zero", "negative", "NaN", "inf", "str", "bool"])
def test_step_size_must_be_finite_and_positive(strip, h):
    """Plant.step(valves, h) with h zero, negative, NaN, infinite or not a number: InputError "h = ...: expected a
    finite number of seconds > 0"; the plant's time unchanged."""
    with pytest.raises(InputError, match=r"^step: h = .*: expected a finite number of seconds > 0"):
        strip.step(_valves(strip), h)
    assert strip.time == 0.0
    strip.step(_valves(strip), 0.005)
    assert strip.time == pytest.approx(0.005)


# -- 4. FMU parameters ----------------------------------------------------------------------

PARAMETER_CASES = [
    ({"max_steps": 2**32 + 3}, r"^parameter max_steps = 4294967299: expected an Integer in \[1, 100000000\]$"),
    ({"max_steps": 0}, r"^parameter max_steps = 0: expected an Integer in \[1, 100000000\]$"),
    ({"N": 2**32 + 21}, r"^parameter N = 4294967317: expected an Integer in \[3, 64\]$"),
    ({"seed": 2**31}, r"^parameter seed = 2147483648: expected an Integer in \[-2147483648, 2147483647\]$"),
    ({"seed": -2**31 - 1}, r"^parameter seed = -2147483649: expected an Integer in"),
    ({"seed": 1.5}, r"^parameter seed = 1\.5: expected an Integer"),
    ({"seed": math.nan}, r"^parameter seed = nan: expected an Integer"),
    ({"seed": "7"}, r"^parameter seed = '7': expected an Integer"),
    ({"m": math.nan}, r"^parameter m = nan: expected a finite Real"),
    ({"y0": math.inf}, r"^parameter y0 = inf: expected a finite Real"),
    ({"m": "1e-6"}, r"^parameter m = '1e-6': expected a finite Real"),
    ({"failure_probability": 1.5},
     r"^parameter failure_probability = 1\.5: expected a finite Real in \[0, 1\] \(Probability"),
    ({"Cx": -1.0}, r"^parameter Cx = -1\.0: expected a finite Real in \[0, 10\] \(Drag coefficient"),
    # finite but absurd: refused with the physical bound and its reason (the FMU declares the same maximum)
    ({"K": 1e30}, r"^parameter K = 1e\+30: expected a finite Real in \[0, 1000\] \(.*at most 1 km"),
    ({"m": 1e30}, r"^parameter m = 1e\+30: expected a finite Real <= 1 \(.*at most 1 kg: no air-jet surface"),
    ({"J": 1e308}, r"^parameter J = 1e\+308: expected a finite Real <= 1 \("),
    ({"v_jet": 1e4}, r"^parameter v_jet = 10000\.0: expected a finite Real in \[0, 343\] \(.*speed of sound"),
    ({"rho": 1e308}, r"^parameter rho = 1e\+308: expected a finite Real in \[0, 1000\] \(.*water's"),
    ({"eta": 10.0}, r"^parameter eta = 10\.0: expected a finite Real in \[0, 1\] \("),
    ({"lock_x": 2}, r"^parameter lock_x = 2: expected a Boolean \(True, False, 0 or 1\)$"),
    ({"lock_x": "yes"}, r"^parameter lock_x = 'yes': expected a Boolean"),
    ({"lock_x": 0.5}, r"^parameter lock_x = 0\.5: expected a Boolean"),
]


@pytest.mark.parametrize("params,message", PARAMETER_CASES, ids=[repr(c[0]) for c in PARAMETER_CASES])
def test_out_of_range_parameters_are_refused_before_any_fmi_call(params, message, monkeypatch):
    """Plant parameters outside the declared range or the 32-bit range, non-finite Reals, Booleans other than
    True/False/0/1: InputError "parameter NAME = VALUE: expected ..." at construction and at reset, no FMI call, no
    wrap-around."""
    with pytest.raises(InputError, match=message):
        Plant("strip", params)
    with Plant("strip") as p:
        calls = []
        real_call = p.call
        monkeypatch.setattr(p, "call", lambda *a: (calls.append(a[0]), real_call(*a))[1])
        with pytest.raises(InputError, match=message):
            p.reset(**params)
        assert calls == []
        p.reset()
        assert p.parameter("max_steps") == 100000


def test_in_range_parameters_are_accepted_exactly():
    """Plant parameters at their declared bounds and integer-valued floats for Integers: accepted and read back
    unchanged."""
    with Plant("strip", {"max_steps": 100000000, "N": 3.0, "seed": -2**31, "lock_x": 1,
                         "failure_probability": 1.0, "rtol": 0.5}) as p:
        assert p.parameter("max_steps") == 100000000
        assert p.parameter("lock_y") is False  # start value read from the model description
        p.reset()
        assert p.parameter("max_steps") == 100000000
        assert p.parameter("N") == 3
        assert p.parameter("seed") == -2**31
        assert p.parameter("lock_x") in (True, 1)


def test_fmu_refuses_an_int32_integer_parameter_outside_its_declared_range():
    """fmi2SetInteger of max_steps = 2147483647 and N = 65 (fit in fmi2Integer, outside the declared range): fmi2Error,
    log "max_steps = 2147483647 is outside [1, 1e+08]", nothing stored."""
    slave = RawSlave("strip")
    try:
        fmu = slave.fmu
        fmu.reset()
        for name, value, pattern in [("max_steps", 2**31 - 1, r"max_steps = 2147483647 is outside \[1, 1e\+08\]"),
                                     ("N", 65, r"N = 65 is outside \[3, 64\]"),
                                     ("max_steps", -2**31, r"max_steps = -2147483648 is outside")]:
            with pytest.raises(FMICallException) as info:
                fmu.setInteger([slave.vr[name]], [value])
            assert info.value.status == 3
            assert any(re.search(pattern, m) for m in slave.log), slave.log
            fmu.reset()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        assert fmu.getInteger([slave.vr["max_steps"], slave.vr["N"]]) == [100000, 21]
    finally:
        slave.close()


def test_plant_wraps_fmi_errors_of_raw_integer_sets():
    """Plant.call("setInteger") with an int32 value outside the declared range: FMIError with the FMU's message (the C
    side refuses it too)."""
    with Plant("strip") as p:
        with pytest.raises(FMIError, match=r"max_steps = 2147483647 is outside"):
            p.call("setInteger", [p.vr("max_steps")], [2**31 - 1])


@pytest.mark.parametrize("name, value", [("K", 1e30), ("m", 1e30), ("v_jet", 1e4), ("rho", 1e308), ("R", 2.0)])
def test_the_fmu_itself_refuses_finite_but_absurd_parameters(name, value):
    """An importer that bypasses co_sim (fmi2SetReal straight on the FMU) with a finite value beyond the declared
    physical maximum: fmi2Error and one logged message naming the parameter and the bound; the parameter keeps its
    value."""
    slave = RawSlave("strip")
    try:
        slave.fmu.reset()
        slave.fmu.setupExperiment(startTime=0.0)
        slave.fmu.enterInitializationMode()
        before = slave.reals(name)
        with pytest.raises(FMICallException) as info:
            slave.fmu.setReal([slave.vr[name]], [value])
        assert info.value.status == 3
        assert any(re.search(rf"fmi2SetReal: {name} = .* (must be|is above|outside|<=|\[)", m) for m in slave.log), \
            slave.log
        assert slave.reals(name) == before
    finally:
        slave.close()
