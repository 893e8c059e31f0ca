"""AirJet control toolbox: controllers for distributed-air-jet micromanipulators.

Depends on numpy and python-control only; never on fmpy or ``co_sim``, so the same
controllers can drive real hardware.
"""

from .controller import (
                         CLOSED_ACTION,
                         N_ACTIONS,
                         OBS_FIELDS,
                         OBS_OMEGA,
                         OBS_THETA,
                         OBS_VX,
                         OBS_VY,
                         OBS_X,
                         OBS_Y,
                         VALVE_COMMANDS,
                         VALVE_DTYPE,
                         BatchController,
                         Controller,
                         actions_of_valves,
                         valves_of_actions,
)
from .dynamic_vf import (
                         AxisLaw,
                         DynamicVectorField,
                         PartModel,
                         ThrustMap,
                         conveying_dvf,
                         design_axis_gain,
                         stabilization_dvf,
)
from .errors import AirJetError, FileFormatError, InputError, LayoutError
from .layout import AXIS_X, AXIS_Y, Layout
from .randomness import CounterStream, episode_key
from .vector_fields import StaticVectorField, conveying_field, stabilization_field

__all__ = [
    "AirJetError", "InputError", "FileFormatError", "LayoutError", "Layout", "AXIS_X", "AXIS_Y",
    "Controller", "BatchController", "OBS_FIELDS", "OBS_X", "OBS_Y", "OBS_THETA", "OBS_VX", "OBS_VY", "OBS_OMEGA",
    "VALVE_DTYPE",
    "VALVE_COMMANDS", "N_ACTIONS", "CLOSED_ACTION", "valves_of_actions", "actions_of_valves",
    "StaticVectorField", "stabilization_field", "conveying_field", "CounterStream", "episode_key",
    "PartModel", "ThrustMap", "AxisLaw", "design_axis_gain", "DynamicVectorField", "stabilization_dvf", "conveying_dvf",
]
__version__ = "0.1.0"
