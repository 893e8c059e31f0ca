"""Tile coding of the broadcast observation into one discrete state per period.

The paper discretizes the state s_k = (y_k, y_{k-1}) of the stabilization task with a
"41 x 41 spatial tile-coding" and the state (x_k, y_k, x_{k-1}, y_{k-1}) of the conveying
task with a "13 x 13 x 9 x 9" one, and gives Q tables of size 41 x 41 x 3: one grid
(a single tiling), one cell per state.

Reading taken here: the same information, (position, previous position), is coded as
(position, displacement since the previous period).  The displacement carries the speed
(a displacement of 0.2 mm per 0.01 s period is 20 mm/s); with two position axes of the
same 41 cells, a part moving less than a cell per period (0.46 mm, 46 mm/s) would get the
same or neighbouring cells for y_k and y_{k-1} and its speed would be lost.  Values
beyond an axis's range fall in its first or last cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError

__all__ = ["TileCoding", "stabilization_tiling", "conveying_tiling", "MAX_STATES"]

#: the most states a tiling may have: the learners' C indexes a state with 32 bits
MAX_STATES = 2**31 - 1


@dataclass(frozen=True)
class TileCoding:
    """A single regular grid over a few observation features.

    Attributes
    ----------
    names : tuple of str
        What each axis codes (documentation and saved policies).
    low, high : tuple of float
        Range of each axis; cells split it evenly.
    sizes : tuple of int
        Cells per axis.
    """

    names: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    sizes: tuple[int, ...]

    _scale: tuple = field(init=False, repr=False, compare=False)
    _stride: tuple = field(init=False, repr=False, compare=False)
    _arrays: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = len(self.sizes)
        if not (len(self.names) == len(self.low) == len(self.high) == n) or n == 0:
            raise InputError("tiling: names, low, high and sizes must have the same non-zero length")
        if any(h <= lo for lo, h in zip(self.low, self.high)) or any(s < 1 for s in self.sizes):
            raise InputError("tiling: every axis needs high > low and at least one cell")
        if not all(math.isfinite(v) for v in (*self.low, *self.high)):
            raise InputError(f"tiling: low {self.low} and high {self.high}: expected finite numbers")
        if math.prod(self.sizes) > MAX_STATES:  # exact (Python ints): a product past int64 does not wrap around
            raise InputError(f"tiling: sizes {self.sizes} make {math.prod(self.sizes)} states; at most {MAX_STATES}")
        # plain floats: the per-period index is a few scalar operations, no numpy call
        object.__setattr__(self, "_scale", tuple(s / (h - lo) for lo, h, s in zip(self.low, self.high, self.sizes)))
        stride = [1] * n
        for k in range(n - 2, -1, -1):
            stride[k] = stride[k + 1] * self.sizes[k + 1]
        object.__setattr__(self, "_stride", tuple(stride))
        # low, scale, last cell and stride of every axis as arrays, made once for cells_batch
        object.__setattr__(self, "_arrays", (np.array(self.low, dtype=float), np.array(self._scale),
                                             np.array(self.sizes, dtype=float) - 1, np.array(stride, dtype=np.int64)))

    @property
    def n_states(self) -> int:
        """Number of discrete states ``|S|``."""
        return math.prod(self.sizes)

    def cells(self, features) -> tuple[int, ...]:
        """Cell of each axis for one feature vector."""
        return tuple(int(c) for c in self.cells_batch(np.asarray(features, dtype=float)[None])[0])

    def cells_batch(self, features: np.ndarray) -> np.ndarray:
        """Cells of each row of ``features`` (shape (R, n_axes)), int64 of the same shape.

        A value below an axis's range falls in its first cell, above in its last (NaN too).
        """
        low, scale, last, _ = self._arrays
        with np.errstate(over="ignore"):  # a huge feature becomes inf: the last cell, as intended
            c = np.floor((np.asarray(features, dtype=float) - low) * scale)
        nan = np.isnan(c)
        if nan.any():
            c[nan] = np.broadcast_to(last, c.shape)[nan]
        return np.clip(c, 0, last).astype(np.int64)

    def index(self, features) -> int:
        """Flat state index in [0, n_states) (C order: the last axis varies fastest)."""
        return int(self.index_batch(np.asarray(features, dtype=float)[None])[0])

    def index_batch(self, features: np.ndarray) -> np.ndarray:
        """Flat state index of each row of ``features`` (shape (R, n_axes)), int64 of shape (R,)."""
        return self.cells_batch(features) @ self._arrays[3]

    def __eq__(self, other) -> bool:
        return isinstance(other, TileCoding) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash((self.names, self.low, self.high, self.sizes))

    def to_dict(self) -> dict:
        return {"names": list(self.names), "low": list(self.low), "high": list(self.high), "sizes": list(self.sizes)}

    @classmethod
    def from_dict(cls, d: dict) -> TileCoding:
        """A tiling from its record (:meth:`to_dict`), every field checked: names strings, low and high finite
        numbers, sizes whole numbers (no 41.5 read as 41); InputError naming the field otherwise."""
        def numbers(key, whole):
            values = d[key]
            ok = isinstance(values, list) and all(
                isinstance(v, (int, float)) and not isinstance(v, bool)
                and (not whole or isinstance(v, int) or v.is_integer()) for v in values)
            if not ok:
                raise InputError(f"tiling: {key} = {str(values)[:60]}: expected a list of "
                                 + ("whole numbers" if whole else "numbers"))
            try:
                return tuple(int(v) if whole else float(v) for v in values)
            except OverflowError:
                raise InputError(f"tiling: {key}: a number too large for a float") from None

        names = d["names"]
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise InputError(f"tiling: names = {str(names)[:60]}: expected a list of strings")
        return cls(tuple(names), numbers("low", False), numbers("high", False), numbers("sizes", True))


def stabilization_tiling(y_range=(0.0, 19.0), max_step: float = 0.6) -> TileCoding:
    """The paper's 41 x 41 coding of (y_k, y_{k-1}): y_k over the strip, y_k - y_{k-1} over +/- ``max_step`` mm.

    Examples
    --------
    >>> t = stabilization_tiling()
    >>> t.n_states
    1681
    >>> t.cells([9.5, 0.0]), t.cells([0.0, -0.6]), t.cells([25.0, 1.0])
    ((20, 20), (0, 0), (40, 40))
    """
    return TileCoding(("y_mm", "dy_mm"), (y_range[0], -max_step), (y_range[1], max_step), (41, 41))


def conveying_tiling(area=(0.0, 15.0, 0.0, 15.0), max_step: float = 0.6) -> TileCoding:
    """The paper's 13 x 13 x 9 x 9 coding of (x_k, y_k, x_{k-1}, y_{k-1}).

    Axes: x_k and y_k over the surface (13 cells each), x_k - x_{k-1} and y_k - y_{k-1}
    over +/- ``max_step`` mm (9 cells each: 13.3 mm/s per cell).
    """
    x0, x1, y0, y1 = area
    return TileCoding(("x_mm", "y_mm", "dx_mm", "dy_mm"), (x0, y0, -max_step, -max_step),
                      (x1, y1, max_step, max_step), (13, 13, 9, 9))
