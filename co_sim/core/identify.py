"""Identification of the plant's thrust map: the force of one open nozzle by the object's offset.

The dynamic vector field (:class:`airjet_ctrl.DynamicVectorField`) needs to know what
each nozzle can push with.  This module measures it on the FMU itself: the object, all
degrees of freedom locked and at rest, is placed on a grid of offsets from one nozzle
(the layout's nozzle nearest the centre), only that nozzle is opened (+1, then -1) and
the FMU's ``F_Tx``, ``F_Ty`` outputs are read.  Failures are off; every other parameter is
the one in force on the plant the controller will drive (``parameters``), so a user's
``v_jet`` or ``nozzle_opening`` is identified, not the FMU's default.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from airjet_ctrl.controller import VALVE_DTYPE
from airjet_ctrl.dynamic_vf import ThrustMap
from airjet_ctrl.layout import AXIS_X

from .plant import Plant

__all__ = ["identify_thrust_map"]


def identify_thrust_map(fmu: str = "surface", parameters: dict | None = None, *, along_mm: float = 6.0,
                        lateral_mm: float = 1.6, step_mm: float = 0.1) -> ThrustMap:
    """Measure the thrust map on an FMU (cached per FMU, parameters and grid).

    Parameters
    ----------
    fmu : str
        ``"surface"``, ``"strip"`` or an FMU path.
    parameters : dict, optional
        FMU parameters (SI) of the plant to be controlled; the initial state, the locks
        and the failures are set by the identification itself.
    along_mm, lateral_mm : float
        Half-extents of the grid of offsets along and across the jet axis, mm.
    step_mm : float
        Grid step, mm.
    """
    own = {"x0", "y0", "theta0", "vx0", "vy0", "omega0", "lock_x", "lock_y", "lock_theta", "failure_probability",
           "seed"}
    kept = tuple(sorted((k, v) for k, v in (parameters or {}).items() if k not in own))
    return _identify(str(fmu), kept, along_mm, lateral_mm, step_mm)


@lru_cache(maxsize=8)
def _identify(fmu: str, parameters: tuple, along_mm: float, lateral_mm: float, step_mm: float) -> ThrustMap:
    along = np.round(np.arange(-along_mm, along_mm + step_mm / 2, step_mm), 9)
    lateral = np.round(np.arange(-lateral_mm, lateral_mm + step_mm / 2, step_mm), 9)
    locked = {**dict(parameters), "lock_x": True, "lock_y": True, "lock_theta": True, "failure_probability": 0.0}
    force = np.zeros((2, len(along), len(lateral), 2))
    with Plant(fmu, locked) as plant:
        lay = plant.layout
        centre = np.array([(lay.area[0] + lay.area[1]) / 2, (lay.area[2] + lay.area[3]) / 2])
        i = int(np.argmin(np.linalg.norm(lay.nozzle_xy - centre, axis=1)))
        e = np.array([1.0, 0.0]) if lay.nozzle_axis[i] == AXIS_X else np.array([0.0, 1.0])
        t = np.array([-e[1], e[0]])
        valves = np.zeros(lay.n_nozzles, dtype=VALVE_DTYPE)
        for a, s in enumerate(along):
            for b, q in enumerate(lateral):
                g = (lay.nozzle_xy[i] + s * e + q * t) * 1e-3
                plant.reset(x0=g[0], y0=g[1])
                for k, cmd in enumerate((1, -1)):  # the ThrustMap's order: valve +1, then -1
                    valves[i] = cmd
                    plant.set_valves(valves)
                    f = plant.thrust()[:2]
                    force[k, a, b] = (f @ e, f @ t)
    return ThrustMap(along, lateral, force)
