"""The FMU's variable table: the single source of its interface.

Every emitter (the FMI 2.0 and 3.0 model descriptions, the C tables, the documentation) is
written from these lists, so they cannot drift.  FMI 2.0 sees the scalars of
:func:`variables` (value reference = position); FMI 3.0 sees :func:`variables3`, the same
scalars with the valves and detectors folded into two arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "BASE_UNITS",
    "LOG_CATEGORIES",
    "UNITS",
    "VERSION",
    "Variable",
    "Variable3",
    "fmt",
    "model_identifier",
    "variables",
    "variables3",
]

VERSION = "0.1.0"
LOG_CATEGORIES = [
    ("logEvents", "Instantiation and initialization"),
    ("logStatusWarning", "Warnings"),
    ("logStatusError", "Errors: bad arguments, bad values, calls in the wrong state, integrator failures"),
    ("logIntegrator", "Accepted and rejected integrator steps of each fmi2DoStep"),
    ("logAll", "Everything"),
]
#: name -> (display unit, factor): value_display = factor * value (SI)
UNITS = {
    "m": ("mm", 1e3),
    "m/s": ("mm/s", 1e3),
    "m2": ("mm2", 1e6),
    "rad": ("deg", 180.0 / math.pi),
    "rad/s": ("deg/s", 180.0 / math.pi),
    "kg": ("g", 1e3),
    "kg.m2": ("g.mm2", 1e9),
    "kg/m3": (None, None),
    "Pa.s": (None, None),
    "N": ("uN", 1e6),
    "N.m": ("uN.mm", 1e9),
    "s": (None, None),
}
#: SI base-unit exponents of each unit (for <BaseUnit>)
BASE_UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m2": {"m": 2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "kg/m3": {"kg": 1, "m": -3},
    "Pa.s": {"kg": 1, "m": -1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "s": {"s": 1},
}

@dataclass(frozen=True)
class Variable:
    """One scalar variable of the FMU, as the XML and the C table both see it."""

    name: str
    type: str  # Real, Integer, Boolean
    causality: str  # parameter, input, output
    description: str
    field: str  # C member designator inside ModelData
    start: float | None = None
    unit: str | None = None
    min: float | None = None
    max: float | None = None
    positive: bool = False  # strictly > 0 (checked in C; XML has no strict bound)

    @property
    def variability(self) -> str:
        if self.causality == "parameter":
            return "fixed"
        if self.type == "Real":
            return "continuous"
        return "discrete"


#: the plant's sample period, s: the paper's control period (10 ms), the FMU's DefaultExperiment stepSize.  Typed
#: here only: the model descriptions, the FMU documentation and the C configuration header take it from here, and
#: everything that runs an FMU reads it from its model description (co_sim.core.fmu_files.checked_period)
SAMPLE_PERIOD = 0.01
#: the FMU's default experiment's stop time, s
DEFAULT_STOP_TIME = 1.0

#: the physical bounds of the part and the air (a reading: the paper gives none; fmu_build/MODEL.md, "Ranges"):
#: the micromanipulator's part is millimetres across and milligrams heavy; these bounds are three orders and more
#: above it, and refuse only values no air-jet surface can hold (K = 1e30 failed inside the first step, m = 1e30
#: froze the part silently)
MAX_MASS = 1.0  # kg
MAX_LENGTH = 1.0  # m: the part's size, a jet's reach and opening
SPEED_OF_SOUND = 343.0  # m/s, in air at 20 C: the model's jets are incompressible flows, below it

#: the largest start speed, m/s: the air cannot drive the part much faster than the main jet (5.5 m/s); a start
#: above twice that is no state of this model (a reading: fmu_build/MODEL.md, "Ranges")
MAX_START_SPEED = 10.0
#: the largest start spin, rad/s
MAX_START_SPIN = 1e4


# long: the FMU's variable table, one row per variable in value-reference order
def variables(layout: dict) -> list[Variable]:
    """The FMU's variables in value-reference order (vr = position in the list)."""
    area = layout["area"]
    x_mid = 0.5 * (area["x_min"] + area["x_max"]) * 1e-3
    y_mid = 0.5 * (area["y_min"] + area["y_max"]) * 1e-3
    P = "parameter"
    v = [
        Variable("m", "Real", P, "Object's mass m (appendix A: 6.6e-3 g; at most 1 kg: no air-jet surface lifts more)", "m", 6.6e-6, "kg",
                 positive=True, max=MAX_MASS),
        Variable("J", "Real", P, "Object's moment of inertia J about z (appendix A: 0.05 g.mm2; at most that of 1 kg at 1 m)", "J",
                 5e-11, "kg.m2", positive=True, max=MAX_MASS * MAX_LENGTH**2),
        Variable("Cx", "Real", P, "Drag coefficient C_x of eq. (1) (at most 10: a body's drag coefficient is of order 1)", "Cx", 1.11, None,
                 min=0.0, max=10.0),
        Variable("rho", "Real", P, "Air density rho of eq. (1) (at most water's, 1000 kg/m3)", "rho", 1.3, "kg/m3", min=0.0,
                 max=1000.0),
        Variable("eta", "Real", P, "Air viscosity eta of eq. (6) (at most 1 Pa.s, a thousand times water's)", "eta", 1.81e-5, "Pa.s",
                 min=0.0, max=1.0),
        Variable("K", "Real", P, "Geometric viscosity coefficient K of eq. (6), read as a length (appendix A: 2.75, unit not given; read as mm; at most 1 km: the readings span 2.75 mm to 2.75 m, and beyond 1 km the damping time m/(K eta) of the paper's part falls under 1 ms)", "K", 2.75e-3, "m", min=0.0, max=1000.0),
        Variable("l", "Real", P, "Object's thickness l (height of each face; at most 1 m)", "l", 0.25e-3, "m", positive=True,
                 max=MAX_LENGTH),
        Variable("R", "Real", P, "Object's circumradius (the cylinder of 2 mm diameter; at most 1 m)", "R", 1e-3, "m", positive=True,
                 max=MAX_LENGTH),
        Variable("N", "Integer", P, "Number of faces of the polygon that models the object", "N", 21, None, min=3, max=64),
        Variable("v_jet", "Real", P, "Eq. (3): speed of the main jet at the nozzle (5500 mm/s; at most 343 m/s: the jets are incompressible, below the speed of sound)", "v_jet", 5.5, "m/s", min=0.0, max=SPEED_OF_SOUND),
        Variable("c_jet", "Real", P, "Eq. (3): the main jet decays as exp(-d^2/c_jet) (3.38 mm2; at most 1 m2)", "c_jet", 3.38e-6, "m2",
                 positive=True, max=MAX_LENGTH**2),
        Variable("v_counter", "Real", P, "Eq. (3): speed of the counter-jet at the nozzle (1000 mm/s; at most 343 m/s, the speed of sound)", "v_counter", 1.0, "m/s", min=0.0, max=SPEED_OF_SOUND),
        Variable("c_counter", "Real", P, "Eq. (3): the counter-jet decays as exp(-d^2/c_counter) (0.08 mm2; at most 1 m2)", "c_counter", 0.08e-6,
                 "m2", positive=True, max=MAX_LENGTH**2),
        Variable("reach", "Real", P, "Faces farther than this from a nozzle along its jet get no thrust from it (at most 1 m)", "reach", 5e-3,
                 "m", min=0.0, max=MAX_LENGTH),
        Variable("nozzle_opening", "Real", P, "Lateral span of a nozzle's opening (the wet area's width; at most 1 m)", "nozzle_opening", 1e-3, "m",
                 positive=True, max=MAX_LENGTH),
        Variable("failure_probability", "Real", P, "Probability that an elementary force f_{i,n} is zeroed (actuator failure)", "failure_probability", 0.05, None, min=0.0, max=1.0),
        Variable("failure_period", "Real", P, "Failures are redrawn on a fixed time grid of this period", "failure_period", SAMPLE_PERIOD, "s", positive=True),
        Variable("seed", "Integer", P, "Seed of the failure draws and of the nozzle gains", "seed", 0, None),
        Variable("gain_dispersion", "Real", P, "Standard deviation of each nozzle's relative jet-speed gain (0: identical nozzles)", "gain_dispersion", 0.0, None, min=0.0, max=1.0),
        # the start speeds' bounds (fmu_build/MODEL.md, "Ranges"): a speed the air cannot give the part (about twice
        # the main jet's 5.5 m/s), a spin of 10^4 rad/s.  The positions stay unbounded: the strip's tasks lock x at
        # a centre line outside its layout's area, and a part may start off the surface (it then leaves at once)
        Variable("x0", "Real", P, "Initial x of the object's centre G", "x0", x_mid, "m"),
        Variable("y0", "Real", P, "Initial y of the object's centre G", "y0", y_mid, "m"),
        Variable("theta0", "Real", P, "Initial orientation of the object", "theta0", 0.0, "rad"),
        Variable("vx0", "Real", P, "Initial x-speed of the object (ignored when lock_x)", "vx0", 0.0, "m/s",
                 min=-MAX_START_SPEED, max=MAX_START_SPEED),
        Variable("vy0", "Real", P, "Initial y-speed of the object (ignored when lock_y)", "vy0", 0.0, "m/s",
                 min=-MAX_START_SPEED, max=MAX_START_SPEED),
        Variable("omega0", "Real", P, "Initial angular speed of the object (ignored when lock_theta)", "omega0", 0.0,
                 "rad/s", min=-MAX_START_SPIN, max=MAX_START_SPIN),
        Variable("lock_x", "Boolean", P, "Lock the x degree of freedom (x stays x0, vx = 0)", "lock_x", 0),
        Variable("lock_y", "Boolean", P, "Lock the y degree of freedom (y stays y0, vy = 0)", "lock_y", 0),
        Variable("lock_theta", "Boolean", P, "Lock the rotation (theta stays theta0, omega = 0)", "lock_theta", 0),
        Variable("numerics", "Integer", P, "How eq. (7) is integrated between communication points: 0 switch-located "
                 "(the FMU's own trajectory, within 1 um of the exact solution over 1 s: the thrust's switches "
                 "located, local error within position_tolerance), 1 paper-ode45 (MATLAB ode45's method and defaults "
                 "rtol 1e-3, atol 1e-6, switches stepped over). fmi2SetupExperiment's tolerance can only tighten "
                 "either, never loosen it (MODEL.md)", "numerics", 0, None, min=0, max=1),
        Variable("position_tolerance", "Real", P, "switch-located: bound on one integrator step's local error, in m of "
                 "position (a velocity error counts times 0.1 s); fmi2SetupExperiment's tolerance t tightens it to "
                 "t x 1 mm when that is smaller, never loosens it", "position_tolerance", 1e-10, "m",
                 min=1e-16, max=1e-3),
        Variable("rtol", "Real", P, "paper-ode45: relative tolerance (ode45's default 1e-3); fmi2SetupExperiment's "
                 "tolerance tightens it when smaller, never loosens it", "rtol", 1e-3, None, min=1e-14, max=0.5),
        Variable("atol", "Real", P, "paper-ode45: absolute tolerance on every state in SI units (ode45's default 1e-6)",
                 "atol", 1e-6, None, min=1e-16, max=1.0),
        Variable("max_steps", "Integer", P, "Most integrator steps one fmi2DoStep may take before it fails", "max_steps", 100000, None, min=1, max=100000000),
    ]
    for i, nz in enumerate(layout["nozzles"]):
        axis = nz["axis"]
        v.append(Variable(
            f"valve[{i + 1}]", "Integer", "input",
            f"Valve a of nozzle {i + 1} at (x, y) = ({nz['x']:g}, {nz['y']:g}) mm, jet axis {axis}: "
            f"+1 blows towards +{axis}, -1 towards -{axis}, 0 closed",
            f"valve[{i}]", 0, None, min=-1, max=1))
    v += [
        Variable("disturbance_fx", "Real", "input", "External disturbance force along x (perturbations)", "disturbance_fx", 0.0, "N"),
        Variable("disturbance_fy", "Real", "input", "External disturbance force along y (perturbations)", "disturbance_fy", 0.0, "N"),
        Variable("x", "Real", "output", "x of the object's centre G", "s[0]", unit="m"),
        Variable("y", "Real", "output", "y of the object's centre G", "s[1]", unit="m"),
        Variable("theta", "Real", "output", "Orientation of the object", "s[2]", unit="rad"),
        Variable("vx", "Real", "output", "x-speed of the object", "s[3]", unit="m/s"),
        Variable("vy", "Real", "output", "y-speed of the object", "s[4]", unit="m/s"),
        Variable("omega", "Real", "output", "Angular speed of the object", "s[5]", unit="rad/s"),
    ]
    for j, det in enumerate(layout["detectors"]):
        v.append(Variable(
            f"sensor[{j + 1}]", "Boolean", "output",
            f"Detector {j + 1} at (x, y) = ({det['x']:g}, {det['y']:g}) mm: true when the object covers it",
            f"sensor[{j}]"))
    v += [
        Variable("F_Tx", "Real", "output", "Thrust force F_T of eq. (4) along x, at the current state and valves (diagnostics)", "F_Tx", unit="N"),
        Variable("F_Ty", "Real", "output", "Thrust force F_T of eq. (4) along y, at the current state and valves (diagnostics)", "F_Ty", unit="N"),
        Variable("M_T", "Real", "output", "Thrust torque M_FT of eq. (5) about z, at the current state and valves (diagnostics)", "M_T", unit="N.m"),
    ]
    return v


def model_identifier(layout: dict) -> str:
    return "AirJet" + layout["name"].capitalize()


def fmt(value: float, type_: str) -> str:
    """A start, min or max value as the model description and the documentation write it."""
    if type_ == "Boolean":
        return "true" if value else "false"
    if type_ == "Integer":
        return str(int(value))
    return repr(float(value))


_TYPE3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


@dataclass(frozen=True)
class Variable3:
    """One FMI 3.0 variable: a scalar, or an array over consecutive FMI 2.0 scalars."""

    name: str
    type: str
    causality: str
    description: str
    first: int  # FMI 2.0 value reference of the (first) element; -1 for time
    count: int  # 0: scalar
    base: Variable | None


def variables3(layout: dict, scalar: bool = False) -> list[Variable3]:
    """FMI 3.0 variables in value-reference order: time, the scalars, ``valve`` (Int8[M]), ``sensor`` (Boolean[D]).

    ``scalar``: for importers that cannot pass arrays, one scalar per valve and per detector
    instead (``valve_1`` ... ``valve_M`` as Int8, ``sensor_1`` ... ``sensor_D`` as Boolean), over
    the same FMI 2.0 scalars.
    """
    v2 = variables(layout)
    out = [Variable3("time", "Float64", "independent", "Simulation time", -1, 0, None)]
    seen_arrays = set()
    for vr, v in enumerate(v2):
        if "[" in v.name and scalar:
            name, index = v.name[:-1].split("[")
            typ = "Int8" if name == "valve" else "Boolean"
            out.append(Variable3(f"{name}_{index}", typ, v.causality, v.description, vr, 0, v))
        elif "[" in v.name:
            name = v.name.split("[")[0]
            if name in seen_arrays:
                continue
            seen_arrays.add(name)
            n = sum(1 for w in v2 if w.name.startswith(name + "["))
            typ = "Int8" if name == "valve" else "Boolean"
            desc = ("Valve a of each nozzle (layout order; resources/layout.json gives positions and jet axes): "
                    "+1 blows towards +axis, -1 towards -axis, 0 closed") if name == "valve" else \
                   "Detector readings (layout order): true when the object covers the detector"
            out.append(Variable3(name, typ, v.causality, desc, vr, n, v))
        else:
            out.append(Variable3(v.name, _TYPE3[v.type], v.causality, v.description, vr, 0, v))
    return out
