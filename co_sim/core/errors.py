"""Exceptions of the co-simulation master (built on the toolbox's taxonomy, :mod:`airjet_ctrl.errors`)."""

from airjet_ctrl.errors import AirJetError, FileFormatError, InputError

__all__ = ["AirJetError", "InputError", "FileFormatError", "FMIError", "FMUFileError", "PlantClosedError",
           "STATUS_NAMES"]

#: FMI 2.0 status codes by name (fmi2Status)
STATUS_NAMES = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal",
                5: "fmi2Pending"}


class FMIError(AirJetError, RuntimeError):
    """An FMI function returned an error status.

    Attributes
    ----------
    function : str
        The FMI function that failed (``"fmi2DoStep"``).
    status : int or None
        The status it returned (2: discard, 3: error, 4: fatal), as the FMU returned it;
        None when the call failed before the FMU could answer (a ctypes error).
    log : list of str
        The FMU's latest log messages, oldest first.
    """

    def __init__(self, function: str, status: int | None, log: list[str]):
        self.function, self.status, self.log = function, status, list(log)
        detail = f": {self.log[-1]}" if self.log else ""
        said = "failed" if status is None else f"returned {STATUS_NAMES.get(status, status)}"
        super().__init__(f"{function} {said}{detail}")


class PlantClosedError(AirJetError, RuntimeError):
    """A plant was used after :meth:`~co_sim.Plant.close` (its FMU is unloaded)."""


class FMUFileError(FileFormatError, FileNotFoundError):
    """An FMU file is missing, unreadable or not an AirJet FMU."""
