"""The built-in controllers of the ``airjet`` command, made for a task's plant."""

from __future__ import annotations

from airjet_ctrl import (Controller, StaticVectorField, conveying_dvf, conveying_field, stabilization_dvf,
                         stabilization_field)

from .identify import identify_thrust_map
from .master import Simulation

__all__ = ["CONTROLLERS", "make_controller"]

CONTROLLERS = {
    "pvf": "static programmable vector field (paper, figures 5 and 7)",
    "dvf": "closed-loop dynamic vector field (LQR + thrust allocation)",
}


def make_controller(kind: str, sim: Simulation) -> Controller:
    """A built-in controller for the simulation's task and layout."""
    task, layout = sim.task, sim.layout
    stabilizing = task.name == "stabilization"
    if kind == "pvf":
        field = stabilization_field(layout, task.y_g) if stabilizing else conveying_field(layout)
        return StaticVectorField(field)
    if kind == "dvf":
        thrust_map = identify_thrust_map(str(sim.plant.path))
        if stabilizing:
            return stabilization_dvf(layout, thrust_map, task.y_g)
        return conveying_dvf(layout, thrust_map)
    raise ValueError(f"unknown controller {kind!r}: expected one of {', '.join(CONTROLLERS)}")
