"""The co-simulation loop: plant and controller stepped every sample period.

One sample period T (the FMU's default step, 0.01 s): the plant's outputs (read in one call by :class:`Plant`) become
the controller's observation, the controller acts, one call sets all valves and one
``fmi2DoStep`` advances the plant; then the task's reward and termination, and the
controller's learning hook.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from airjet_ctrl.controller import COMMAND_DELAYS as ALL_COMMAND_DELAYS
from airjet_ctrl.controller import Controller

from .plant import Plant
from .tasks import Perturbation, Task

__all__ = ["Episode", "Simulation", "TO_OBSERVATION", "check_delay", "COMMAND_DELAYS", "SINGLE_RUN_DELAYS"]

#: the command timings the single-run master runs: every one a loop may (airjet_ctrl.controller.COMMAND_DELAYS)
SINGLE_RUN_DELAYS = ALL_COMMAND_DELAYS
#: the batched master's and the readings': 0 and 1 (the reward one period late, 2, is the learning cells' SSP,
#: which only the single-run master runs)
COMMAND_DELAYS = ALL_COMMAND_DELAYS[:2]


def check_delay(command_delay, allowed: tuple = COMMAND_DELAYS) -> int:
    """``command_delay`` as an int of ``allowed`` (default :data:`COMMAND_DELAYS`), or an InputError naming it (and,
    for a narrower set, what runs the others)."""
    from .errors import InputError

    if isinstance(command_delay, bool) or not isinstance(command_delay, (int, np.integer)) or \
            int(command_delay) not in allowed:
        beyond = [d for d in ALL_COMMAND_DELAYS if d not in allowed]
        more = (f"; {' and '.join(map(str, beyond))} only in the single-run master (co_sim.core.master.Simulation)"
                if beyond else "")
        raise InputError(f"command_delay = {command_delay!r}: expected {' or '.join(map(str, allowed))} "
                         f"(periods){more}")
    return int(command_delay)

#: plant outputs (SI) -> observation units (mm, rad, mm/s, rad/s)
TO_OBSERVATION = np.array([1e3, 1e3, 1.0, 1e3, 1e3, 1.0])


@dataclass
class Episode:
    """The record of one run.

    Attributes
    ----------
    t : ndarray, shape (n + 1,)
        Instants, s.
    state : ndarray, shape (n + 1, 6)
        Observation at each instant: x, y (mm), theta (rad), vx, vy (mm/s), omega (rad/s).
    valves : ndarray, shape (n, M)
        Commands applied over each period.
    reward : ndarray, shape (n,)
        Reward of each transition.
    terminated, truncated : bool
        Ended by the task (the centre left the area) or by the time limit.
    success : bool or None
        Task success (None for a task without one).
    crossing_x : float or None
        Where the centre crossed the north border, mm (conveying tasks).
    start : dict
        FMU start parameters (SI).
    sensors : ndarray of bool, shape (n + 1, D), or None
        The detectors' readings at each instant (``sensor[j]``), when the run recorded them
        (:meth:`Simulation.run` with ``record_sensors``).
    """

    t: np.ndarray
    state: np.ndarray
    valves: np.ndarray
    reward: np.ndarray
    terminated: bool
    truncated: bool
    success: bool | None
    crossing_x: float | None
    start: dict = field(default_factory=dict)
    sensors: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def total_reward(self) -> float:
        return float(self.reward.sum())


class _Record(NamedTuple):
    """The arrays :meth:`Simulation.run` fills, one row per instant or period (sized for the time limit)."""

    states: np.ndarray  #: (n_max + 1, 6), observation units (mm, rad, mm/s, rad/s)
    valves: np.ndarray  #: (n_max, M) int8, the command over each period
    rewards: np.ndarray  #: (n_max,), the reward of each transition
    sensors: np.ndarray | None  #: (n_max + 1, D) bool detectors, or None when not recorded


class _Outcome(NamedTuple):
    """How the periods of an episode ended."""

    steps: int  #: periods run
    terminated: bool  #: ended by the task
    truncated: bool  #: ended by the time limit
    success: bool | None  #: the task's success at termination (None otherwise)
    crossing: float | None  #: where the centre crossed the north border, mm (conveying, at termination)


class Simulation:
    """A task's plant, ready to run episodes with any controller.

    Parameters
    ----------
    task : Task
        The task (it names the FMU and the parameters it fixes).
    parameters : dict, optional
        More FMU parameters (SI), e.g. ``{"failure_probability": 0.0}``.
    fmu : str, optional
        Another FMU file for the task's layout.
    command_delay : {0, 1, 2}
        When the command computed from the sample at t_k acts (the reading's ``command_delay``
        choice): over period k (0, AirJet's loop), or over period k + 1 (1: the timing of a
        Jacobi FMI master and of a real cell; the sample at t_0 is not taken, so the valves
        stay closed over periods 0 and 1, as :class:`co_sim.interop.export.SampledController`),
        or over period k + 2 (2: a cell that waits one period for the broadcast reward, as the
        learning cells' SSP with a reward FMU runs; valves closed over periods 0 to 2).
        Under 1 and 2 a learning controller learns what it sees: the transition from its sample
        at t_k, with the command it computed there, to the sample at t_(k+1).

    Notes
    -----
    A new start (initial state, failure seed) re-initializes the instance with
    ``fmi2Reset`` (the FMU's start values are fixed parameters); a start already seen
    restores the FMU state saved right after its initialization instead.  The instance is
    never re-created.
    """

    def __init__(self, task: Task, parameters: dict | None = None, *, fmu: str | None = None,
                 cache_size: int = 32, plant: Plant | None = None, command_delay: int = 0) -> None:
        self.command_delay = check_delay(command_delay, SINGLE_RUN_DELAYS)
        self.task = task
        #: ``plant``: an existing plant of the task's FMU and parameters (co_sim.core.batch lends its instance)
        self.plant = Plant(fmu or task.fmu, {**task.fixed, **(parameters or {})}) if plant is None else plant
        self.layout = self.plant.layout
        #: the sample period T, s (the FMU's default experiment step)
        self.period = self.plant.period
        self._snapshots: OrderedDict = OrderedDict()
        self._cache_size = cache_size

    def close(self) -> None:
        self.plant.close()

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start_episode(self, start: dict) -> None:
        """Put the plant at t = 0 in the start state (SI parameters)."""
        key = tuple(sorted(start.items()))
        snap = self._snapshots.get(key)
        if snap is not None:
            self._snapshots.move_to_end(key)
            self.plant.restore_state(snap)
            return
        self.plant.reset(**start)
        self._snapshots[key] = self.plant.save_state()
        if len(self._snapshots) > self._cache_size:
            _, old = self._snapshots.popitem(last=False)
            self.plant.free_state(old)

    def perturbations(self, times, **kick) -> list[Perturbation]:
        """The task's pushes at ``times`` (s), sized for this plant's mass and period in force."""
        return self.task.perturbations(times, mass=self.plant.parameter("m"), period=self.period, **kick)

    def observation(self) -> np.ndarray:
        """The current broadcast observation (mm, rad, mm/s, rad/s)."""
        return self.plant.outputs[:6] * TO_OBSERVATION

    def run(self, controller: Controller, *, rng: np.random.Generator, start: dict | None = None,
            duration: float | None = None, perturbations: list[Perturbation] = (), learn: bool = False,
            seed_failures: bool = True, record_sensors: bool = False) -> Episode:
        """Run one episode.

        Parameters
        ----------
        controller : Controller
            Acts every period; its :meth:`~Controller.learn` is called when ``learn``.
        rng : airjet_ctrl.randomness.CounterStream or numpy.random.Generator
            The episode's randomness: the task's start draw, the failure seed, the controller.
            With ``CounterStream(episode_key(...))`` (what every command uses) each draw is a
            pure function of the episode's key, and the run equals the same run in a batch
            (:class:`co_sim.core.batch.BatchSimulation`) bit for bit.
        start : dict, optional
            Start values in mm and mm/s (``{"y0": 5}``, ``{"vx0": -30}``); missing ones are
            drawn by the task.
        duration : float, optional
            Time limit, s (default: the task's ``max_duration``).
        perturbations : list of Perturbation
            Pushes applied during the episode.
        seed_failures : bool
            Draw the FMU's failure ``seed`` from ``rng`` (default), so that episodes see
            different failure patterns; otherwise keep the plant's parameter.
        record_sensors : bool
            Keep the detectors' readings of every instant in :attr:`Episode.sensors` (for the
            animations; off by default, so that training reads no more than it uses).
        """
        fmu_start = self._begin(controller, rng, start, seed_failures)
        n_max = int(round((self.task.max_duration if duration is None else duration) / self.period))
        record = self._record(n_max, controller.n_nozzles, record_sensors)
        outcome = self._periods(controller, record, n_max, perturbations, learn)
        return self._episode(record, outcome, fmu_start)

    def _begin(self, controller: Controller, rng, start: dict | None, seed_failures: bool) -> dict:
        """Draw the episode's start (then its failure seed) from ``rng``, put the plant there, reset the controller.

        Returns the FMU start parameters (SI).
        """
        fmu_start = self.task.start(self.layout, rng, **(start or {}))
        if seed_failures:
            fmu_start["seed"] = int(rng.integers(0, 2**31 - 1))
        self.start_episode(fmu_start)
        controller.reset(rng)
        return fmu_start

    def _record(self, n_max: int, n_nozzles: int, record_sensors: bool) -> _Record:
        """The episode's arrays for at most ``n_max`` periods, with the first instant (t = 0) filled in."""
        states = np.empty((n_max + 1, 6))
        sensors = np.zeros((n_max + 1, self.layout.n_detectors), dtype=bool) if record_sensors else None
        if record_sensors:
            sensors[0] = self.plant.sensors
        np.multiply(self.plant.outputs[:6], TO_OBSERVATION, out=states[0])
        return _Record(states, np.empty((n_max, n_nozzles), dtype=np.int8), np.empty(n_max), sensors)

    def _periods(self, controller: Controller, record: _Record, n_max: int, perturbations, learn: bool) -> _Outcome:
        """The loop: one sample period after the other until the task ends the episode or ``n_max`` periods.

        Fills ``record`` row by row; leaves the plant without a push.
        """
        task, plant, layout, period = self.task, self.plant, self.layout, self.period
        states, valves, rewards, sensors = record
        record_sensors = sensors is not None
        uses_detectors = controller.observation == "detectors"
        s = states[0]  # rows of the record are never overwritten: safe to hand out
        disturbed = False
        terminated = truncated = False
        success = crossing = None
        k = 0
        delayed = self.command_delay >= 1
        closed = np.zeros(controller.n_nozzles, dtype=np.int8)
        # delay d: the commands of the last d samples, oldest first (closed valves before the first sample)
        pending = deque([closed] * self.command_delay)
        acted = True
        while k < n_max:
            t = k * period
            push = next((p for p in perturbations if p.active(t)), None) if perturbations else None
            if push is not None or disturbed:
                plant.set_disturbance(*(push.force if push else (0.0, 0.0)))
                disturbed = push is not None
            if not delayed:
                a = controller.act(plant.sensors if uses_detectors else s)
            else:  # the command of the sample at t_(k-d); the sample at t_0 is not taken
                acted = k >= 1
                a = pending.popleft()
                pending.append(np.array(controller.act(plant.sensors if uses_detectors else s), dtype=np.int8)
                               if acted else closed)
            valves[k] = a
            plant.step(a)  # the plant counts periods: t = k T exactly
            s_prev = states[k]
            k += 1
            np.multiply(plant.outputs[:6], TO_OBSERVATION, out=states[k])
            s = states[k]
            if record_sensors:
                sensors[k] = plant.sensors
            r = task.reward(s, s_prev, layout)
            rewards[k - 1] = r
            terminated = task.terminated(s, layout)
            truncated = not terminated and k == n_max
            if learn and acted:
                controller.learn(r, plant.sensors if uses_detectors else s, terminated, truncated)
            if terminated:
                success = task.success(s, s_prev, layout)
                if hasattr(task, "crossing_point"):
                    crossing = task.crossing_point(s, s_prev, layout)
                break
        if disturbed:
            plant.set_disturbance(0.0, 0.0)
        return _Outcome(k, terminated, truncated, success, crossing)

    def _episode(self, record: _Record, outcome: _Outcome, fmu_start: dict) -> Episode:
        """The :class:`Episode` of the ``outcome.steps`` periods run (copies of the record's rows)."""
        k, terminated, truncated, success, crossing = outcome
        if truncated and hasattr(self.task, "crossing_point"):
            success = False  # the time limit counts as a failure
        states, valves, rewards, sensors = record
        t = np.arange(k + 1) * self.period
        return Episode(t, states[: k + 1].copy(), valves[:k].copy(), rewards[:k].copy(), terminated,
                       truncated, success, crossing, fmu_start,
                       None if sensors is None else sensors[: k + 1].copy())
