"""Bad input never crashes or hangs the FMU: each case returns an error status with a log
message naming the variable (or argument) and the value."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from co_sim import FMIError, Plant, PlantClosedError


def init(p: Plant) -> None:
    p.reset()


def set_int(name, value):
    return lambda p: p.call("setInteger", [p.vr(name)], [value])


def set_real(name, value):
    return lambda p: p.call("setReal", [p.vr(name)], [value])


def after_init(action):
    def run(p):
        init(p)
        action(p)
    return run


def do_step(t, h):
    return after_init(lambda p: p.call("doStep", t, h))


def do_step_with(name, value, t, h):
    """Set the input ``name`` to ``value`` (accepted: it is finite), then step."""
    return after_init(lambda p: (p.call("setReal", [p.vr(name)], [value]), p.call("doStep", t, h)))


def corrupt(mutate):
    def run(p):
        init(p)
        data = bytearray(p.serialize_state(p.save_state()))
        p.call("deSerializeFMUstate", bytes(mutate(data)))
    return run


def flip(data, at):
    data[at] ^= 0xFF
    return data


def foreign_state(p):
    with Plant("strip") as other:
        other.reset()
        data = other.serialize_state(other.save_state())
    init(p)
    p.call("deSerializeFMUstate", data)


# (case, action on a freshly instantiated surface FMU, regex the error must match)
CASES = [
    ("valve out of range +2", after_init(set_int("valve[1]", 2)), r"valve\[1\] = 2 is outside \[-1, 1\]"),
    ("valve out of range -5", after_init(set_int("valve[96]", -5)), r"valve\[96\] = -5 is outside"),
    ("NaN disturbance", after_init(set_real("disturbance_fx", math.nan)), r"disturbance_fx = nan is not a finite"),
    ("infinite disturbance", after_init(set_real("disturbance_fy", math.inf)), r"disturbance_fy = inf is not a finite"),
    ("zero step", do_step(0.0, 0.0), r"communicationStepSize = 0 must be"),
    ("negative step", do_step(0.0, -0.01), r"communicationStepSize = -0.01 must be"),
    ("NaN step", do_step(0.0, math.nan), r"communicationStepSize = nan must be"),
    ("infinite step", do_step(0.0, math.inf), r"communicationStepSize = inf must be"),
    ("wrong communication point", do_step(0.5, 0.01), r"currentCommunicationPoint = 0.5 s is not the FMU's time 0"),
    ("zero mass", set_real("m", 0.0), r"m = 0 must be > 0"),
    ("negative mass", set_real("m", -1e-6), r"m = -1e-06 must be > 0"),
    ("NaN inertia", set_real("J", math.nan), r"J = nan is not a finite"),
    ("failure probability > 1", set_real("failure_probability", 1.5), r"failure_probability = 1.5 is outside \[0, 1\]"),
    ("failure probability < 0", set_real("failure_probability", -0.1),
     r"failure_probability = -0.1.* is outside \[0, 1\]"),
    ("zero failure period", set_real("failure_period", 0.0), r"failure_period = 0 must be > 0"),
    ("two faces", set_int("N", 2), r"N = 2 is outside \[3, 64\]"),
    ("rtol too large", set_real("rtol", 0.9), r"rtol = 0.9 is outside"),
    ("fixed parameter after initialization", after_init(set_real("m", 1e-5)),
     r"m \(value reference \d+\) is a fixed parameter"),
    ("setting an output", after_init(set_real("x", 0.0)), r"x \(value reference \d+\) is an output"),
    ("unknown value reference", after_init(lambda p: p.call("getReal", [99999])),
     r"unknown Real value reference 99999"),
    ("Real reference used as Integer", after_init(lambda p: p.call("getInteger", [p.vr("m")])),
     r"unknown Integer value reference"),
    ("doStep before initialization", lambda p: p.call("doStep", 0.0, 0.01),
     r"fmi2DoStep must not be called in the current state"),
    ("exit initialization without entering", lambda p: p.call("exitInitializationMode"),
     r"fmi2ExitInitializationMode must not be called"),
    ("setupExperiment twice", after_init(lambda p: p.call("setupExperiment", None, 0.0)),
     r"fmi2SetupExperiment must not be called"),
    ("tolerance out of range", lambda p: p.call("setupExperiment", 2.0, 0.0), r"tolerance = 2 must be in \(0, 1\)"),
    ("corrupted state: a flipped byte", corrupt(lambda d: flip(d, len(d) // 2)), r"checksum mismatch"),
    ("corrupted state: truncated", corrupt(lambda d: d[:-9]), r"bytes given, a state of AirJetSurface has"),
    ("corrupted state: random bytes", corrupt(lambda d: bytearray(np.random.default_rng(0).bytes(len(d)))),
     r"not a serialized state of AirJetSurface"),
    ("state of another FMU", foreign_state, r"(bytes given|not a serialized state)"),
    ("a finite disturbance whose acceleration overflows", do_step_with("disturbance_fx", 1e304, 0.0, 0.01),
     r"fmi2DoStep: integrator: the state became non-finite in a step of h = .* from t = 0 s .*"
     r"disturbance_fx = 1e\+304 N.*; the FMU stays at t = 0 s\."),
    ("too much work in one step", lambda p: (p.reset(max_steps=3, x0=6e-3, y0=7e-3), p.step(np.ones(96), 50.0)),
     r"more than max_steps = 3 steps"),
]



def foreign_model_handle(p):
    """Set a live FMU-state handle of a strip instance on this surface instance (raw fmi2SetFMUstate)."""
    with Plant("strip") as other:
        other.reset()
        handle = other.call("getFMUstate")
        init(p)
        try:
            p.call("setFMUstate", handle)
        finally:
            other.call("freeFMUstate", handle)


# hostile input: a raw state handle of another model, an Integer
# parameter that fits fmi2Integer but not its declared range
CASES += [
    ("FMU state handle of another model", foreign_model_handle,
     r"fmi2SetFMUstate: FMUstate is not a live state of AirJetSurface \(freed, of another FMU, or not a state\)"),
    ("Integer parameter above its declared maximum (fits int32)", set_int("max_steps", 2**31 - 1),
     r"max_steps = 2147483647 is outside \[1, 1e\+08\]"),
    ("Integer parameter at the int32 minimum", set_int("N", -2**31), r"N = -2147483648 is outside \[3, 64\]"),
    # issue 32: a start the part cannot hold is refused when it is set, not inside fmi2DoStep
    ("a start speed the air cannot give the part (raw fmi2SetReal)", set_real("vx0", 1e300),
     r"vx0 = 1e\+300 is outside \[-10, 10\]"),
    ("a start spin over 10^4 rad/s (raw fmi2SetReal)", set_real("omega0", -2e4), r"omega0 = -20000 is outside"),
]

@pytest.mark.parametrize("case,action,message", CASES, ids=[c[0] for c in CASES])
def test_bad_input_returns_an_error_status_and_names_it(case, action, message):
    with Plant("surface") as p:
        with pytest.raises(FMIError) as info:
            action(p)
        assert info.value.status == 3
        assert any(re.search(message, line) for line in info.value.log), info.value.log
        # the instance survives: it can be reset and run again
        p.call("reset")
        p._initialized = False
        p.reset()
        p.step(np.zeros(96))
        assert p.time == pytest.approx(0.01)


def test_rejected_set_changes_nothing():
    """A set call with one bad value among good ones stores none of them."""
    with Plant("surface") as p:
        p.reset()
        with pytest.raises(FMIError):
            p.call("setInteger", [p.vr("valve[1]"), p.vr("valve[2]")], [1, 7])
        assert p.call("getInteger", [p.vr("valve[1]"), p.vr("valve[2]")]) == [0, 0]


def test_each_instance_gets_its_own_log_messages():
    with Plant("surface") as a, Plant("surface") as b:
        a.reset()
        b.reset()
        with pytest.raises(FMIError):
            b.call("setInteger", [b.vr("valve[3]")], [9])
        assert any("valve[3] = 9" in line for line in b.log)
        assert not any("valve[3]" in line for line in a.log)


def test_a_closed_plant_raises_instead_of_crashing():
    p = Plant("strip")
    p.reset()
    p.close()
    for action in (lambda: p.step(np.zeros(38)), lambda: p.sensors, lambda: p.call("getReal", [0])):
        with pytest.raises(PlantClosedError, match="the plant was closed"):
            action()


@pytest.mark.parametrize("status", [2, 3, 4])
def test_fmi_error_carries_the_status_the_fmu_returned(status, monkeypatch):
    """Plant keeps fmpy's real status (discard, error, fatal), not a blanket 'error'."""
    from fmpy.fmi1 import FMICallException

    with Plant("strip") as p:
        def failing(*args):
            raise FMICallException(function="fmi2DoStep", status=status)

        monkeypatch.setattr(p._fmu, "doStep", failing)
        with pytest.raises(FMIError) as info:
            p.call("doStep", 0.0, 0.01)
        assert (info.value.function, info.value.status) == ("fmi2DoStep", status)
        assert ("fmi2Discard", "fmi2Error", "fmi2Fatal")[status - 2] in str(info.value)


def test_a_step_that_overflows_leaves_the_plant_where_it_was_and_a_saved_state_goes_on():
    """fmi2Error, not fmi2OK with a NaN state: the FMU stays at the step's start (x, vx, time), in the Error
    state, from which restoring a saved FMU state goes on with the same trajectory as before."""
    with Plant("surface") as p:
        p.reset(x0=6e-3, y0=7e-3)
        p.step(np.ones(96))
        saved = p.save_state()
        before = p.call("getReal", [p.vr("x"), p.vr("vx")])
        p.call("setReal", [p.vr("disturbance_fx")], [1e304])
        with pytest.raises(FMIError) as info:
            p.call("doStep", 0.01, 0.01)
        assert info.value.status == 3
        assert any("non-finite" in line and "disturbance_fx = 1e+304 N" in line for line in info.value.log)
        assert p.call("getReal", [p.vr("x"), p.vr("vx")]) == before  # Error state: get is allowed
        p.restore_state(saved)
        p.step(np.ones(96))
        assert np.isfinite(p.outputs).all() and p.time == pytest.approx(0.02)
