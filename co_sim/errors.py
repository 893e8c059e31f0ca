"""Exceptions of the co-simulation master (built on the toolbox's base class)."""

from airjet_ctrl.errors import AirJetError

__all__ = ["FMIError", "FMUFileError", "AirJetError"]

_STATUS = {1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal", 5: "fmi2Pending"}


class FMIError(AirJetError, RuntimeError):
    """An FMI function returned an error status.

    Attributes
    ----------
    function : str
        The FMI function (or fmpy method) that failed.
    status : int
        Its status code (2: discard, 3: error, 4: fatal).
    log : list of str
        The FMU's latest log messages, oldest first.
    """

    def __init__(self, function: str, status: int, log: list[str]):
        self.function, self.status, self.log = function, status, list(log)
        detail = f": {self.log[-1]}" if self.log else ""
        super().__init__(f"{function} returned {_STATUS.get(status, status)}{detail}")


class FMUFileError(AirJetError, FileNotFoundError):
    """An FMU file is missing, unreadable or not an AirJet FMU."""
