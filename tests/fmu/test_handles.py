"""Handles that cannot crash the FMU: the registry of live instances and FMU states.

Every instance and state handle an FMI function receives is looked up in the FMU's registry
before it is read: freed, foreign and garbage handles get an error status (and a log message
where the instance is known), never a crash or a read of freed memory; a state only goes to
the instance that made it; the known importer mistake of passing the state itself where its
address is due is named.  Each test's first docstring line states the case and the behaviour
(``docs/BAD_INPUT.md``); ``tests/test_reliability.py`` runs this file under ASan and UBSan.
"""

from __future__ import annotations

import ctypes
import re

import pytest
from conftest import BUILD, fmu_path
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave

from airjet_ctrl import scratch


class Slave2:
    """An FMI 2.0 instance of the surface FMU with its own log, and the library's raw functions."""

    def __init__(self, name: str, folder: str | None = None):
        path = fmu_path("surface")
        md = read_model_description(str(path), validate=False)
        if folder is None:
            folder = scratch.folder("handles")
            extract(str(path), folder)
        self.folder, self.log = folder, []
        self._logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: self.log.append(msg.decode()))
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(self.callbacks))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=False)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.x = next(v.valueReference for v in md.modelVariables if v.name == "x")
        self.valves = [v.valueReference for v in md.modelVariables if v.name.startswith("valve[")]

    @property
    def lib(self):
        return self.fmu.dll

    def raw(self, name, *args, argtypes):
        f = getattr(self.lib, name)
        f.argtypes, f.restype = argtypes, ctypes.c_int
        return f(*args)


P = ctypes.c_void_p


def test_fmi2_calls_on_a_freed_or_garbage_instance_handle_return_an_error():
    """fmi2DoStep, fmi2GetReal, fmi2Reset and fmi2FreeInstance on a freed instance handle, or on garbage pointers (0x10,
    0xdeadbeef, a live state): fmi2Error (3) each, no crash, no read of the freed memory (ASan)."""
    s = Slave2("a")
    handle = s.fmu.component
    state = s.fmu.getFMUstate()
    s.lib.fmi2FreeInstance.argtypes = [P]
    s.lib.fmi2FreeInstance(handle)  # frees the instance, and with it its state (the library stays loaded)
    for bad in (handle, 0x10, 0xDEADBEEF, state):
        assert s.raw("fmi2DoStep", bad, 0.0, 0.01, 1, argtypes=[P, ctypes.c_double, ctypes.c_double, ctypes.c_int]) == 3
        assert s.raw("fmi2Reset", bad, argtypes=[P]) == 3
        vr, out = (ctypes.c_uint * 1)(0), (ctypes.c_double * 1)()
        assert s.raw("fmi2GetReal", bad, vr, 1, out, argtypes=[P, P, ctypes.c_size_t, P]) == 3
        s.lib.fmi2FreeInstance.argtypes = [P]
        s.lib.fmi2FreeInstance(bad)  # void: must simply return


def _refused(call, slave, pattern):
    with pytest.raises(FMICallException) as info:
        call()
    assert info.value.status == 3
    assert any(re.search(pattern, m) for m in slave.log), slave.log


def test_fmi2_a_freed_state_is_refused_by_every_state_function():
    """fmi2SetFMUstate, fmi2SerializedFMUstateSize and fmi2FreeFMUstate with a freed FMU state: fmi2Error, log "FMUstate
    is not a live state of AirJetSurface (freed, ...)", the instance unchanged."""
    s = Slave2("a")
    try:
        state = s.fmu.getFMUstate()
        stale = ctypes.c_void_p(state.value)  # fmpy clears its variable on free: keep the old pointer
        s.fmu.freeFMUstate(state)
        state = stale
        before = s.fmu.getReal([s.x])
        pattern = r"FMUstate is not a live state of AirJetSurface \(freed"
        _refused(lambda: s.fmu.setFMUstate(state), s, "fmi2SetFMUstate: " + pattern)
        s.fmu.reset()
        s.fmu.setupExperiment(startTime=0.0)
        _refused(lambda: s.fmu.serializeFMUstate(state), s, "fmi2SerializedFMUstateSize: " + pattern)
        assert s.fmu.getReal([s.x]) == before
    finally:
        s.fmu.freeInstance()


def test_fmi2_a_state_passed_by_value_instead_of_its_address_is_named():
    """fmi2FreeFMUstate(c, state) and fmi2GetFMUstate(c, state) with the state itself for fmi2FMUstate*: fmi2Error, log
    "FMUstate points to a state itself, not to a variable holding one (pass &state)", the state still usable."""
    s = Slave2("a")
    try:
        state = s.fmu.getFMUstate()
        for fn in ("fmi2FreeFMUstate", "fmi2GetFMUstate"):
            s.fmu.reset()
            assert s.raw(fn, s.fmu.component, state, argtypes=[P, P]) == 3
            assert any(f"{fn}: FMUstate points to a state itself" in m and "(pass &state)" in m for m in s.log), s.log
        s.fmu.reset()
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.setFMUstate(state)  # unharmed
        s.fmu.freeFMUstate(state)
    finally:
        s.fmu.freeInstance()


def test_fmi2_a_state_of_another_instance_is_refused_and_moves_only_by_serialization():
    """fmi2SetFMUstate on instance "b" with a state of instance "a" of the same FMU: fmi2Error, log "FMUstate is a state
    of instance "a", not of "b"", "b" unchanged; serialized by "a" and deserialized by "b", it is "b"'s."""
    a = Slave2("a")
    b = Slave2("b", a.folder)
    try:
        a.fmu.setInteger(a.valves, [1] * len(a.valves))
        for k in range(5):
            a.fmu.doStep(k * 0.01, 0.01)
        moved_x = a.fmu.getReal([a.x])
        state = a.fmu.getFMUstate()
        before = b.fmu.getReal([b.x])
        _refused(lambda: b.fmu.setFMUstate(state), b, r'fmi2SetFMUstate: FMUstate is a state of instance "a", not '
                                                      r'of "b": a state belongs to the instance that made it')
        b.fmu.reset()
        b.fmu.setupExperiment(startTime=0.0)
        b.fmu.enterInitializationMode()
        b.fmu.exitInitializationMode()
        assert b.fmu.getReal([b.x]) == before
        moved = b.fmu.deSerializeFMUstate(a.fmu.serializeFMUstate(state))
        b.fmu.setFMUstate(moved)
        assert b.fmu.getReal([b.x]) == moved_x != before
        b.fmu.freeFMUstate(moved)
        a.fmu.freeFMUstate(state)
    finally:
        a.fmu.freeInstance()
        b.fmu.freeInstance()


def test_fmi2_states_are_freed_with_their_instance():
    """A state of an instance freed since, given to another instance: fmi2Error, log "FMUstate is not a live state", no
    read of the freed state."""
    a = Slave2("a")
    b = Slave2("b", a.folder)
    try:
        state = a.fmu.getFMUstate()
        a.fmu.freeInstance()
        _refused(lambda: b.fmu.setFMUstate(state), b, "fmi2SetFMUstate: FMUstate is not a live state of AirJetSurface")
    finally:
        b.fmu.freeInstance()


def _slave3(name: str, folder: str, log: list):
    path = BUILD / "fmi3" / "AirJetSurface.fmu"
    md = read_model_description(str(path), validate=False)
    s = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate(loggingOn=True, logMessage=lambda env, status, cat, msg: log.append(msg.decode()))
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


def test_fmi3_freed_foreign_and_by_value_handles_are_refused():
    """FMI 3.0: fmi3DoStep on a freed instance or garbage; fmi3SetFMUState with a freed state or one of another
    instance; fmi3FreeFMUState with the state itself: fmi3Error each, no crash, the log names the case."""
    folder = scratch.folder("handles3")
    extract(str(BUILD / "fmi3" / "AirJetSurface.fmu"), folder)
    la, lb = [], []
    a, b = _slave3("a", folder, la), _slave3("b", folder, lb)
    try:
        state = a.getFMUState()
        with pytest.raises(FMICallException):
            b.setFMUState(state)
        assert any('FMUState is a state of instance "a", not of "b"' in m for m in lb), lb
        lib = a.dll
        lib.fmi3FreeFMUState.argtypes, lib.fmi3FreeFMUState.restype = [P, P], ctypes.c_int
        assert lib.fmi3FreeFMUState(a.component, state) == 3
        assert any("fmi3FreeFMUState: FMUState points to a state itself" in m for m in la), la
        a.reset()
        a.enterInitializationMode()
        a.exitInitializationMode()
        stale = ctypes.c_void_p(state.value)
        a.freeFMUState(state)
        with pytest.raises(FMICallException):
            a.setFMUState(stale)
        assert any("FMUState is not a live state of AirJetSurface" in m for m in la), la
        handle = a.component
        lib.fmi3FreeInstance.argtypes = [P]
        lib.fmi3FreeInstance(handle)  # raw: the library stays loaded
        do = lib.fmi3DoStep
        do.argtypes = [P, ctypes.c_double, ctypes.c_double, ctypes.c_int, P, P, P, P]
        do.restype = ctypes.c_int
        flags = [ctypes.c_int() for _ in range(3)] + [ctypes.c_double()]
        for bad in (handle, 0x10, 0xDEADBEEF):
            assert do(bad, 0.0, 0.01, 1, *(ctypes.byref(f) for f in flags)) == 3
    finally:
        b.freeInstance()


def test_the_registry_holds_4096_live_instances_and_refuses_the_next_in_one_message(tmp_path):
    """The plant FMU in one process: 4096 live instances (AJ_REGISTRY_CAPACITY, the documented limit), the 4097th
    refused by fmi2Instantiate (NULL, one error message: the limit is part of the interface, fmu_build/MODEL.md), and a
    freed one makes room again."""
    import ctypes

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    from co_sim.core.plant import find_fmu

    path = find_fmu("surface")
    md = read_model_description(str(path), validate=False)
    folder = extract(str(path), unzipdir=str(tmp_path / "x"))
    messages = []  # (status, category): the text is a vararg ("%s", message) a ctypes callback cannot read
    logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: messages.append((status, cat.decode())))
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = logger
    callbacks.allocateMemory, callbacks.freeMemory = defaultCallbacks.allocateMemory, defaultCallbacks.freeMemory
    slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier="AirJetSurface", instanceName="probe")
    new, free = slave.dll.fmi2Instantiate, slave.dll.fmi2FreeInstance
    new.restype, free.argtypes = ctypes.c_void_p, [ctypes.c_void_p]
    args = (b"i", 1, md.guid.encode(), b"", ctypes.byref(callbacks), 0, 0)
    live = []
    try:
        for _ in range(4096):
            handle = new(*args)
            assert handle, f"instance {len(live) + 1} refused: {messages[-1:]}"
            live.append(handle)
        before = len(messages)
        assert new(*args) is None
        assert messages[before:] == [(3, "logStatusError")]  # one fmi2Error message: "... 4096 instances ... alive"
        free(live.pop())
        handle = new(*args)
        assert handle
        live.append(handle)
    finally:
        for handle in live:
            free(handle)
