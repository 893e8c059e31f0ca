"""What every file reader of AirJet shares: text read only up to a stated size, and the reason a file is refused.

Each kind of file AirJet reads has one reader, and next to it one ``why_refused`` that returns the
message the reader would raise (or None): the command line (``airjet check``) and the API call the
same function. The readers of ``airjet_ctrl`` (policy files, layouts, thrust maps) are here and in
:mod:`airjet_ctrl.policies`; those of the co-simulation (checkpoints, sweeps, run folders, FMUs) are
gathered with them by :mod:`co_sim.interop.files`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from pathlib import Path

from .errors import AirJetError, FileFormatError

__all__ = ["MAX_TEXT_BYTES", "finite_number", "read_text", "refusal", "show"]

#: the most a text file AirJet reads may hold (a layout, a sweep TOML, a run's summary), bytes: AirJet's largest,
#: the surface's layout, is 9.8 kB
MAX_TEXT_BYTES = 16 * 2**20


def read_text(path: str | Path, error: type[FileFormatError], what: str, limit: int = MAX_TEXT_BYTES) -> str:
    """The text of ``path``, refused as ``error`` (naming ``what`` the file should be) if it is missing, not a
    file, larger than ``limit`` bytes (checked before reading) or not UTF-8."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if not path.is_file():
            raise error(f"{path}: not a regular file; expected {what}")
        if size > limit:
            raise error(f"{path}: {size} bytes; {what} holds at most {limit}")
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: no such file; expected {what}") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a UTF-8 text file; expected {what}") from None
    except OSError as exc:
        raise error(f"{path}: cannot be read ({exc.strerror}); expected {what}") from None


def refusal(read: Callable, *args, **kwargs) -> str | None:
    """The message of the :class:`~airjet_ctrl.errors.AirJetError` that ``read(*args, **kwargs)`` raises, or None
    if it returns: what every ``why_refused`` is, over its reader."""
    try:
        read(*args, **kwargs)
    except AirJetError as exc:
        return str(exc)
    return None


def finite_number(value) -> bool:
    """A real number, not a bool, that a float holds finitely (an integer of 400 digits is not: ``float`` of it
    overflows, and ``math.isfinite`` of it raises instead of answering)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def show(value, limit: int = 60) -> str:
    """A value read from a file or an option as a message shows it: its repr, cut to ``limit`` characters (an
    integer too long for ``repr``, over 4300 digits, by its length)."""
    try:
        text = repr(value)
    except ValueError:
        return f"<an integer of about {value.bit_length() * 30103 // 100000} digits>"
    return text if len(text) <= limit else text[:limit - 3] + "..."
