"""``airjet_ctrl.tiles``: cells, indices, edges and the paper's two codings, worked out by hand."""

from __future__ import annotations

import math

import pytest

from airjet_ctrl.errors import InputError
from airjet_ctrl.tiles import TileCoding, conveying_tiling, stabilization_tiling

# axis a: [0, 10) in 5 cells of 2; axis b: [-1, 1) in 4 cells of 0.5; strides (4, 1)
T2 = TileCoding(("a", "b"), (0.0, -1.0), (10.0, 1.0), (5, 4))


def test_cells_by_hand():
    assert T2.n_states == 20 and isinstance(T2.n_states, int)
    assert T2.cells([0.0, -1.0]) == (0, 0)
    assert T2.cells([1.99, -0.51]) == (0, 0)   # floor(0.995), floor(0.98)
    assert T2.cells([2.0, -0.5]) == (1, 1)     # a cell's low edge belongs to it
    assert T2.cells([6.0, 0.0]) == (3, 2)
    assert T2.cells([9.99, 0.99]) == (4, 3)


def test_cells_clip_beyond_the_range():
    assert T2.cells([10.0, 1.0]) == (4, 3)    # the high edge: floor(5) = 5 -> the last cell
    assert T2.cells([50.0, 7.0]) == (4, 3)
    assert T2.cells([-0.01, -1.01]) == (0, 0)
    assert T2.cells([-50.0, -7.0]) == (0, 0)
    assert T2.cells([math.inf, -math.inf]) == (4, 0)
    assert T2.cells([-math.inf, math.inf]) == (0, 3)


def test_cells_with_a_low_edge_away_from_zero():
    t = TileCoding(("x",), (2.0,), (4.0,), (4,))  # cells of 0.5 from 2
    assert [t.cells([v])[0] for v in (2.0, 2.49, 2.5, 3.0, 3.99)] == [0, 0, 1, 2, 3]


def test_index_is_c_order():
    assert T2.index([0.0, -1.0]) == 0
    assert T2.index([2.0, -0.5]) == 1 * 4 + 1
    assert T2.index([6.0, 0.0]) == 3 * 4 + 2
    assert T2.index([9.99, 0.99]) == 19
    t3 = TileCoding(("p", "q", "r"), (0.0, 0.0, 0.0), (2.0, 3.0, 4.0), (2, 3, 4))  # unit cells, strides (12, 4, 1)
    assert t3.index([1.5, 2.5, 3.5]) == 1 * 12 + 2 * 4 + 3 == t3.n_states - 1
    assert t3.index([0.5, 1.5, 0.5]) == 4 and t3.index([1.0, 0.0, 2.0]) == 14
    assert TileCoding(("one",), (0.0,), (1.0,), (1,)).index([0.7]) == 0  # a single cell


def test_bad_tilings_are_refused():
    with pytest.raises(ValueError, match="^tiling: names, low, high and sizes must have the same non-zero length$"):
        TileCoding(("a", "b"), (0.0,), (1.0,), (2,))
    with pytest.raises(ValueError, match="^tiling: names, low, high and sizes must have the same non-zero length$"):
        TileCoding(("a",), (0.0,), (1.0,), (2, 2))
    with pytest.raises(ValueError, match="^tiling: names, low, high and sizes must have the same non-zero length$"):
        TileCoding(("a",), (0.0, 0.0), (1.0,), (2,))
    with pytest.raises(ValueError, match="^tiling: names, low, high and sizes must have the same non-zero length$"):
        TileCoding((), (), (), ())
    with pytest.raises(ValueError, match="^tiling: every axis needs high > low and at least one cell$"):
        TileCoding(("a",), (1.0,), (1.0,), (4,))
    with pytest.raises(ValueError, match="^tiling: every axis needs high > low and at least one cell$"):
        TileCoding(("a", "b"), (0.0, 1.0), (1.0, 0.0), (4, 4))
    with pytest.raises(ValueError, match="^tiling: every axis needs high > low and at least one cell$"):
        TileCoding(("a", "b"), (0.0, 0.0), (1.0, 1.0), (4, 0))


def test_equality_hash_and_dict_round_trip():
    same = TileCoding(("a", "b"), (0.0, -1.0), (10.0, 1.0), (5, 4))
    assert same == T2 and hash(same) == hash(T2) and len({same, T2}) == 1
    assert T2 != TileCoding(("a", "b"), (0.0, -1.0), (10.0, 1.0), (5, 5))
    assert T2 != TileCoding(("a", "c"), (0.0, -1.0), (10.0, 1.0), (5, 4))
    assert T2 != T2.to_dict()
    assert T2.to_dict() == {"names": ["a", "b"], "low": [0.0, -1.0], "high": [10.0, 1.0], "sizes": [5, 4]}
    back = TileCoding.from_dict({"names": ["x"], "low": [0], "high": [2], "sizes": [4.0]})
    assert (back.names, back.low, back.high, back.sizes) == (("x",), (0.0,), (2.0,), (4,))
    assert type(back.low[0]) is float and type(back.high[0]) is float and type(back.sizes[0]) is int
    # a record's field of another type is refused, not read as something else: a string, 41.5 cells, an overflow
    for bad in ({"high": ["2"]}, {"sizes": [41.5]}, {"low": [10**400]}, {"sizes": [2**62, 2**62]}, {"names": [1]}):
        with pytest.raises(InputError, match="tiling"):
            TileCoding.from_dict({"names": ["x", "y"], "low": [0, 0], "high": [2, 2], "sizes": [4, 4], **bad})
    assert TileCoding.from_dict(T2.to_dict()) == T2


def test_stabilization_tiling_the_papers_41_by_41():
    t = stabilization_tiling()
    assert (t.names, t.low, t.high, t.sizes) == (("y_mm", "dy_mm"), (0.0, -0.6), (19.0, 0.6), (41, 41))
    t = stabilization_tiling((1.0, 5.0), 0.3)
    assert (t.low, t.high) == ((1.0, -0.3), (5.0, 0.3))


def test_conveying_tiling_the_papers_13_13_9_9():
    t = conveying_tiling()
    assert t.names == ("x_mm", "y_mm", "dx_mm", "dy_mm") and t.sizes == (13, 13, 9, 9)
    assert (t.low, t.high) == ((0.0, 0.0, -0.6, -0.6), (15.0, 15.0, 0.6, 0.6))
    t = conveying_tiling((1.0, 2.0, 3.0, 4.0), 0.5)  # area (x_min, x_max, y_min, y_max)
    assert (t.low, t.high) == ((1.0, 3.0, -0.5, -0.5), (2.0, 4.0, 0.5, 0.5))
