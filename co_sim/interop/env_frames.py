"""The environments' frames: their render modes, and the drawing of ``airjet animate`` over a live view of the plant
(co_sim.interop.envs; :class:`co_sim.core.drawing.RunDrawing`)."""

from __future__ import annotations

import os
import sys
from types import SimpleNamespace

import numpy as np

from airjet_ctrl.errors import InputError
from co_sim.core.drawing import RunDrawing

from .env_checks import short

__all__ = ["RENDER_MODES", "RENDER_MODES_HERE", "Renderer", "checked_render_mode", "display_here", "instance_metadata"]

#: the render modes of every environment (Gymnasium's and PettingZoo's names)
RENDER_MODES = ("rgb_array", "human")


def display_here() -> bool:
    """Whether a window can open here (Linux: an X or Wayland display; other systems: assumed)."""
    return not sys.platform.startswith("linux") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


#: the render modes this machine has, as the environments' metadata lists them: "human" only where a window can
#: open (Gymnasium's checker makes an environment of every listed mode)
RENDER_MODES_HERE = RENDER_MODES if display_here() else ("rgb_array",)


def checked_render_mode(render_mode, who: str):
    """``render_mode`` if it is None or one of :data:`RENDER_MODES` (``"human"``: only where a window can open),
    else InputError naming it."""
    if render_mode is not None and not (isinstance(render_mode, str) and render_mode in RENDER_MODES):
        raise InputError(f"{who}: render_mode = {short(render_mode)}: expected None or one of "
                         f"{', '.join(map(repr, RENDER_MODES))}")
    if render_mode == "human" and not display_here():
        raise InputError(f"{who}: render_mode = 'human' needs a display, and none is here (DISPLAY and "
                         f"WAYLAND_DISPLAY are unset); use render_mode='rgb_array' (a frame per call, or "
                         f"gymnasium.wrappers.RecordVideo)")
    return render_mode


def instance_metadata(cls_metadata: dict, period: float) -> dict:
    """An instance's metadata: its class's, with ``render_fps`` the plant's periods per second."""
    return {**cls_metadata, "render_fps": round(1.0 / period)}


class Renderer:
    """The frames of one environment (or of each sub-environment): :class:`~co_sim.core.drawing.RunDrawing` over
    a live view of the plant, made at the first frame, so that ``render_mode=None`` costs nothing."""

    def __init__(self, render_mode: str | None, sim, title: str) -> None:
        self.render_mode, self._sim, self._title = render_mode, sim, title
        self._view = self._drawing = self._window = None

    def _made(self) -> RunDrawing:
        if self._drawing is None:
            plant, lay = self._sim.plant, self._sim.layout
            plant = getattr(plant, "plants", [plant])[0]  # a batch's instances share their parameters
            self._view = SimpleNamespace(task=self._sim.task, controller=self._title, label="", t=np.zeros(1),
                                         state=np.zeros((1, 6)), valves=np.zeros((1, lay.n_nozzles), np.int8),
                                         sensors=np.zeros((1, lay.n_detectors), bool) if lay.n_detectors else None,
                                         layout=lay, sides=int(plant.parameter("N")),
                                         radius_mm=float(plant.parameter("R")) * 1e3, period=self._sim.period)
            self._drawing = RunDrawing(self._view)
        return self._drawing

    def frame(self, state: np.ndarray, valves: np.ndarray, sensors, t: float) -> np.ndarray:
        """The (H, W, 3) uint8 frame of a state (mm, rad), the command applied over the period that ended, the
        detectors (a callable is read only when the drawing shows detectors) and the time, s."""
        drawing = self._made()
        view = self._view
        view.state[0], view.valves[0], view.t[0] = state, valves, t
        if view.sensors is not None:
            view.sensors[0] = sensors() if callable(sensors) else sensors
        return drawing.frame(0)

    def to_pixel(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        """Where a point of the surface lands in a frame: (column, row) from the top-left corner, pixels."""
        return self._made().to_pixel(x_mm, y_mm)

    def show(self, frame: np.ndarray) -> None:
        """The frame in a matplotlib window (``"human"``), at the plant's pace at most."""
        import matplotlib.pyplot as plt

        if self._window is None:
            fig, ax = plt.subplots(figsize=(frame.shape[1] / 100, frame.shape[0] / 100), dpi=100)
            ax.set_axis_off()
            fig.subplots_adjust(0, 0, 1, 1)
            self._window = (fig, ax.imshow(frame))
            plt.show(block=False)
        else:
            self._window[1].set_data(frame)
        self._window[0].canvas.draw_idle()
        plt.pause(self._sim.period)

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
        if self._drawing is not None:
            self._drawing.close()
            self._drawing = None
