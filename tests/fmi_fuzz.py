"""What the FMI call-sequence fuzzers share (test_controller_fuzz, test_learning_fmu, test_fmu3_fuzz): FMI's
status codes, the modes the model of an instance names, the functions allowed in one mode only, quiet FMI 2.0
callbacks, and one checked call for a hypothesis state machine."""

from __future__ import annotations

import ctypes

from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
INSTANTIATED, INIT, TERMINATED, UNKNOWN = "Instantiated", "InitializationMode", "Terminated", "?"
STEP2, STEP3 = "StepComplete", "StepMode"
#: the FMI 2.0 functions allowed in one mode only (section 4.2.4)
ONLY_IN2 = {"fmi2EnterInitializationMode": INSTANTIATED, "fmi2ExitInitializationMode": INIT, "fmi2DoStep": STEP2}
#: the FMI 3.0 functions whose modes FMI 3.0 fixes without doubt (co-simulation, no event mode)
ONLY_IN3 = {"fmi3EnterInitializationMode": INSTANTIATED, "fmi3ExitInitializationMode": INIT, "fmi3DoStep": STEP3,
            "fmi3Terminate": STEP3}
VR2 = ctypes.c_uint

_quiet = fmi2CallbackLoggerTYPE(lambda *a: None)
#: FMI 2.0 callbacks that log nothing
QUIET_CALLBACKS = fmi2CallbackFunctions()
QUIET_CALLBACKS.logger = _quiet
QUIET_CALLBACKS.allocateMemory = defaultCallbacks.allocateMemory
QUIET_CALLBACKS.freeMemory = defaultCallbacks.freeMemory


class CheckedCalls:
    """A state machine's calls into one instance (``self.f``: the library's functions; ``self.state``: the mode
    the model says).  Subclasses set ``ONLY_IN``, ``COVERAGE`` (a Counter of names and (name, status)) and
    ``UNKNOWN_AFTER`` (the functions whose error leaves the mode to the FMU; None: every function)."""

    ONLY_IN: dict = {}
    UNKNOWN_AFTER: tuple | None = ()

    def call(self, name, *args, valid=None):
        """Call, check the status (never Fatal; refused outside the one mode; OK with ``valid`` arguments in its
        mode) and follow the mode; returns the status."""
        self.COVERAGE[name] += 1
        status = self.f[name](*args)
        assert status in (OK, WARNING, DISCARD, ERROR), (name, status)
        self.COVERAGE[name, status] += 1
        if name in self.ONLY_IN and self.state not in (self.ONLY_IN[name], UNKNOWN):
            assert status == ERROR, f"{name} in {self.state} returned {status}"
            return status  # refused: the instance keeps its mode
        if valid and self.state == self.ONLY_IN.get(name, self.state):
            assert status == OK, f"{name} with valid arguments in {self.state} returned {status}"
        if status == ERROR and (self.UNKNOWN_AFTER is None or name in self.UNKNOWN_AFTER):
            self.state = UNKNOWN
        return status

    def initialize2(self) -> bool:
        """FMI 2.0's setup and initialization with valid arguments, the mode followed; True when it reached Step
        mode."""
        if self.call("fmi2SetupExperiment", self.c, 0, 0.0, 0.0, 0, 0.0) != OK:
            return False
        if self.call("fmi2EnterInitializationMode", self.c, valid=True) == OK:
            self.state = INIT
        if self.call("fmi2ExitInitializationMode", self.c, valid=True) == OK:
            self.state = STEP2
            return True
        return False
