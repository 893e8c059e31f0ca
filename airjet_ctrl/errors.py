"""The project's exception types: one per kind of failure.

Every error AirJet raises on purpose is an :class:`AirJetError`.  Each kind also
subclasses the built-in exception a caller would expect, so code can catch
either ``AirJetError`` (or the kind) or, say, ``ValueError``:

============================  ==============================  =================================
kind                          built-in base                   raised when
============================  ==============================  =================================
:class:`InputError`           ``ValueError``                  an argument, option or parameter
                                                              is out of its range or form
:class:`FileFormatError`      ``ValueError``                  a file exists but is not what it
                                                              should be (layout, policy, sweep)
:class:`LayoutError`          (a :class:`FileFormatError`)    a layout is malformed
``co_sim.FMIError``           ``RuntimeError``                an FMI function returned an error
                                                              status (it carries the status)
``co_sim.PlantClosedError``   ``RuntimeError``                a closed plant is used
:class:`MachineError`         ``OSError``                     the machine refused: a full disk, a
                                                              file-size limit, an unwritable or
                                                              missing temporary folder
``airjet_gen.ExportError``    ``ValueError``                  a controller cannot be exported
                                                              as asked (format, size, platform)
============================  ==============================  =================================

Anything else escaping AirJet is a bug, and the command line shows its traceback.
"""

import errno

__all__ = ["AirJetError", "InputError", "FileFormatError", "LayoutError", "MachineError", "MACHINE_ERRNOS"]


class AirJetError(Exception):
    """Base class of every error raised on purpose by AirJet."""


class InputError(AirJetError, ValueError):
    """A value given by the user (argument, option, parameter) is out of its range or form.

    The message names the input and the expected form.
    """


class FileFormatError(AirJetError, ValueError):
    """A file exists but does not hold what it should; the message names the file and the field."""


class LayoutError(FileFormatError):
    """A layout file or layout data is malformed; the message names the field."""


class MachineError(AirJetError, OSError):
    """The machine refused what AirJet asked of it (a full disk, a file-size limit, an unwritable or missing
    temporary folder); the message names the file and the cause, and nothing is left half-written."""


#: the errno values of an OSError that are the machine's refusal, not AirJet's bug: no space, a file too large, a
#: quota, a read-only file system, no permission, too many open files; and a path the system cannot take (a name
#: too long, a file where a folder should be, a loop of links)
MACHINE_ERRNOS = frozenset(getattr(errno, n) for n in (
    "ENOSPC", "EFBIG", "EDQUOT", "EROFS", "EACCES", "EPERM", "EMFILE", "ENFILE", "ENAMETOOLONG", "ENOTDIR", "ELOOP",
    "EISDIR") if hasattr(errno, n))
