"""Cross-check of the Modelica package against the FMU: the same scenarios in both.

Each scenario is an example of ``modelica/AirJet/Examples``.  The example is compiled and
simulated by rumoca; its plant parameters and valve commands are read back from the
compiled model and its result, and the same run is made in the FMU through
:class:`co_sim.Plant` (failures off, same relative tolerance).  The difference of the two
trajectories, sampled every 0.01 s, is what the check reports.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import AirJetError
from .plant import Plant

__all__ = ["SCENARIOS", "ScenarioResult", "run_scenario", "check", "MODELICA_ROOT"]

MODELICA_ROOT = Path(__file__).resolve().parent.parent / "modelica"
#: example name -> FMU it is compared with
SCENARIOS = {"SingleJet": "surface", "CounterJetBounce": "surface", "StripVectorField": "strip"}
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
    def travel(self) -> float:
        """How far the object moved (largest excursion of x or y from the start), m."""
        return float(np.abs(self.fmu[:, :2] - self.fmu[0, :2]).max())


def _stop_time(example: str) -> float:
    text = (MODELICA_ROOT / "AirJet" / "Examples" / f"{example}.mo").read_text()
    match = re.search(r"experiment\s*\(\s*StopTime\s*=\s*([0-9.eE+-]+)", text)
    if not match:
        raise ModelicaError(f"AirJet.Examples.{example} has no experiment(StopTime=...) annotation")
    return float(match[1])


def run_scenario(example: str, rtol: float = 1e-9, atol: float = 1e-12, session=None) -> ScenarioResult:
    """Run one example in rumoca and the same scenario in the FMU."""
    try:
        import rumoca
    except ImportError as exc:  # pragma: no cover - rumoca is a dependency
        raise ModelicaError("the Modelica compiler rumoca is not installed (pip install rumoca)") from exc
    if example not in SCENARIOS:
        raise ValueError(f"unknown scenario {example!r}; known: {', '.join(SCENARIOS)}")
    stop = _stop_time(example)
    root = str(MODELICA_ROOT.resolve())
    session = session or rumoca.Session(roots=[root])
    t0 = time.perf_counter()
    try:
        model = session.load(f"{root}/AirJet/Examples/{example}.mo", model=f"AirJet.Examples.{example}")
        result = model.simulate(stop, dt=0.01, config=rumoca.SimConfig(solver="rk-like", rtol=rtol, atol=atol))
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
    with Plant(SCENARIOS[example], {**params, "failure_probability": 0.0, "gain_dispersion": 0.0,
                                    "rtol": rtol, "atol": atol}) as plant:
        plant.reset()
        rows = [plant.outputs[:3].copy()]
        for _ in range(len(t) - 1):
            plant.step(valves)
            rows.append(plant.outputs[:3].copy())
    seconds_fmu = time.perf_counter() - t0
    return ScenarioResult(example, t, mo, np.array(rows), params, seconds_modelica, seconds_fmu)


def check(rtol: float = 1e-9, atol: float = 1e-12) -> list[ScenarioResult]:
    """Run every scenario; the results in the order of :data:`SCENARIOS`."""
    import rumoca

    session = rumoca.Session(roots=[str(MODELICA_ROOT.resolve())])
    return [run_scenario(name, rtol, atol, session) for name in SCENARIOS]


def format_table(results: list[ScenarioResult]) -> str:
    """The table of differences, as Markdown."""
    lines = ["| scenario | duration (s) | travel (mm) | max position difference (m) | max theta difference (rad) "
             "| rumoca (s) | FMU (s) |", "|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.name} | {r.time[-1]:g} | {r.travel * 1e3:.3f} | {r.max_position_difference:.2e} "
                     f"| {r.max_angle_difference:.2e} | {r.seconds_modelica:.1f} | {r.seconds_fmu:.2f} |")
    return "\n".join(lines)
