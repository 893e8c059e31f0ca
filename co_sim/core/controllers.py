"""The built-in controllers of the ``airjet`` command, made for a task's plant."""

from __future__ import annotations

from airjet_ctrl import Controller, PartModel, StaticVectorField
from airjet_ctrl.errors import InputError

from .identify import identify_thrust_map
from .learner_path import on_path
from .master import Simulation

__all__ = ["CONTROLLERS", "make_controller"]

CONTROLLERS = {
    "pvf": "static programmable vector field (paper, figures 5 and 7)",
    "dvf": "closed-loop dynamic vector field (LQR + thrust allocation)",
    "learned": "a policy trained by `airjet train` or `airjet table1` (needs --policy FILE)",
}


def make_controller(kind: str, sim: Simulation, policy: str | None = None) -> Controller:
    """A built-in controller for the simulation's task and layout (``learned``: the greedy policy of a file)."""
    task, layout = sim.task, sim.layout
    if kind == "learned":
        from airjet_ctrl.policies import load_policy

        if policy is None:
            raise InputError("--controller learned needs --policy FILE (a policy file of airjet train or of "
                             "airjet table1's policies/)")
        return on_path(load_policy(policy, layout, task=task.name, learning=False,
                                     reward_bound=task.reward_bound))
    if kind in CONTROLLERS and kind not in task.classical:
        raise InputError(f"controller {kind!r} does not apply to the {task.name} task (its built-in controllers: "
                         f"{', '.join(task.classical) or 'none'}, and learned)")
    if kind == "pvf":
        return StaticVectorField(task.static_field(layout))
    if kind == "dvf":
        # designed on the plant as it will run: its parameters in force, read from the FMU
        plant = sim.plant
        thrust_map = identify_thrust_map(str(plant.path), plant.default_parameters)
        model = PartModel(plant.parameter("m"), plant.parameter("K") * plant.parameter("eta"), plant.period)
        return task.dynamic_field(layout, thrust_map, model)
    raise InputError(f"unknown controller {kind!r}: expected one of {', '.join(CONTROLLERS)}")
