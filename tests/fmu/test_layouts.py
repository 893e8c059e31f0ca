"""The layout files follow the rules that define them, and bad layout data is refused clearly."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT

from airjet_ctrl import AXIS_X, AXIS_Y, Layout, LayoutError

LAYOUTS = ROOT / "fmu_build" / "layouts"


@pytest.fixture(scope="module")
def surface() -> Layout:
    return Layout.from_json(LAYOUTS / "surface.json")


@pytest.fixture(scope="module")
def strip() -> Layout:
    return Layout.from_json(LAYOUTS / "strip.json")


def test_surface_grid_checkerboard_and_empty_corners(surface):
    assert surface.n_nozzles == 96 and surface.area == (0.0, 15.0, 0.0, 15.0)
    c = np.round((surface.nozzle_xy[:, 0] - 0.75) / 1.5).astype(int)
    r = np.round((surface.nozzle_xy[:, 1] - 0.75) / 1.5).astype(int)
    assert np.allclose(surface.nozzle_xy, np.c_[0.75 + 1.5 * c, 0.75 + 1.5 * r])
    cells = set(zip(c, r))
    assert len(cells) == 96 and not cells & {(0, 0), (9, 0), (0, 9), (9, 9)}
    assert np.array_equal(surface.nozzle_axis, np.where((c + r) % 2 == 0, AXIS_X, AXIS_Y))
    assert np.sum(surface.nozzle_axis == AXIS_X) == 48


def test_strip_columns(strip):
    assert strip.n_nozzles == 38 and strip.area == (0.0, 2.0, 0.0, 19.0)
    col = np.round(strip.nozzle_xy[:, 1] - 0.5).astype(int)
    assert sorted(set(strip.nozzle_xy[:, 0])) == [0.5, 1.5]
    assert np.array_equal(strip.nozzle_axis, np.where(col % 2 == 0, AXIS_Y, AXIS_X))
    assert np.sum(strip.nozzle_axis == AXIS_Y) == 20  # 10 along-axis columns of 2


@pytest.mark.parametrize("name", ["surface", "strip"])
def test_each_view_is_five_detectors_along_the_jet_axis_within_reach(name):
    lay = Layout.from_json(LAYOUTS / f"{name}.json")
    assert lay.view.shape == (lay.n_nozzles, 5)
    for i in range(lay.n_nozzles):
        axis = lay.nozzle_axis[i]
        for k, j in enumerate(lay.view[i]):
            if j < 0:
                continue
            offset = lay.detector_xy[j] - lay.nozzle_xy[i]
            assert offset[1 - axis] == pytest.approx(0.0)  # on the jet axis
            along = offset[axis]
            assert abs(along) <= 5.0  # within the reach
            assert along == pytest.approx((k - 2) * (1.5 if name == "surface" else 1.0))
    if name == "surface":  # away from the borders every nozzle sees all five
        inner = np.all((lay.nozzle_xy > 3.0) & (lay.nozzle_xy < 12.0), axis=1)
        assert np.all(lay.view[inner] >= 0)


def test_surface_view_pinned(surface):
    """Nozzle at (6.75, 6.75) mm blows along x: it sees the cells (2..6, 4), detectors 43..47 (1-based)."""
    (i,) = np.flatnonzero(np.all(surface.nozzle_xy == (6.75, 6.75), axis=1))
    assert list(surface.view[i] + 1) == [43, 44, 45, 46, 47]


@pytest.mark.parametrize("mutate,message", [
    (lambda d: d.pop("nozzles"), "missing field 'nozzles'"),
    (lambda d: d["nozzles"][3].update(axis="z"), "nozzle 4: axis must be 'x' or 'y', got 'z'"),
    (lambda d: d["nozzles"][0].update(x="left"), "nozzle 1: x and y must be numbers"),
    (lambda d: d["nozzles"][5].update(view=[1, 2, 3]), "nozzle 6: view must be 5 detector numbers"),
    (lambda d: d["nozzles"][5].update(view=[1, 2, 3, 4, 999]), "nozzle 6: view must be 5 detector numbers"),
    (lambda d: d["area"].pop("x_max"), "missing field 'x_max' in 'area'"),
    (lambda d: d.update(nozzles=[]), "'nozzles' must be a non-empty list"),
])
def test_bad_layout_is_refused_with_the_field_named(tmp_path, mutate, message):
    data = json.loads((LAYOUTS / "surface.json").read_text())
    mutate(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(LayoutError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        Layout.from_json(path)


def test_unreadable_layout_file(tmp_path):
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(LayoutError, match="not valid JSON"):
        Layout.from_json(tmp_path / "x.json")
    with pytest.raises(LayoutError, match="no such file; expected a layout file"):
        Layout.from_json(tmp_path / "missing.json")


def test_committed_layouts_are_what_the_rules_make():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_layouts", LAYOUTS / "make_layouts.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for layout in (mod.surface(), mod.strip()):
        assert (LAYOUTS / f"{layout['name']}.json").read_text() == mod._dumps(layout)
