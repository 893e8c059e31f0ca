"""The tables files the learning FMUs write (``tables_out``) and read (``tables_in``), read in Python.

A tables file is the learning FMU's whole state (its ``Dynamic``: the header of ``fmi2_shell_state.h``,
the episode, and each cell's tables), written by the FMU at the end of an episode so that the next
episode, in the same tool or another, continues from it. Two kinds:

- the surface's learning FMU (``AirJetLearningController``, FMI 2.0 "ALRN", FMI 3.0 "AL33"): one file
  for every cell;
- a learning cell FMU (one per nozzle, FMI 2.0 "ALCL", FMI 3.0 "ALC3"): one file per cell.

The FMUs' C refuses a damaged file itself (an error status and a logged message); this module is the
Python side, for studies and for ``airjet check``: :func:`read_tables` and :func:`read_cell_tables`
check each file whole before they take anything in (its size against the layout's, stat'ed before a
byte is read; the header's magic, kind and byte count; every value finite, SOaN's frequencies F in
[0, 1], the visited flags 0 or 1, each greedy action one of the cell's), and :func:`why_refused` says
why a file is refused, or None.

The structures mirror the C (``learning_cell.c``'s cell, :class:`airjet_ctrl.native._Cell`); a build
whose layout differs writes files of another size, which are refused as "not a tables file of this
build".
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from .errors import FileFormatError
from .native import _Cell
from .readers import refusal

__all__ = ["TablesFileError", "read_cell_tables", "read_tables", "why_refused"]

#: the header's magic ("ALST"), and each FMU's kind magic
STATE_MAGIC = 0x414C5354
SURFACE_KINDS = {0x414C524E: "FMI 2.0 learning FMU", 0x414C3333: "FMI 3.0 learning FMU"}
CELL_KINDS = {0x414C434C: "FMI 2.0 learning cell FMU", 0x414C4333: "FMI 3.0 learning cell FMU"}
#: the surface's cells (the learning FMU's build for the surface layout)
SURFACE_CELLS = 96
#: the actions a cell's greedy table may hold: an action index, or -1 (no greedy action yet)
_ACTIONS = (-1, 0, 1, 2)


class TablesFileError(FileFormatError):
    """A tables file of a learning FMU is missing, of another build, damaged or holds impossible values."""


class _Episode(ctypes.Structure):
    _fields_ = [("steps", ctypes.c_int64), ("started", ctypes.c_int32), ("done", ctypes.c_int32),
                ("reward", ctypes.c_double)]


def _surface_dynamic(n_cells: int):
    """The learning FMU's Dynamic (fmi2_learning.c, after fmi2_shell_state.h's header) as a ctypes structure."""

    class _Dynamic(ctypes.Structure):
        _fields_ = [("magic", ctypes.c_uint32), ("version", ctypes.c_uint32), ("kind_magic", ctypes.c_uint32),
                    ("bytes", ctypes.c_uint32), ("mode", ctypes.c_uint32), ("ep", _Episode),
                    ("seed", ctypes.c_int32),
                    ("learning", ctypes.c_int32), ("max_periods", ctypes.c_int32), ("episode", ctypes.c_int32),
                    ("valves", ctypes.c_int8 * n_cells), ("cells", _Cell * n_cells)]

    return _Dynamic


class _CellDynamic(ctypes.Structure):
    """A learning cell FMU's Dynamic (fmi2_cell.c)."""

    _fields_ = [("magic", ctypes.c_uint32), ("version", ctypes.c_uint32), ("kind_magic", ctypes.c_uint32),
                ("bytes", ctypes.c_uint32), ("mode", ctypes.c_uint32), ("ep", _Episode), ("cell", ctypes.c_int32),
                ("seed", ctypes.c_int32), ("learning", ctypes.c_int32), ("held_bits", ctypes.c_uint8),
                ("valve", ctypes.c_int8), ("state", _Cell)]


def _raw(path: Path, structure, kinds: dict, what: str) -> bytes:
    """The bytes of ``path`` if it is one whole ``structure`` of one of ``kinds`` (its size stat'ed first)."""
    want = ctypes.sizeof(structure)
    try:
        if not path.is_file():
            raise TablesFileError(f"{path}: {'not a regular file' if path.exists() else 'no such file'}; expected "
                                  f"{what}")
        size = path.stat().st_size
        if size != want:
            raise TablesFileError(f"{path}: {size} bytes; {what} of this build is {want} bytes (another build, "
                                  "another layout, or a truncated file)")
        raw = path.read_bytes()
    except OSError as exc:
        raise TablesFileError(f"{path}: cannot be read ({exc.strerror}); expected {what}") from None
    magic, _, kind, count = np.frombuffer(raw[:16], dtype="<u4")
    if magic != STATE_MAGIC or kind not in kinds:
        raise TablesFileError(f"{path}: its header is not that of {what} (magic {int(magic):#x}, kind "
                              f"{int(kind):#x}; expected {STATE_MAGIC:#x} and one of "
                              f"{', '.join(f'{k:#x}' for k in kinds)})")
    if count != size:
        raise TablesFileError(f"{path}: its header counts {int(count)} bytes; the file holds {size}")
    return raw


def _tables(path: Path, cells) -> dict:
    """Each cell's tables, checked: Q, Qmax, F, E (M, 32, 3), visited, greedy (M, 32), episodes (M,)."""
    out = {k: np.array([np.array(getattr(c, k)[:]).reshape(32, 3) for c in cells]) for k in ("Q", "Qmax", "F", "E")}
    visited = np.array([np.array(c.visited[:]).reshape(32, 3) for c in cells])
    out["greedy"] = np.array([np.array(c.greedy[:]) for c in cells])
    out["episodes"] = np.array([c.episode for c in cells])
    for name in ("Q", "Qmax", "F", "E"):
        bad = int(np.size(out[name]) - np.isfinite(out[name]).sum())
        if bad:
            raise TablesFileError(f"{path}: table {name} holds {bad} non-finite value(s) (nan or inf)")
    if ((out["F"] < 0) | (out["F"] > 1)).any():
        raise TablesFileError(f"{path}: table F holds {int(((out['F'] < 0) | (out['F'] > 1)).sum())} value(s) "
                              "outside [0, 1]: SOaN's frequencies are probabilities")
    if not np.isin(visited, (0, 1)).all():
        raise TablesFileError(f"{path}: the visited flags hold values other than 0 and 1")
    if not np.isin(out["greedy"], _ACTIONS).all():
        raise TablesFileError(f"{path}: the greedy table holds actions outside {list(_ACTIONS)}")
    out["visited"] = visited.astype(bool)
    return out


def read_tables(path: str | Path, n_cells: int = SURFACE_CELLS) -> dict:
    """The cells' tables in a tables file of the surface's learning FMU (its ``tables_out``), checked whole: Q,
    Qmax, F, E (M, 32, 3), visited, greedy (M, 32), and each cell's episode count.

    Raises
    ------
    TablesFileError
        The file is missing, of another build (its size), damaged (its header) or holds impossible values.
    """
    path = Path(path)
    kind = _surface_dynamic(n_cells)
    raw = _raw(path, kind, SURFACE_KINDS, f"a tables file of the learning FMU ({n_cells} cells)")
    return _tables(path, kind.from_buffer_copy(raw).cells)


def read_cell_tables(paths: list[str | Path]) -> dict:
    """The tables in the tables files of the learning cell FMUs (one per cell, in cell order), each checked whole,
    as :func:`read_tables` returns them."""
    if not paths:
        raise TablesFileError("read_cell_tables: no tables file given; expected one per cell, in cell order")
    each = []
    for path in map(Path, paths):
        raw = _raw(path, _CellDynamic, CELL_KINDS, "a tables file of the learning cell FMU")
        each.append(_tables(path, [_CellDynamic.from_buffer_copy(raw).state]))
    return {k: np.concatenate([t[k] for t in each]) for k in each[0]}


def _read_either(path: str | Path) -> dict:
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError:
        size = -1
    if size == ctypes.sizeof(_CellDynamic):
        return read_cell_tables([path])
    return read_tables(path)


def why_refused(path: str | Path) -> str | None:
    """Why a tables file (of the surface's learning FMU, or of one learning cell FMU: told by its size) is refused,
    or None."""
    return refusal(_read_either, path)
