"""AirJet control toolbox: controllers for distributed-air-jet micromanipulators.

Depends on numpy and python-control only; never on fmpy or ``co_sim``, so the same
controllers can drive real hardware.
"""

from .controller import (OBS_FIELDS, OBS_OMEGA, OBS_THETA, OBS_VX, OBS_VY, OBS_X, OBS_Y, VALVE_DTYPE,
                         Controller)
from .dynamic_vf import (AxisLaw, DynamicVectorField, ThrustMap, conveying_dvf, design_axis_gain,
                         stabilization_dvf)
from .errors import AirJetError, LayoutError
from .layout import AXIS_X, AXIS_Y, Layout
from .vector_fields import StaticVectorField, conveying_field, stabilization_field

__all__ = [
    "AirJetError", "LayoutError", "Layout", "AXIS_X", "AXIS_Y",
    "Controller", "OBS_FIELDS", "OBS_X", "OBS_Y", "OBS_THETA", "OBS_VX", "OBS_VY", "OBS_OMEGA", "VALVE_DTYPE",
    "StaticVectorField", "stabilization_field", "conveying_field",
    "ThrustMap", "AxisLaw", "design_axis_gain", "DynamicVectorField", "stabilization_dvf", "conveying_dvf",
]
__version__ = "0.1.0"
