"""AirJet control toolbox: controllers for distributed-air-jet micromanipulators.

Depends on numpy (and python-control for design) only; never on fmpy or
``co_sim``, so the same controllers can drive real hardware.
"""

from .errors import AirJetError, LayoutError
from .layout import AXIS_X, AXIS_Y, Layout

__all__ = ["AirJetError", "LayoutError", "Layout", "AXIS_X", "AXIS_Y"]
__version__ = "0.1.0"
