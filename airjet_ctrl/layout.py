"""Nozzle layouts: positions, jet axes, detectors and per-nozzle local views.

A layout is read from the FMU's ``resources/layout.json`` (the single source
of these facts); this module only parses and checks it.  Lengths are in mm,
as the paper writes them; origin at the south-west corner, x east, y north.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import LayoutError
from .readers import read_text, refusal

__all__ = ["Layout", "AXIS_X", "AXIS_Y"]

AXIS_X = 0
AXIS_Y = 1
_AXES = {"x": AXIS_X, "y": AXIS_Y}


#: the largest coordinate of a layout, mm: a distributed micromanipulator is millimetres to centimetres across
#: (the paper's surface 15 mm, its strip 19 mm); the plant's lengths are bounded by 1 m as well (fmu_build/MODEL.md)
MAX_COORDINATE_MM = 1000.0
_BOUND_REASON = "a micromanipulator's surface is millimetres to centimetres across"


def _point(source: str, where: str, x, y) -> tuple[float, float]:
    """A nozzle's or a detector's (x, y), mm: numbers, finite, within +/- :data:`MAX_COORDINATE_MM`."""
    try:
        xy = (float(x), float(y))
    except (TypeError, ValueError, OverflowError) as exc:
        raise LayoutError(f"{source}: {where}: x and y must be numbers (mm)") from exc
    if not all(math.isfinite(c) for c in xy):
        raise LayoutError(f"{source}: {where}: x and y must be finite (mm), got {xy}")
    if not all(abs(c) <= MAX_COORDINATE_MM for c in xy):
        raise LayoutError(f"{source}: {where}: x and y must lie within +/- {MAX_COORDINATE_MM:g} mm, got {xy} "
                          f"({_BOUND_REASON})")
    return xy


@dataclass(frozen=True, eq=False)
class Layout:
    """A nozzle layout.

    Attributes
    ----------
    name : str
        Layout name (``"surface"``, ``"strip"``).
    area : tuple of float
        ``(x_min, x_max, y_min, y_max)`` of the active surface, mm.
    nozzle_xy : ndarray, shape (M, 2)
        Nozzle centres, mm.  Row i is the FMU's ``valve[i + 1]``.
    nozzle_axis : ndarray of int, shape (M,)
        Jet axis of each nozzle: ``AXIS_X`` (0) or ``AXIS_Y`` (1).  Valve +1
        blows towards +axis, -1 towards -axis.
    detector_xy : ndarray, shape (D, 2)
        Detector positions, mm.  Row j is the FMU's ``sensor[j + 1]``.
    view : ndarray of int, shape (M, 5)
        For each nozzle, the 0-based indices of its five detectors ordered
        along +axis; -1 where no detector exists (it reads as not covered).
    """

    name: str
    area: tuple[float, float, float, float]
    nozzle_xy: np.ndarray
    nozzle_axis: np.ndarray
    detector_xy: np.ndarray
    view: np.ndarray

    @property
    def n_nozzles(self) -> int:
        """Number of nozzles M."""
        return len(self.nozzle_xy)

    @property
    def n_detectors(self) -> int:
        """Number of detectors D."""
        return len(self.detector_xy)

    @classmethod
    def from_dict(cls, data: dict, source: str = "layout") -> Layout:
        """Parse a layout from its JSON structure, checking every field."""
        def need(obj, key, where):
            if not isinstance(obj, dict) or key not in obj:
                raise LayoutError(f"{source}: missing field '{key}' in {where}")
            return obj[key]

        area = need(data, "area", "the layout")
        raw = [need(area, k, "'area'") for k in ("x_min", "x_max", "y_min", "y_max")]
        try:
            box = tuple(float(b) for b in raw)
        except (TypeError, ValueError, OverflowError) as exc:
            raise LayoutError(f"{source}: 'area' must hold numbers x_min, x_max, y_min, y_max") from exc
        if not (all(math.isfinite(b) for b in box) and box[0] < box[1] and box[2] < box[3]):
            raise LayoutError(f"{source}: 'area' {box}: expected finite x_min < x_max and y_min < y_max (mm)")
        if not all(abs(b) <= MAX_COORDINATE_MM for b in box):
            raise LayoutError(f"{source}: 'area' {box}: expected coordinates within +/- {MAX_COORDINATE_MM:g} mm "
                              f"({_BOUND_REASON})")
        nozzles = need(data, "nozzles", "the layout")
        detectors = need(data, "detectors", "the layout")
        if not isinstance(nozzles, list) or not nozzles:
            raise LayoutError(f"{source}: 'nozzles' must be a non-empty list")
        if not isinstance(detectors, list):
            raise LayoutError(f"{source}: 'detectors' must be a list")
        xy, axis, view = [], [], []
        for i, nz in enumerate(nozzles):
            where = f"nozzle {i + 1}"
            xy.append(_point(source, where, need(nz, "x", where), need(nz, "y", where)))
            a = need(nz, "axis", where)
            if not isinstance(a, str) or a not in _AXES:
                raise LayoutError(f"{source}: {where}: axis must be 'x' or 'y', got {a!r}")
            axis.append(_AXES[a])
            v = need(nz, "view", where)
            if (not isinstance(v, list) or len(v) != 5
                    or not all(isinstance(k, int) and 0 <= k <= len(detectors) for k in v)):
                raise LayoutError(f"{source}: {where}: view must be 5 detector numbers in "
                                  f"0..{len(detectors)} (0: no detector)")
            view.append([k - 1 for k in v])
        det = []
        for j, d in enumerate(detectors):
            where = f"detector {j + 1}"
            det.append(_point(source, where, need(d, "x", where), need(d, "y", where)))
        name = data.get("name", "")
        if not isinstance(name, str):
            raise LayoutError(f"{source}: 'name' must be a string, got {type(name).__name__}")
        return cls(
            name=name,
            area=box,
            nozzle_xy=np.array(xy, dtype=float),
            nozzle_axis=np.array(axis, dtype=np.int8),
            detector_xy=np.array(det, dtype=float).reshape(-1, 2),
            view=np.array(view, dtype=np.int64),
        )

    @classmethod
    def why_refused(cls, path: str | Path) -> str | None:
        """Why :meth:`from_json` refuses the layout file ``path`` (its error's message), or None if it accepts it."""
        return refusal(cls.from_json, path)

    @classmethod
    def from_json(cls, path: str | Path) -> Layout:
        """Read a layout file (``layouts/*.json`` or an FMU's ``resources/layout.json``)."""
        path = Path(path)
        text = read_text(path, LayoutError, "a layout file (JSON)")
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise LayoutError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from exc
        except (ValueError, RecursionError) as exc:  # an integer of 5000 digits; nesting deeper than Python's stack
            raise LayoutError(f"{path}: not a layout JSON AirJet reads ({exc.__class__.__name__}: "
                              f"{str(exc)[:100]})") from None
        return cls.from_dict(data, source=str(path))
