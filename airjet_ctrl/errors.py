"""The project's exception types: one per kind of failure.

Each subclasses the built-in exception a caller would expect, so code can
catch either ``AirJetError`` or, say, ``ValueError``.
"""

__all__ = ["AirJetError", "LayoutError"]


class AirJetError(Exception):
    """Base class of every error raised by AirJet."""


class LayoutError(AirJetError, ValueError):
    """A layout file or layout data is malformed; the message names the field."""
