"""Write the two layout files of the project from the rules that define them.

The JSON files beside this script are the single source of truth for nozzle,
jet-axis and detector positions; this script only records how they were made
(``python make_layouts.py`` rewrites them, and ``tests/fmu/test_layouts.py`` checks
that the committed files still follow the rules).

Conventions (all lengths in mm, origin at the south-west corner, x east, y north):

* a nozzle is ``{"x", "y", "axis", "view"}``: centre, jet axis (``"x"`` or
  ``"y"``; valve +1 blows towards +axis, -1 towards -axis) and its local view:
  the numbers (1-based, as in the FMU's ``sensor[j]``) of its five detectors
  ordered along +axis, 0 where the surface ends and no detector exists;
* a detector is ``{"x", "y"}``: a point that reads true when the object's
  footprint covers it.  Each cell of the array carries one detector at its
  centre, beside its nozzle's opening (corner cells of the surface too).
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
VIEW_HALF_WIDTH = 2  # five detectors: the nozzle's own cell and two on each side


def _grid_layout(name, description, n_cols, n_rows, pitch, axis_of, has_nozzle, along):
    """Nozzles and detectors on a regular grid of square cells.

    ``along`` maps an axis name to the (dc, dr) cell step along that axis.
    """
    area = {"x_min": 0.0, "x_max": n_cols * pitch, "y_min": 0.0, "y_max": n_rows * pitch}
    centre = {(c, r): (round(pitch * (c + 0.5), 6), round(pitch * (r + 0.5), 6))
              for r in range(n_rows) for c in range(n_cols)}
    cells = sorted(centre, key=lambda cr: (cr[1], cr[0]))  # row by row from the south
    detector_number = {cr: k + 1 for k, cr in enumerate(cells)}
    detectors = [{"x": centre[cr][0], "y": centre[cr][1]} for cr in cells]
    nozzles = []
    for cr in cells:
        if not has_nozzle(*cr):
            continue
        axis = axis_of(*cr)
        dc, dr = along[axis]
        view = []
        for k in range(-VIEW_HALF_WIDTH, VIEW_HALF_WIDTH + 1):
            cell = (cr[0] + k * dc, cr[1] + k * dr)
            view.append(detector_number.get(cell, 0))
        nozzles.append({"x": centre[cr][0], "y": centre[cr][1], "axis": axis, "view": view})
    return {
        "name": name,
        "description": description,
        "length_unit": "mm",
        "area": area,
        "pitch": pitch,
        "nozzles": nozzles,
        "detectors": detectors,
    }


def surface():
    """The full 15 x 15 mm surface: 10 x 10 cells at 1.5 mm, corners empty, 96 nozzles."""
    corners = {(0, 0), (9, 0), (0, 9), (9, 9)}
    return _grid_layout(
        "surface",
        "Full surface of the distributed-air-jet micromanipulator: 10 x 10 cells at 1.5 mm "
        "pitch, the four corner cells without nozzle, 96 nozzles whose jet axes alternate "
        "like a checkerboard (x where c + r is even, y where it is odd). The paper's "
        "figure 3 is not available; this layout is the AirJet project's reading of it.",
        n_cols=10, n_rows=10, pitch=1.5,
        axis_of=lambda c, r: "x" if (c + r) % 2 == 0 else "y",
        has_nozzle=lambda c, r: (c, r) not in corners,
        along={"x": (1, 0), "y": (0, 1)},
    )


def strip():
    """The restricted area of the stabilization task: 19 columns along y x 2 rows, 1 mm pitch."""
    return _grid_layout(
        "strip",
        "Restricted area of the part-stabilization task (paper, figure 4): 19 columns along "
        "the regulated axis y (centres 0.5 .. 18.5 mm) x 2 rows (x = 0.5 and 1.5 mm) at 1 mm "
        "pitch. Even columns (10) blow along y and regulate the position; the 9 odd columns "
        "blow across (x) and stay closed in the task.",
        n_cols=2, n_rows=19, pitch=1.0,
        axis_of=lambda c, r: "y" if r % 2 == 0 else "x",
        has_nozzle=lambda c, r: True,
        along={"x": (1, 0), "y": (0, 1)},
    )


def _dumps(layout) -> str:
    """JSON with one nozzle or detector per line, so that diffs stay readable."""
    head = {k: v for k, v in layout.items() if k not in ("nozzles", "detectors")}
    text = json.dumps(head, indent=1)[:-2]
    for key in ("nozzles", "detectors"):
        rows = ",\n  ".join(json.dumps(item) for item in layout[key])
        text += f',\n "{key}": [\n  {rows}\n ]'
    return text + "\n}\n"


def main() -> None:
    for layout in (surface(), strip()):
        path = HERE / f"{layout['name']}.json"
        path.write_text(_dumps(layout))
        print(f"wrote {path} ({len(layout['nozzles'])} nozzles, {len(layout['detectors'])} detectors)")


if __name__ == "__main__":
    main()
