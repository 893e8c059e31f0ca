"""The picture of one instant of a run: the surface or the strip, its nozzles and detectors, the part.

One drawing serves ``airjet animate`` (:mod:`co_sim.studies.animate`, a frame per recorded instant) and the
environments' ``render`` (:mod:`co_sim.interop.envs`, the frame of the current period), so a frame of an
environment is a frame of the animation of the same run.  matplotlib is imported when a drawing is made (its Agg
canvas: no window), never with this module.
"""

from __future__ import annotations

import numpy as np

from airjet_ctrl import AXIS_X

__all__ = ["COLOURS", "RunDrawing"]

#: the colours of the drawing (RGB 0-255): what the tests look for in the frames
COLOURS = {"part": (31, 95, 191), "jet": (214, 39, 40), "closed": (150, 150, 150), "lit": (255, 200, 0),
           "target": (44, 160, 44)}


class RunDrawing:
    """The figure of a run, redrawn for each instant (the static parts drawn once).

    Parameters
    ----------
    run : co_sim.studies.animate.RecordedRun, or anything with its attributes
        What is drawn: ``task``, ``controller``, ``label``, ``t`` (s), ``state`` (x, y in mm, theta in rad
        first), ``valves`` (the command applied over each period), ``sensors`` (or None: no detectors
        drawn), ``layout``, ``sides`` and ``radius_mm`` (the part's polygon).  :meth:`frame` reads them
        at instant k, so a live view may update them in place.
    height_px : int
        Height of a frame, pixels (the width follows the area's aspect).
    """

    def __init__(self, run, height_px: int = 560) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import PolyCollection
        from matplotlib.figure import Figure
        from matplotlib.patches import Polygon, Rectangle

        self.run = run
        lay = run.layout
        x0, x1, y0, y1 = lay.area
        pad = 1.0
        w_mm, h_mm = x1 - x0 + 2 * pad, y1 - y0 + 2 * pad
        dpi = 100
        axes_h = height_px - 110  # room for the title and the axis labels
        width_px = int(max(300, axes_h * w_mm / h_mm + 110))
        width_px += width_px % 2  # even sizes: what H.264 (yuv420p) takes
        height_px += height_px % 2
        self.size = (width_px, height_px)
        fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((70 / width_px, 50 / height_px, 1 - 90 / width_px, axes_h / height_px))
        ax.set(xlim=(x0 - pad, x1 + pad), ylim=(y0 - pad, y1 + pad), xlabel="x (mm)", ylabel="y (mm)")
        ax.set_aspect("equal", adjustable="box")
        c = {k: tuple(v / 255 for v in rgb) for k, rgb in COLOURS.items()}
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="0.3", lw=1))
        task = run.task
        if task.figure == 11:  # the held band
            ax.axhspan(task.y_g - task.band, task.y_g + task.band, color=c["target"], alpha=0.35, lw=0)
            ax.axhline(task.y_g, color=c["target"], ls="--", lw=1)
        else:
            xt = task.x_target(lay)
            ax.plot([xt - task.window, xt + task.window], [y1, y1], color=c["target"], lw=5, solid_capstyle="butt")
        xy = lay.nozzle_xy
        d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
        pitch = float(np.median(np.where(d > 1e-9, d, np.inf).min(axis=1))) if len(xy) > 1 else 1.0
        self._closed = ax.scatter(xy[:, 0], xy[:, 1], s=26, marker="s", color=c["closed"], lw=0, zorder=2)
        # each nozzle's triangle for +1 (index 1) and -1 (index 0), along its jet axis
        e = np.where(lay.nozzle_axis[:, None] == AXIS_X, [[1.0, 0.0]], [[0.0, 1.0]])
        n = e[:, ::-1]
        L, half = 0.55 * pitch, 0.22 * pitch
        self._triangles = np.empty((2, len(xy), 3, 2))
        for idx, sign in ((0, -1.0), (1, 1.0)):
            tip = xy + sign * e * 0.6 * L
            base = xy - sign * e * 0.4 * L
            self._triangles[idx] = np.stack([tip, base + n * half, base - n * half], axis=1)
        self._jets = PolyCollection([], facecolors=[c["jet"]], edgecolors="none", zorder=3, animated=True)
        ax.add_collection(self._jets)
        self._part = Polygon(np.zeros((run.sides, 2)), closed=True, facecolor=c["part"], edgecolor="k", lw=0.8,
                             zorder=4, animated=True)
        ax.add_patch(self._part)
        self._centre, = ax.plot([], [], "w+", ms=6, mew=1.2, zorder=5, animated=True)
        self._detectors = None
        if run.sensors is not None and lay.n_detectors:
            dxy = lay.detector_xy
            self._detectors = ax.scatter(dxy[:, 0], dxy[:, 1], s=6, facecolors="white", edgecolors="0.3", lw=0.4,
                                         zorder=6, animated=True)
            self._lit = np.array([*c["lit"], 1.0])
            self._unlit = np.array([1.0, 1.0, 1.0, 1.0])
        shown = run.label if run.label.startswith(run.controller) else f"{run.controller}" + (
            f", {run.label}" if run.label else "")
        title = f"{task.name}: {shown}"
        ax.set_title(title, fontsize=9, wrap=True)
        self._clock = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", ha="left", fontsize=9,
                              zorder=7, animated=True, bbox=dict(facecolor="white", alpha=0.8, lw=0))
        self._ax = ax
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(fig.bbox)
        self._angles = 2 * np.pi * np.arange(run.sides) / run.sides

    def to_pixel(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        """Where a point of the surface lands in a frame: (column, row) from the top-left corner, pixels."""
        col, row_up = self._ax.transData.transform((x_mm, y_mm))
        return float(col), float(self.size[1] - row_up)

    def frame(self, k: int, *, commands: np.ndarray | None = None, lit: np.ndarray | None = None) -> np.ndarray:
        """The frame of instant ``k``: an RGB array of shape (height, width, 3).

        ``commands``, ``lit``: draw these valve commands and covered detectors instead of the recorded
        ones (the GIF's palette frame).
        """
        run = self.run
        if commands is None:
            n = len(run.valves)
            commands = run.valves[min(k, n - 1)] if n else np.zeros(run.layout.n_nozzles, np.int8)
        self.canvas.restore_region(self._background)
        open_ = np.flatnonzero(commands)
        self._jets.set_verts(self._triangles[(commands[open_] > 0).astype(int), open_])
        x, y, theta = run.state[k, :3]
        a = theta + self._angles
        self._part.set_xy(np.c_[x + run.radius_mm * np.cos(a), y + run.radius_mm * np.sin(a)])
        self._centre.set_data([x], [y])
        self._clock.set_text(f"t = {run.t[k]:.2f} s")
        artists = [self._jets, self._part, self._centre, self._clock]
        if self._detectors is not None:
            lit = run.sensors[k] if lit is None else lit
            self._detectors.set_facecolors(np.where(lit[:, None], self._lit, self._unlit))
            self._detectors.set_sizes(np.where(lit, 30.0, 6.0))
            artists.insert(3, self._detectors)
        for artist in artists:
            self._ax.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self.canvas.figure.clear()
