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
``airjet_gen.ExportError``    ``ValueError``                  a controller cannot be exported
                                                              as asked (format, size, platform)
============================  ==============================  =================================

Anything else escaping AirJet is a bug, and the command line shows its traceback.
"""

__all__ = ["AirJetError", "InputError", "FileFormatError", "LayoutError"]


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
