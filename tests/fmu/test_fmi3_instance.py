"""The FMI 3.0 adapter over the instance layer: state masks, FMU states per the standard, log categories.

The FMI 3.0 standard (section 2.3.1, super state "FMU State Setable") allows the FMU-state
functions from instantiation to fmi3FreeInstance: in Instantiated, Initialization Mode,
Step Mode and Terminated, also after an fmi3Error (which leads to Terminated).  The other
functions have narrower masks, checked here one by one with the message they log.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import BUILD
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave

from airjet_ctrl import scratch

ERROR = 3


def fmu3(layout: str = "strip"):
    return BUILD / "fmi3" / f"AirJet{layout.capitalize()}.fmu"


@pytest.fixture(scope="module")
def unzipped():
    return extract(str(fmu3()), unzipdir=scratch.folder("fmi3"))


class Inst:
    """One FMI 3.0 instance through fmpy, with every log message kept as (status, category, message)."""

    def __init__(self, folder, logging_on=False):
        self.md = read_model_description(str(fmu3()))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.n = next(v.dimensions[0].start for v in self.md.modelVariables if v.name == "valve")
        self.log: list[tuple[int, str, str]] = []
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=folder,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="t")
        self.fmu.instantiate(loggingOn=logging_on, logMessage=self._log)

    def _log(self, env, status, category, message):
        self.log.append((status, category.decode(), message.decode()))

    def status(self, name, *args):
        """The status of a call (0 for OK), instead of fmpy's exception."""
        try:
            getattr(self.fmu, name)(*args)
            return 0
        except FMICallException as exc:  # fmpy raises on a status > warning
            return exc.status

    def messages(self, category=None):
        return [m for s, c, m in self.log if category is None or c == category]

    def start(self):
        self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()

    def step(self, k):
        self.fmu.setInt8([self.vr["valve"]], [1] * self.n)
        self.fmu.doStep(k * 0.01, 0.01)

    def y(self):
        return self.fmu.getFloat64([self.vr["y"]])[0]

    def close(self):
        self.fmu.freeInstance()


@pytest.fixture
def inst(unzipped):
    i = Inst(unzipped, logging_on=True)  # FMI 3.0: with logging off not even errors are logged
    yield i
    i.close()


def _round_trip(i: Inst):
    """get, serialize, deserialize and set an FMU state in the instance's current state."""
    s = i.fmu.getFMUState()
    data = i.fmu.serializeFMUState(s)
    i.fmu.setFMUState(i.fmu.deserializeFMUState(data))
    i.fmu.freeFMUState(s)


def test_fmu_state_functions_work_in_every_state_of_fmu_state_setable(inst):
    _round_trip(inst)                                 # Instantiated
    inst.fmu.enterInitializationMode(startTime=0.0)
    _round_trip(inst)                                 # Initialization Mode
    inst.fmu.exitInitializationMode()
    _round_trip(inst)                                 # Step Mode
    inst.fmu.terminate()
    _round_trip(inst)                                 # Terminated
    assert inst.messages("logStatusError") == []


def test_a_state_saved_in_step_mode_brings_a_terminated_instance_back(inst):
    inst.start()
    inst.step(0)
    saved = inst.fmu.getFMUState()
    y_saved = inst.y()
    for k in range(1, 5):
        inst.step(k)
    inst.fmu.terminate()
    assert inst.status("doStep", 0.05, 0.01) == ERROR   # Terminated: no step
    inst.fmu.setFMUState(saved)                        # back to Step Mode at t = 0.01
    assert inst.y() == y_saved
    inst.step(1)
    assert inst.fmu.getFloat64([inst.vr["time"]])[0] == pytest.approx(0.02)


def test_after_an_error_the_instance_is_terminated_and_a_saved_state_restores_it(inst):
    inst.start()
    saved = inst.fmu.getFMUState()
    assert inst.status("doStep", 0.5, 0.01) == ERROR   # wrong communication point
    assert any("currentCommunicationPoint = 0.5 s" in m for m in inst.messages("logStatusError"))
    # Terminated (after the error): no set, no step, but get and the FMU-state functions
    assert inst.status("setInt8", [inst.vr["valve"]], [0] * inst.n) == ERROR
    assert any("fmi3SetInt8 must not be called in the current state" in m for m in inst.messages())
    assert inst.status("doStep", 0.0, 0.01) == ERROR
    assert np.isfinite(inst.y())
    _round_trip(inst)
    inst.fmu.setFMUState(saved)
    inst.step(0)


@pytest.mark.parametrize("state,call,args", [
    ("Instantiated", "doStep", (0.0, 0.01)),
    ("Instantiated", "terminate", ()),
    ("Instantiated", "exitInitializationMode", ()),
    ("InitializationMode", "doStep", (0.0, 0.01)),
    ("InitializationMode", "enterInitializationMode", ()),
    ("StepMode", "enterInitializationMode", ()),
    ("StepMode", "exitInitializationMode", ()),
    ("Terminated", "terminate", ()),
    ("Terminated", "setFloat64", None),
    ("Terminated", "doStep", (0.0, 0.01)),
])
def test_every_function_is_refused_outside_its_states(inst, state, call, args):
    if state != "Instantiated":
        inst.fmu.enterInitializationMode(startTime=0.0)
    if state in ("StepMode", "Terminated"):
        inst.fmu.exitInitializationMode()
    if state == "Terminated":
        inst.fmu.terminate()
    if args is None:
        args = ([inst.vr["disturbance_fx"]], [0.0])
    assert inst.status(call, *args) == ERROR
    fmi_name = "fmi3" + call[0].upper() + call[1:]
    assert f"{fmi_name} must not be called in the current state ({state})." in inst.messages("logStatusError")


def test_get_is_allowed_in_instantiated_and_gives_the_start_values(inst):
    """FMI 3.0 (unlike 2.0) allows fmi3Get in Instantiated: the start values of modelDescription.xml."""
    starts = {v.name: float(v.start) for v in inst.md.modelVariables if v.name in ("m", "y0", "rtol")}
    got = inst.fmu.getFloat64([inst.vr[n] for n in starts])
    assert got == list(starts.values())


def test_nvalues_must_match_the_array_lengths(inst):
    inst.start()
    assert inst.status("setInt8", [inst.vr["valve"]], [0] * (inst.n - 1)) == ERROR
    assert any(f"nValues = {inst.n - 1}, the value references address {inst.n} values" in m
               for m in inst.messages("logStatusError"))


def test_time_cannot_be_set(inst):
    assert inst.status("setFloat64", [inst.vr["time"]], [1.0]) == ERROR
    assert any("time (value reference 0) cannot be set" in m for m in inst.messages("logStatusError"))


def test_stop_time_before_start_time_is_refused(inst):
    assert inst.status("enterInitializationMode", None, 1.0, 0.5) == ERROR
    assert any("stopTime = 0.5 is before startTime = 1" in m for m in inst.messages("logStatusError"))


# --- log categories ---------------------------------------------------------------------------


def test_every_declared_category_is_accepted_and_an_unknown_one_refused(inst):
    declared = [c.name for c in inst.md.logCategories]
    assert declared == ["logEvents", "logStatusWarning", "logStatusError", "logIntegrator", "logAll"]
    for name in declared:
        assert inst.status("setDebugLogging", True, [name]) == 0, name
    assert inst.status("setDebugLogging", True, ["logEvents", "logNothing"]) == ERROR
    assert any('unknown log category "logNothing"' in m for m in inst.messages("logStatusError"))


def test_a_refused_category_list_changes_nothing(inst):
    inst.fmu.setDebugLogging(True, ["logEvents"])
    assert inst.status("setDebugLogging", True, ["logIntegrator", "nope"]) == ERROR
    inst.start()
    inst.step(0)
    assert inst.messages("logIntegrator") == []          # logIntegrator was not switched on
    assert any(m.startswith("initialized at t = 0 s") for m in inst.messages("logEvents"))


def test_a_disabled_category_is_not_logged_and_an_enabled_one_is(inst):
    inst.fmu.setDebugLogging(True, ["logEvents"])
    inst.start()
    inst.step(0)
    assert inst.messages("logIntegrator") == []
    assert inst.messages("logEvents")
    inst.fmu.setDebugLogging(True, ["logIntegrator"])
    inst.step(1)
    steps = inst.messages("logIntegrator")
    assert len(steps) == 1 and steps[0].startswith("step to t = 0.02 s:")
    n_events = len(inst.messages("logEvents"))
    inst.fmu.setDebugLogging(False, [])                  # logging off: no debug output at all
    inst.step(2)
    assert len(inst.messages("logIntegrator")) == 1 and len(inst.messages("logEvents")) == n_events


def test_no_categories_means_all_and_errors_are_logged_while_logging_is_on(unzipped):
    i = Inst(unzipped, logging_on=True)                 # loggingOn at instantiation: every category
    i.start()
    i.step(0)
    assert i.messages("logEvents") and i.messages("logIntegrator")
    i.fmu.setDebugLogging(True, ["logEvents"])          # errors stay on with any category list
    assert i.status("doStep", 9.0, 0.01) == ERROR
    assert any("is not the FMU's time" in m for m in i.messages("logStatusError"))
    i.close()


def test_with_logging_switched_off_nothing_is_logged_errors_included(unzipped):
    """FMI 3.0, 2.3.1: "If loggingOn == fmi3False, then any logging is disabled and the logMessage callback
    function is not called by the FMU" (FMI 2.0 keeps logging errors: tests/fmu/test_instance_logging.py)."""
    i = Inst(unzipped, logging_on=True)
    i.start()
    i.fmu.setDebugLogging(False, [])
    n = len(i.log)
    i.step(0)
    assert i.status("doStep", 9.0, 0.01) == ERROR       # an error: not logged either
    assert i.status("setDebugLogging", True, ["logNothing"]) == ERROR  # refused while logging is off: silent
    assert i.log[n:] == []
    i.close()


def test_with_logging_off_at_instantiation_the_callback_is_never_called(unzipped):
    i = Inst(unzipped, logging_on=False)
    i.start()
    i.step(0)
    assert i.status("doStep", 9.0, 0.01) == ERROR
    assert i.status("setFloat64", [i.vr["time"]], [1.0]) == ERROR
    assert i.log == []
    i.close()


@pytest.mark.parametrize("logging_on", [False, True])
def test_a_failed_instantiation_logs_its_reason_only_with_logging_on(unzipped, logging_on):
    log = []
    md = read_model_description(str(fmu3()))
    fmu = FMU3Slave(guid="{not-this-fmu}", unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="t")
    with pytest.raises(Exception):
        fmu.instantiate(loggingOn=logging_on, logMessage=lambda env, status, cat, msg: log.append(msg.decode()))
    if logging_on:
        assert any('instantiation token "{not-this-fmu}" does not match' in m for m in log), log
    else:
        assert log == []


def test_a_step_that_overflows_is_an_error_and_the_fmu_stays_where_it_was(inst):
    """fmi3Error (not fmi3OK with a NaN state), a message naming the cause, the time and state of the step's start."""
    inst.start()
    inst.step(0)
    before = inst.fmu.getFloat64([inst.vr["time"], inst.vr["x"], inst.vr["vx"]])
    inst.fmu.setFloat64([inst.vr["disturbance_fx"]], [1e304])
    assert inst.status("doStep", 0.01, 0.01) == ERROR
    assert any(m.startswith("fmi3DoStep: integrator: the state became non-finite") and "disturbance_fx = 1e+304 N" in m
               for m in inst.messages("logStatusError"))
    assert inst.fmu.getFloat64([inst.vr["time"], inst.vr["x"], inst.vr["vx"]]) == before


def test_an_fmi2_state_is_not_an_fmi3_state(unzipped):
    """The instance layer's serialization carries the FMI version and the FMU's token in its header."""
    from co_sim import Plant

    with Plant("strip") as p:
        p.reset()
        data = p.serialize_state(p.save_state())
    i = Inst(unzipped, logging_on=True)
    assert i.status("deserializeFMUState", data) == ERROR
    assert any("fmi3DeserializeFMUState" in m and ("not a serialized state" in m or "bytes given" in m)
               for m in i.messages("logStatusError"))
    i.close()
