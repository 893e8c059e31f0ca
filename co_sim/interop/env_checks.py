"""The environments' argument checks: actions against their spaces, nothing truncated, wrapped or broadcast, and
the short reprs of the messages that name what was refused (co_sim.interop.envs)."""

from __future__ import annotations

import functools
import reprlib

import numpy as np

from airjet_ctrl.controller import N_ACTIONS
from airjet_ctrl.errors import InputError

__all__ = ["checked_actions", "is_action", "INT_TYPES", "unsigned", "short", "kind", "listing"]


def listing(names, limit: int = 8, shown=repr) -> str:
    """``'a', 'b', ...`` for an error message: the first ``limit`` names, then how many in all."""
    shown = ", ".join(map(shown, names[:limit]))
    return shown if len(names) <= limit else f"{shown}, ... ({len(names)} in all)"



def checked_actions(action, shape: tuple, name: str, expected: str) -> np.ndarray:
    """``action`` as an integer array of ``shape`` with entries in {0, 1, 2}, or InputError naming the entry.

    Nothing is truncated, wrapped or broadcast: lists and tuples (nested for more than one
    dimension) of ints are taken, bools, floats (even with integer values), strings and
    other shapes are refused.
    """
    a = action
    if not isinstance(a, np.ndarray):
        if isinstance(a, (list, tuple)):
            refuse_entries(a, name, expected, is_integer)
        try:
            a = np.asarray(a)
        except (ValueError, TypeError):  # ragged nesting
            raise InputError(f"{name} = {short(action)}: ragged, not an array; {expected}") from None
    if a.dtype.kind in "iu" and a.shape == shape:
        # one reduction: negative entries become huge in the unsigned view of the same width
        if a.view(unsigned(a.dtype)).max() < N_ACTIONS:
            return a
        bad = np.argwhere((a < 0) | (a >= N_ACTIONS))
        at = tuple(int(j) for j in bad[0])
        more = f" ({len(bad)} entries outside)" if len(bad) > 1 else ""
        raise InputError(f"{name}{at_index(at)} = {a[at]} is outside {{0, 1, 2}}{more}; {expected}")
    if isinstance(action, (list, tuple)) and a.dtype == object:  # ints beyond int64
        refuse_entries(action, name, expected, is_action)
    what = "" if isinstance(action, np.ndarray) else f" (a {kind(action)})"
    raise InputError(f"{name} = {short(action)}{what}: shape {a.shape}, dtype {a.dtype}; {expected}")


def refuse_entries(seq, name: str, expected: str, ok, at: tuple = ()) -> None:
    """InputError naming the first entry of nested lists and tuples that is not ``ok``."""
    if ok is is_integer and set(map(type, seq)) <= INT_TYPES:  # the usual case, without a loop in Python
        return
    for i, v in enumerate(seq):
        if isinstance(v, (list, tuple)):
            refuse_entries(v, name, expected, ok, at + (i,))
        elif isinstance(v, np.ndarray) and v.ndim > 0:
            if v.dtype.kind not in "iu":
                raise InputError(f"{name}{at_index(at + (i,))} = {short(v)} (numpy.ndarray of {v.dtype}) is not "
                                 f"integers in {{0, 1, 2}}; {expected}")
        elif not ok(v):
            raise InputError(f"{name}{at_index(at + (i,))} = {short(v)} ({kind(v)}) is not an integer in {{0, 1, 2}}; "
                             f"{expected}")


def at_index(index: tuple) -> str:
    return f"[{', '.join(map(str, index))}]"


def is_integer(v) -> bool:
    """Whether ``v`` is an int, a numpy integer or a 0-d integer array (range checked later)."""
    return type(v) in INT_TYPES or (isinstance(v, np.ndarray) and v.shape == () and v.dtype.kind in "iu")


#: the scalar types of an integer action (bool is not one: True would be action 1)
INT_TYPES = frozenset({int} | {t for t in np.sctypeDict.values()
                               if issubclass(t, np.integer) and not issubclass(t, np.timedelta64)})


@functools.cache
def unsigned(dtype: np.dtype) -> np.dtype:
    """The unsigned integer dtype of ``dtype``'s width: viewed through it, a negative entry is huge."""
    return np.dtype(dtype.str.replace("i", "u"))


def is_action(v) -> bool:
    """Whether ``v`` is one action in {0, 1, 2}: an int, a numpy integer or a 0-d integer array (as
    Discrete(3).contains)."""
    if type(v) in INT_TYPES or (isinstance(v, np.ndarray) and v.shape == () and v.dtype.kind in "iu"):
        return bool(0 <= v < N_ACTIONS)
    return False


def short(v) -> str:
    """A repr short enough for a one-line message."""
    if isinstance(v, np.ndarray):
        return np.array2string(v, threshold=8, edgeitems=3)
    return str(v) if isinstance(v, np.generic) else reprlib.repr(v)


def kind(v) -> str:
    """The type's name for a message: ``int``, ``numpy.bool``, ``numpy.ndarray``."""
    t = type(v)
    return f"numpy.{t.__name__}" if t.__module__ == "numpy" else t.__name__
