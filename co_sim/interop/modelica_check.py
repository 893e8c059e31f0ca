"""Cross-check of the Modelica package against the FMU: the same scenarios in both.

Each scenario is an example of ``modelica/AirJet/Examples``.  The example is compiled and
simulated by rumoca; its plant parameters and valve commands are read back from the
compiled model and its result, and the same run is made in the FMU through
:class:`co_sim.Plant` (failures off, same relative tolerance).  The difference of the two
trajectories, sampled every period of the FMU (its DefaultExperiment stepSize, which rumoca's
output interval follows), is what the check reports.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from co_sim.core.errors import AirJetError, InputError
from co_sim.core.plant import Plant

__all__ = ["MODELICA_ROOT", "DEFAULT_RTOL", "DEFAULT_ATOL", "SCENARIOS", "Scenario", "ScenarioResult", "check",
           "run_scenario"]

def _modelica_root() -> Path:
    """The folder holding ``AirJet/``: the checkout's ``modelica/`` from a checkout, else the package's copy."""
    from co_sim.core.fmu_files import CHECKOUT, is_checkout, package_data

    if is_checkout() and (CHECKOUT / "modelica" / "AirJet").is_dir():
        return CHECKOUT / "modelica"
    return package_data("modelica")


#: where the Modelica package ``AirJet`` is read from (see :func:`_modelica_root`)
MODELICA_ROOT = _modelica_root()


#: the tolerances of both runs at which the scenario limits were measured
DEFAULT_RTOL, DEFAULT_ATOL = 1e-9, 1e-12


@dataclass(frozen=True)
class Scenario:
    """One example of ``AirJet.Examples``: the FMU it is compared with and the differences accepted.

    The limits hold for the default tolerances of :func:`run_scenario` (rtol 1e-9, atol 1e-12)
    and are about ten times the difference measured, so that a change in either
    implementation that moves the trajectory by more than the integrators' noise fails.
    """

    fmu: str
    max_position_difference: float  # m
    max_angle_difference: float  # rad


#: example name -> scenario.  Measured on the development machine (2 cores, rumoca 0.10.2) with
#: ``airjet modelica-check`` and ``pytest tests/fmu/test_modelica.py`` (rtol 1e-9), largest |difference|
#: of x or y and of theta over the run (range over the runs; rumoca's result varies slightly):
#: SingleJet 3.79e-12 m, 5.3e-18 .. 1.32e-17 rad; CounterJetBounce 1.22e-12 m, 4.3e-19 .. 5.54e-19 rad;
#: StripVectorField 6.89e-08 .. 7.44e-08 m, 0 rad (theta is locked in both).
SCENARIOS = {
    "SingleJet": Scenario("surface", max_position_difference=4e-11, max_angle_difference=1.5e-16),
    "CounterJetBounce": Scenario("surface", max_position_difference=1.5e-11, max_angle_difference=6e-18),
    "StripVectorField": Scenario("strip", max_position_difference=8e-7, max_angle_difference=0.0),
}
#: plant parameters of the Modelica model that the FMU has under the same name
_SHARED = ("m", "J", "Cx", "rho", "eta", "K", "l", "R", "N", "v_jet", "c_jet", "v_counter", "c_counter",
           "reach", "nozzle_opening", "x0", "y0", "theta0", "vx0", "vy0", "omega0",
           "lock_x", "lock_y", "lock_theta")


class ModelicaError(AirJetError, RuntimeError):
    """The Modelica compiler is missing, or failed on the package."""


@dataclass
class ScenarioResult:
    """One scenario run in both implementations.

    Attributes
    ----------
    name : str
        The example's name.
    time : ndarray
        Sample instants, s.
    modelica, fmu : ndarray, shape (n, 3)
        x (m), y (m) and theta (rad) at those instants.
    parameters : dict
        The plant parameters both runs used (SI).
    seconds_modelica, seconds_fmu : float
        Wall time of each run (compilation included for Modelica).
    """

    name: str
    time: np.ndarray
    modelica: np.ndarray
    fmu: np.ndarray
    parameters: dict
    seconds_modelica: float
    seconds_fmu: float

    @property
    def max_position_difference(self) -> float:
        """Largest |difference| of x or y over the run, m."""
        return float(np.abs(self.modelica[:, :2] - self.fmu[:, :2]).max())

    @property
    def max_angle_difference(self) -> float:
        """Largest |difference| of theta over the run, rad."""
        return float(np.abs(self.modelica[:, 2] - self.fmu[:, 2]).max())

    @property
    def within_limits(self) -> bool:
        """Are both differences within the scenario's limits (:data:`SCENARIOS`)?"""
        limits = SCENARIOS[self.name]
        return (self.max_position_difference <= limits.max_position_difference
                and self.max_angle_difference <= limits.max_angle_difference)

    @property
    def travel(self) -> float:
        """How far the object moved (largest excursion of x or y from the start), m."""
        return float(np.abs(self.fmu[:, :2] - self.fmu[0, :2]).max())


def _stop_time(example: str) -> float:
    text = (MODELICA_ROOT / "AirJet" / "Examples" / f"{example}.mo").read_text()
    match = re.search(r"experiment\s*\(\s*StopTime\s*=\s*([0-9.eE+-]+)", text)
    if not match:
        raise ModelicaError(f"AirJet.Examples.{example} has no experiment(StopTime=...) annotation")
    return float(match[1])


def run_scenario(example: str, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, session=None) -> ScenarioResult:
    """Run one example in rumoca and the same scenario in the FMU."""
    rumoca = _rumoca()
    if example not in SCENARIOS:
        raise InputError(f"unknown scenario {example!r}; known: {', '.join(SCENARIOS)}")
    stop = _stop_time(example)
    with Plant(SCENARIOS[example].fmu) as probe:  # the FMU's sample period: the instants both runs are compared at
        period = probe.period
    root = str(MODELICA_ROOT.resolve())
    session = session or rumoca.Session(roots=[root])
    t0 = time.perf_counter()
    try:
        model = session.load(f"{root}/AirJet/Examples/{example}.mo", model=f"AirJet.Examples.{example}")
        result = model.simulate(stop, dt=period, config=rumoca.SimConfig(solver="rk-like", rtol=rtol, atol=atol))
    except rumoca.RumocaError as exc:
        raise ModelicaError(f"rumoca failed on AirJet.Examples.{example}: {exc}") from exc
    seconds_modelica = time.perf_counter() - t0
    data = result.to_dict()["data"]
    t = np.asarray(result.time, dtype=float)
    mo = np.c_[data["plant.x"], data["plant.y"], data["plant.theta"]]

    params = {}
    for name in _SHARED:
        info = model.parameters[f"plant.{name}"]
        params[name] = bool(info.value) if name.startswith("lock_") else info.value
    n_valves = int(model.parameters["plant.M"].value)
    valves = np.array([data[f"plant.valve[{i + 1}]"][0] for i in range(n_valves)]).astype(np.int32)

    t0 = time.perf_counter()
    # the FMU's own numerics (switch-located) at the tolerance an importer's rtol gives it (rtol x 1 mm)
    with Plant(SCENARIOS[example].fmu, {**params, "failure_probability": 0.0, "gain_dispersion": 0.0,
                                    "position_tolerance": rtol * 1e-3}) as plant:
        plant.reset()
        rows = [plant.outputs[:3].copy()]
        for _ in range(len(t) - 1):
            plant.step(valves)
            rows.append(plant.outputs[:3].copy())
    seconds_fmu = time.perf_counter() - t0
    return ScenarioResult(example, t, mo, np.array(rows), params, seconds_modelica, seconds_fmu)


def _rumoca():
    """The rumoca module, or a one-line error: it comes with the ``modelica`` extra."""
    try:
        import rumoca
    except ImportError as exc:  # pragma: no cover - installed with airjet[modelica] and airjet[test]
        raise ModelicaError("the Modelica compiler rumoca is not installed: pip install 'airjet[modelica]'") from exc
    return rumoca


def check(rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> list[ScenarioResult]:
    """Run every scenario; the results in the order of :data:`SCENARIOS`."""
    rumoca = _rumoca()
    session = rumoca.Session(roots=[str(MODELICA_ROOT.resolve())])
    return [run_scenario(name, rtol, atol, session) for name in SCENARIOS]


def format_table(results: list[ScenarioResult]) -> str:
    """The table of differences, as Markdown."""
    lines = ["| scenario | duration (s) | travel (mm) | max position difference (m) | max theta difference (rad) "
             "| limits (m, rad) | within | rumoca (s) | FMU (s) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lim = SCENARIOS[r.name]
        lines.append(f"| {r.name} | {r.time[-1]:g} | {r.travel * 1e3:.3f} | {r.max_position_difference:.2e} "
                     f"| {r.max_angle_difference:.2e} | {lim.max_position_difference:.2g}, "
                     f"{lim.max_angle_difference:.2g} | {'yes' if r.within_limits else 'NO'} "
                     f"| {r.seconds_modelica:.1f} | {r.seconds_fmu:.2f} |")
    return "\n".join(lines)
