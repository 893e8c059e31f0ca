"""Many runs in lockstep: R plant instances of one FMU and one batched controller, stepped together.

:class:`BatchPlant` holds R instances of one AirJet FMU (one extracted copy, one loaded
library) and advances every active instance one sample period in a single crossing from
Python into C (``airjet_master_batch`` of ``libairjet_step.so``): each instance's valves are
set, its ``fmi2DoStep`` done, its real outputs (and, when asked, its detectors) read into
preallocated (R, ...) arrays.

:class:`BatchSimulation` runs R *runs* of one task, each a list of episodes, on those
instances: run r lives in slot r (its plant instance, its tables in the controller); when
its episode ends it restarts at once with its next episode (from the saved start state,
as :class:`~co_sim.core.master.Simulation` does), so the batch stays full until every run has
done its episodes.  Episode e of a run draws its start, its failure seed and every
decision from its episode key alone (:mod:`airjet_ctrl.randomness`), so a run gives the
same tables and trajectories whatever batch, slot or process it ran in, and the same as
:meth:`Simulation.run <co_sim.core.master.Simulation.run>` one episode at a time (the tests
check it bit for bit).
"""

from __future__ import annotations

import ctypes
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from airjet_ctrl.controller import Controller
from airjet_ctrl.randomness import CounterStream

from .errors import FMIError, InputError
from .fmu_files import _extract, _release, find_fmu, fmu_home
from .lockstep import native_lockstep
from .master import TO_OBSERVATION, Episode
from .plant import PeriodCall, Plant, show_value
from .tasks import Perturbation, Task

__all__ = ["BatchPlant", "BatchSimulation", "ControllerGroup", "EpisodeSummary", "PerRunControllers"]

_BATCH_FN = None
_CALLS = ("fmi2SetInteger", "fmi2DoStep", "fmi2GetReal", "fmi2GetBoolean")


def _batch_function():
    """``airjet_master_batch`` of build/libairjet_step.so (None when the library lacks it)."""
    global _BATCH_FN
    if _BATCH_FN is None:
        try:
            lib = ctypes.CDLL(str(fmu_home()[0] / "libairjet_step.so"))
            fn = lib.airjet_master_batch
        except (OSError, AttributeError):
            _BATCH_FN = False
            return None
        vp, sz = ctypes.c_void_p, ctypes.c_size_t
        fn.argtypes = [vp, sz, vp, vp, vp, vp, sz, vp, vp]
        fn.restype = ctypes.c_int
        _BATCH_FN = fn
    return _BATCH_FN or None


class BatchPlant:
    """R instances of one AirJet FMU, stepped together one period at a time.

    Parameters
    ----------
    fmu : str or Path
        ``"surface"``, ``"strip"`` or an AirJet FMU's path.
    n : int
        Number of instances R.
    parameters : mapping, optional
        FMU parameters (SI) of every instance, as :class:`~co_sim.core.plant.Plant` takes them.
    tolerance : float, optional
        As :class:`~co_sim.core.plant.Plant`.

    Attributes
    ----------
    plants : list of Plant
        The instances (for per-instance operations: reset, states, parameters).
    outputs : ndarray, shape (R, 9)
        Real outputs of every instance after the last step (SI, :data:`co_sim.core.plant.REAL_OUTPUTS`).
    sensors : ndarray of bool, shape (R, D)
        Detectors after the last step that read them.
    """

    def __init__(self, fmu: str | Path, n: int, parameters: Mapping[str, float] | None = None, *,
                 tolerance: float | None = None) -> None:
        if not (isinstance(n, (int, np.integer)) and not isinstance(n, bool) and n >= 1):
            raise InputError(f"BatchPlant: n = {n!r}: expected a positive number of instances")
        path = find_fmu(str(fmu))
        self._dir = None
        self.plants: list[Plant] = []
        try:
            self._dir = _extract(path, kind="batch")
            for r in range(n):
                self.plants.append(Plant(path, parameters, tolerance=tolerance, instance_name=f"plant{r}",
                                         extracted=self._dir))
        except BaseException:
            self.close()
            raise
        first = self.plants[0]
        self.n = n
        self.layout = first.layout
        self.period = first.period
        m, d = self.layout.n_nozzles, self.layout.n_detectors
        self.outputs = np.zeros((n, len(first.outputs)))
        self.sensors = np.zeros((n, d), dtype=bool)
        self._sensor_raw = np.zeros((n, d), dtype=np.int32)
        self._cmd = np.zeros((n, m), dtype=np.int8)
        self.time = np.zeros(n)
        self._t_base = np.zeros(n)
        self._k = np.zeros(n, dtype=np.int64)
        self._t_next = np.zeros(n)
        self._h = np.zeros(n)
        self._fn = _batch_function()
        self._periods = []
        if self._fn is not None and all(p._fast is not None for p in self.plants):
            for r, p in enumerate(self.plants):
                base = p._fast[2][0]
                s = PeriodCall()
                ctypes.pointer(s)[0] = base  # a copy of the plant's own structure ...
                s.reals = self.outputs[r].ctypes.data  # ... writing into row r of the batch arrays
                s.cmd_int8 = self._cmd[r].ctypes.data
                self._periods.append(s)
        else:
            self._fn = None
        self._pointers: dict[bytes, tuple] = {}
        self._sensor_vr = first._sensor_vr
        self._get_boolean = ctypes.cast(first._get_booleans, ctypes.c_void_p).value
        self._failed = ctypes.c_size_t(0)
        for r in range(n):
            self._pull(r)

    # -- per-instance operations ---------------------------------------------------
    def _pull(self, r: int) -> None:
        """Copy instance r's clock and outputs into the batch arrays (after a per-instance operation)."""
        p = self.plants[r]
        self.time[r], self._t_base[r], self._k[r] = p.time, p._t_base, p._k
        self.outputs[r] = p.outputs

    def _push(self, r: int) -> None:
        """Give instance r the batch's clock (before a per-instance operation)."""
        p = self.plants[r]
        p.time, p._t_base, p._k = float(self.time[r]), float(self._t_base[r]), int(self._k[r])
        p.outputs[:] = self.outputs[r]

    def reset(self, r: int, **parameters) -> None:
        """Instance r's :meth:`Plant.reset <co_sim.core.plant.Plant.reset>`."""
        self.plants[r].reset(**parameters)
        self._pull(r)

    def save_state(self, r: int):
        self._push(r)
        return self.plants[r].save_state()

    def restore_state(self, r: int, snapshot) -> None:
        self.plants[r].restore_state(snapshot)
        self._pull(r)

    def free_state(self, r: int, snapshot) -> None:
        self.plants[r].free_state(snapshot)

    def set_disturbance(self, r: int, fx: float, fy: float) -> None:
        self.plants[r].set_disturbance(fx, fy)

    def read_sensors(self, r: int) -> np.ndarray:
        """Instance r's detectors now (one call), also stored in row r of :attr:`sensors`."""
        self.sensors[r] = self.plants[r].sensors
        return self.sensors[r]

    # -- the period ----------------------------------------------------------------
    def step(self, valves: np.ndarray, active: np.ndarray | None = None, *, sensors: bool = False) -> None:
        """Advance every instance (or the ``active`` ones, a bool mask of shape (R,)) one period.

        ``valves``: the commands, shape (R, M), integers in {-1, 0, 1} (int8 is copied as it
        is; any other dtype is checked first).  ``sensors``: also read the detectors.
        """
        if not isinstance(valves, np.ndarray) or valves.shape != self._cmd.shape:
            raise InputError(f"BatchPlant.step: valves of shape {np.shape(valves)}: expected an array of shape "
                             f"{self._cmd.shape} (instances x nozzles)")
        if valves.dtype == np.int8:
            self._cmd[...] = valves
        else:
            bad = ~np.isin(valves, (-1, 0, 1))
            if bad.any():
                r, i = (int(v) for v in np.argwhere(bad)[0])
                raise InputError(f"BatchPlant.step: valves[{r}, {i}] = {show_value(valves[r, i])}: expected "
                                 "integers in {-1, 0, 1}, one per nozzle and instance")
            self._cmd[...] = valves
        if active is None:
            idx = slice(None)
        else:
            idx = np.flatnonzero(active)
            if len(idx) == 0:
                return
        np.add(self._t_base, (self._k + 1) * self.period, out=self._t_next)
        np.subtract(self._t_next, self.time, out=self._h)
        if self._fn is not None:
            key = b"" if active is None else np.asarray(active, dtype=bool).tobytes()
            ptrs = self._pointers.get(key)
            if ptrs is None:
                rows = range(self.n) if active is None else idx
                arr = (ctypes.c_void_p * len(rows))(*(ctypes.addressof(self._periods[r]) for r in rows))
                ptrs = (arr, np.array(list(rows), dtype=np.int64), len(rows))
                if len(self._pointers) > 256:
                    self._pointers.clear()
                self._pointers[key] = ptrs
            arr, rows, n_rows = ptrs
            if active is None:
                t, h = self.time, self._h
            else:
                t, h = np.ascontiguousarray(self.time[rows]), np.ascontiguousarray(self._h[rows])
            status = self._fn(arr, n_rows, t.ctypes.data, h.ctypes.data,
                              self._get_boolean if sensors else None, self._sensor_vr.ctypes.data,
                              len(self._sensor_vr), self._sensor_raw.ctypes.data if sensors else None,
                              ctypes.byref(self._failed))
            if status > 1:
                r = int(rows[self._failed.value])
                self._fail(r, status, self._periods[r].failed)
            if sensors:
                rows_sel = slice(None) if active is None else rows
                if active is None:
                    np.not_equal(self._sensor_raw, 0, out=self.sensors)
                else:
                    self.sensors[rows_sel] = self._sensor_raw[: n_rows] != 0  # packed: the active rows first
        else:  # no batch library: the instances one by one
            rows = range(self.n) if active is None else idx
            for r in rows:
                p = self.plants[r]
                self._push(r)
                p.step(self._cmd[r])
                self.outputs[r] = p.outputs
                if sensors:
                    self.sensors[r] = p.sensors
        self.time[idx] = self._t_next[idx]
        self._k[idx] += 1

    def _fail(self, r: int, status: int, call: int) -> None:
        if status == 100:  # AIRJET_BAD_COMMAND: cannot happen after the check above
            raise InputError(f"BatchPlant.step: plant {r}: valves refused")  # pragma: no cover
        name = _CALLS[call] if 0 <= call < len(_CALLS) else "airjet_master_batch"
        raise FMIError(name, status, [f"[batch] plant {r} of {self.n}", *self.plants[r].log])

    def close(self) -> None:
        """Free every instance and remove the extracted FMU."""
        for p in self.plants:
            p.close()
        self.plants = []
        if self._dir is not None:
            _release(self._dir)

    def __enter__(self) -> BatchPlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass
class EpisodeSummary:
    """What a batch keeps of an episode when it does not keep the trajectory."""

    total_reward: float
    steps: int
    terminated: bool
    truncated: bool
    success: bool | None
    crossing_x: float | None
    start: dict


class PerRunControllers:
    """R ordinary controllers behind the batch interface (a Python loop over runs: for fixed controllers).

    Each run's controller is reset with its episode's :class:`~airjet_ctrl.randomness.CounterStream`.
    """

    def __init__(self, controllers: Sequence[Controller]) -> None:
        self.controllers = list(controllers)
        self.n_runs = len(self.controllers)
        self.n_nozzles = self.controllers[0].n_nozzles
        self.observation = self.controllers[0].observation

    def reset_runs(self, runs, keys) -> None:
        for r, key in zip(np.atleast_1d(runs), np.atleast_1d(keys)):
            self.controllers[int(r)].reset(CounterStream(int(key)))

    def act_batch(self, obs, active=None) -> np.ndarray:
        out = np.zeros((self.n_runs, self.n_nozzles), dtype=np.int8)
        for r, c in enumerate(self.controllers):
            if active is None or active[r]:
                out[r] = c.act(obs[r])
        return out

    def learn_batch(self, rewards, next_obs, terminated, truncated, active=None) -> None:
        for r, c in enumerate(self.controllers):
            if active is None or active[r]:
                c.learn(float(rewards[r]), next_obs[r], bool(terminated[r]), bool(truncated[r]))


class ControllerGroup:
    """Several batch controllers side by side in one batch: slots 0 .. n_0 - 1 are the first's runs, then the next's.

    So runs of different learners (table 1's three algorithms) share one set of plant instances
    and one crossing into C per period; each controller sees only its own rows.
    """

    def __init__(self, controllers: Sequence) -> None:
        self.controllers = list(controllers)
        kinds = {c.observation for c in self.controllers}
        if len(kinds) != 1 or len({c.n_nozzles for c in self.controllers}) != 1:
            raise InputError("ControllerGroup: the controllers must take the same observation and drive the same "
                             "nozzles")
        self.observation = kinds.pop()
        self.n_nozzles = self.controllers[0].n_nozzles
        bounds = np.cumsum([0] + [c.n_runs for c in self.controllers])
        self._slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self.n_runs = int(bounds[-1])

    def reset_runs(self, runs, keys) -> None:
        runs, keys = np.atleast_1d(runs), np.atleast_1d(keys)
        for c, s in zip(self.controllers, self._slices):
            mine = (runs >= s.start) & (runs < s.stop)
            if mine.any():
                c.reset_runs(runs[mine] - s.start, keys[mine])

    def act_batch(self, obs, active=None) -> np.ndarray:
        return np.concatenate([c.act_batch(obs[s], None if active is None else active[s])
                               for c, s in zip(self.controllers, self._slices)])

    def learn_batch(self, rewards, next_obs, terminated, truncated, active=None) -> None:
        for c, s in zip(self.controllers, self._slices):
            if active is None or active[s].any():
                c.learn_batch(rewards[s], next_obs[s], terminated[s], truncated[s],
                              None if active is None else active[s])


@dataclass(eq=False)
class _Lockstep:
    """The bookkeeping of one :meth:`BatchSimulation.run`: its settings and its arrays of R rows (one per run)."""

    controller: object  #: the batch controller of R runs
    episode_keys: Sequence[Sequence[int]]  #: each run's episode keys
    start: dict | None  #: start values of every episode (mm, mm/s), as Simulation.run's
    seed_failures: bool
    keep: str  #: "summary" or "episode"
    on_episode: Callable[[int, int, object], None] | None
    n_max: int  #: the time limit, periods
    uses_detectors: bool  #: the controller observes the detectors (else the state)
    conveying: bool  #: the task has crossing points (success and crossing x at the north border)
    states: np.ndarray  #: (R, n_max + 1, 6), each run's observations this episode (mm, rad, mm/s, rad/s)
    valves: np.ndarray | None  #: (R, n_max, M) int8 commands (keep == "episode" only)
    rewards: np.ndarray  #: (R, n_max), each transition's reward
    results: list[list]  #: each run's episode results so far
    next_ep: np.ndarray  #: (R,) each run's index of its current episode
    starts: list[dict]  #: each run's FMU start parameters (SI) of its current episode
    active: np.ndarray  #: (R,) bool, the run still has an episode going
    disturbed: np.ndarray  #: (R,) bool, a push is applied to the run's plant
    pending: np.ndarray  #: (R, M) int8, command delay 1: each run's command of its last sample


class BatchSimulation:
    """A task's R plant instances, running R runs of episodes in lockstep.

    Parameters
    ----------
    task : Task
        The task (it names the FMU and the parameters it fixes).
    n : int
        Number of slots R (runs run together).
    parameters : dict, optional
        More FMU parameters (SI).
    fmu : str, optional
        Another FMU file for the task's layout.
    command_delay : {0, 1}
        The command's timing, as :class:`co_sim.core.master.Simulation`'s.
    """

    def __init__(self, task: Task, n: int, parameters: dict | None = None, *, fmu: str | None = None,
                 cache_size: int = 32, command_delay: int = 0) -> None:
        from .master import check_delay

        self.command_delay = check_delay(command_delay)
        self.task = task
        self.plant = BatchPlant(fmu or task.fmu, n, {**task.fixed, **(parameters or {})})
        self.n = n
        self.layout = self.plant.layout
        self.period = self.plant.period
        self._snapshots = [OrderedDict() for _ in range(n)]
        self._cache_size = cache_size
        self._single = None  # the single-run master a batch of one uses
        self.last_loop = None  # "c" or "python": where the last run's periods ran (co_sim.core.lockstep)
        self.native_loop = True  # False: the Python loop even where the C lockstep could run (the reference)

    def close(self) -> None:
        self.plant.close()

    def __enter__(self) -> BatchSimulation:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _start(self, slot: int, stream: CounterStream, start: dict | None, seed_failures: bool) -> dict:
        """Draw episode's start (as Simulation.run does, in the same order) and put slot's plant there."""
        fmu_start = self.task.start(self.layout, stream, **(start or {}))
        if seed_failures:
            fmu_start["seed"] = int(stream.integers(0, 2**31 - 1))
        key = tuple(sorted(fmu_start.items()))
        cache = self._snapshots[slot]
        snap = cache.get(key)
        if snap is not None:
            cache.move_to_end(key)
            self.plant.restore_state(slot, snap)
        else:
            self.plant.reset(slot, **fmu_start)
            cache[key] = self.plant.save_state(slot)
            if len(cache) > self._cache_size:
                _, old = cache.popitem(last=False)
                self.plant.free_state(slot, old)
        return fmu_start

    def run(self, controller, episode_keys: Sequence[Sequence[int]], *, learn: bool = False,
            start: dict | None = None, duration: float | None = None, perturbations: Sequence[Perturbation] = (),
            seed_failures: bool = True, keep: str = "summary",
            on_episode: Callable[[int, int, object], None] | None = None) -> list[list]:
        """Run every run's episodes; run r (slot r) plays the episodes of keys ``episode_keys[r]`` in order.

        Parameters
        ----------
        controller
            A batch controller of R runs (``reset_runs``, ``act_batch``, ``learn_batch``:
            :class:`~airjet_ctrl.tabular.TabularController`,
            :class:`~airjet_ctrl.local.OptionsController`, :class:`PerRunControllers`).
        episode_keys : sequence of R sequences of int
            Each run's episode keys (:func:`airjet_ctrl.randomness.episode_key`).
        learn : bool
            Call the controller's ``learn_batch`` every period.
        start, duration, perturbations, seed_failures
            As :meth:`co_sim.core.master.Simulation.run`, for every episode.
        keep : {"summary", "episode"}
            What is returned of each episode: an :class:`EpisodeSummary`, or the full
            :class:`~co_sim.core.master.Episode` (its trajectory and valves).
        on_episode : callable, optional
            Called as ``on_episode(run, index, result)`` when an episode ends (in the order
            they end).

        Returns
        -------
        list of R lists
            Each run's episode results, in its episode order.
        """
        R = self.n
        if len(episode_keys) != R or getattr(controller, "n_runs", None) != R:
            raise InputError(f"BatchSimulation.run: expected {R} runs of episodes and a controller of {R} runs, "
                             f"got {len(episode_keys)} and {getattr(controller, 'n_runs', None)}")
        if keep not in ("summary", "episode"):
            raise InputError(f"keep = {keep!r}: expected 'summary' or 'episode'")
        n_max = int(round((self.task.max_duration if duration is None else duration) / self.period))
        lock = self._lockstep(controller, episode_keys, n_max, start=start, seed_failures=seed_failures, keep=keep,
                              on_episode=on_episode)
        k = np.zeros(R, dtype=np.int64)  # each run's period in its episode
        native = None if perturbations or not self.native_loop else native_lockstep(self, lock, k, learn)
        if R == 1 and native is None:  # one run in Python: the single-run master (the same episodes, faster)
            self.last_loop = "python"
            return [self._run_one(controller, episode_keys[0], learn=learn, start=start, duration=duration,
                                  perturbations=perturbations, seed_failures=seed_failures, keep=keep,
                                  on_episode=on_episode)]
        for r in range(R):
            self._begin(lock, k, r)
        if native is not None:
            self._native_periods(lock, k, native)
        else:
            self._periods(lock, k, learn, perturbations)
        self.last_loop = "c" if native is not None else "python"
        return lock.results

    def _native_periods(self, lock: _Lockstep, k: np.ndarray, native) -> None:
        """The lockstep of :meth:`_periods` in C (:mod:`co_sim.core.lockstep`): Python sees the episode ends."""
        states = lock.states
        while lock.active.any():
            ended = native.run()
            for r in ended:
                n = int(k[r])
                self._end(lock, k, r, bool(native.terminated[r]), bool(native.truncated[r]), states[r, n].copy(),
                          states[r, n - 1].copy())

    def _lockstep(self, controller, episode_keys, n_max: int, *, start, seed_failures: bool, keep: str,
                  on_episode) -> _Lockstep:
        """The bookkeeping of a :meth:`run` of R runs of at most ``n_max`` periods an episode."""
        R, m = self.n, self.layout.n_nozzles
        return _Lockstep(
            controller=controller, episode_keys=episode_keys, start=start, seed_failures=seed_failures, keep=keep,
            on_episode=on_episode, n_max=n_max, uses_detectors=controller.observation == "detectors",
            conveying=hasattr(self.task, "crossing_points"),
            states=np.empty((R, n_max + 1, 6)),
            valves=np.empty((R, n_max, m), dtype=np.int8) if keep == "episode" else None,
            rewards=np.zeros((R, n_max)), results=[[] for _ in range(R)], next_ep=np.zeros(R, dtype=np.int64),
            starts=[{} for _ in range(R)], active=np.zeros(R, bool), disturbed=np.zeros(R, bool),
            pending=np.zeros((R, m), dtype=np.int8))

    def _begin(self, lock: _Lockstep, k: np.ndarray, r) -> None:
        """Start run r's next episode in slot r (its plant, its controller rows, ``k[r] = 0``), or retire the run."""
        e = int(lock.next_ep[r])
        if e >= len(lock.episode_keys[r]):
            lock.active[r] = False
            return
        key = int(lock.episode_keys[r][e])
        lock.starts[r] = self._start(r, CounterStream(key), lock.start, lock.seed_failures)
        lock.controller.reset_runs(np.array([r]), np.array([key], dtype=np.uint64))
        lock.pending[r] = 0
        np.multiply(self.plant.outputs[r, :6], TO_OBSERVATION, out=lock.states[r, 0])
        if lock.uses_detectors:
            self.plant.read_sensors(r)
        k[r] = 0
        lock.active[r] = True

    def _periods(self, lock: _Lockstep, k: np.ndarray, learn: bool, perturbations: Sequence[Perturbation]) -> None:
        """The lockstep loop: one sample period of every active run at a time, until every run is done.

        ``k``: each run's period in its episode (this loop steps a copy; :meth:`_begin` resets the
        current one's entry).  A run whose episode ends goes to :meth:`_end` at once.
        """
        task, layout, plant, controller = self.task, self.layout, self.plant, lock.controller
        R, n_max, uses_detectors = self.n, lock.n_max, lock.uses_detectors
        states, valves, rewards = lock.states, lock.valves, lock.rewards
        active, disturbed, pending = lock.active, lock.disturbed, lock.pending
        rows = np.arange(R)
        delayed = self.command_delay == 1
        while active.any():
            mask = None if active.all() else active.copy()
            if perturbations:
                self._disturb(perturbations, k, active, disturbed)
            obs = plant.sensors if uses_detectors else states[rows, k]
            if not delayed:
                a = controller.act_batch(obs, mask)
                acting = mask
            else:  # the command of each run's sample at t_(k-1); the sample at t_0 is not taken
                sampled = active & (k >= 1)
                acting = None if sampled.all() else sampled
                a = pending.copy()
                if sampled.any():
                    pending[sampled] = controller.act_batch(obs, acting)[sampled]
            if valves is not None:
                valves[rows, np.minimum(k, n_max - 1)] = a
            plant.step(a, mask, sensors=uses_detectors)
            s_prev = states[rows, k]
            s = plant.outputs[:, :6] * TO_OBSERVATION
            if mask is None:  # every run stepped (the common case: no masking)
                k1 = k + 1
                states[rows, k1] = s
            else:
                k1 = np.where(active, k + 1, k)
                states[rows, k1] = np.where(active[:, None], s, states[rows, k1])
            if R == 1:  # one run: the task's scalar path (the same numbers, fewer numpy calls)
                r_now = np.array([task.reward(s[0], s_prev[0], layout)])
                term = np.array([task.terminated(s[0], layout)]) & active
            else:
                r_now = task.reward(s, s_prev, layout)
                term = task.terminated(s, layout) & active
            trunc = active & ~term & (k1 == n_max)
            if mask is None:
                rewards[rows, k] = r_now
            else:
                rewards[rows, np.minimum(k, n_max - 1)] = np.where(active, r_now,
                                                                   rewards[rows, np.minimum(k, n_max - 1)])
            if learn and (acting is None or acting.any()):
                controller.learn_batch(r_now, plant.sensors if uses_detectors else s, term, trunc, acting)
            k = k1
            for r in np.flatnonzero(term | trunc):
                self._end(lock, k, r, bool(term[r]), bool(trunc[r]), s[r], s_prev[r])

    def _end(self, lock: _Lockstep, k: np.ndarray, r, terminated: bool, truncated: bool, s: np.ndarray,
             s_prev: np.ndarray) -> None:
        """Run r's episode ended after ``k[r]`` periods in state ``s`` (from ``s_prev``): record it, start the next.

        ``s``, ``s_prev``: the last two observations (mm, rad, mm/s, rad/s).
        """
        task, layout, n = self.task, self.layout, int(k[r])
        success = crossing = None
        if terminated:
            success = task.success(s, s_prev, layout)
            if lock.conveying:
                crossing = task.crossing_point(s, s_prev, layout)
        elif lock.conveying:
            success = False  # the time limit counts as a failure
        if lock.keep == "episode":
            res = Episode(np.arange(n + 1) * self.period, lock.states[r, : n + 1].copy(), lock.valves[r, :n].copy(),
                          lock.rewards[r, :n].copy(), terminated, truncated, success, crossing, lock.starts[r])
        else:
            res = EpisodeSummary(float(lock.rewards[r, :n].sum()), n, terminated, truncated, success, crossing,
                                 lock.starts[r])
        lock.results[r].append(res)
        if lock.on_episode is not None:
            lock.on_episode(int(r), int(lock.next_ep[r]), res)
        if lock.disturbed[r]:
            self.plant.set_disturbance(r, 0.0, 0.0)
            lock.disturbed[r] = False
        lock.next_ep[r] += 1
        self._begin(lock, k, r)

    def _run_one(self, controller, keys, *, learn, start, duration, perturbations, seed_failures, keep,
                 on_episode) -> list:
        """A batch of one through :meth:`co_sim.core.master.Simulation.run` on slot 0's instance."""
        from .master import Simulation

        one = controller
        while not hasattr(one, "act"):  # a group or a per-run wrapper of one controller
            one = one.controllers[0]
        if self._single is None:
            self._single = Simulation(self.task, plant=self.plant.plants[0], cache_size=self._cache_size,
                                      command_delay=self.command_delay)
        out = []
        for e, key in enumerate(keys):
            ep = self._single.run(one, rng=CounterStream(int(key)), start=start, duration=duration,
                                  perturbations=list(perturbations), learn=learn, seed_failures=seed_failures)
            res = ep if keep == "episode" else EpisodeSummary(ep.total_reward, len(ep.reward), ep.terminated,
                                                              ep.truncated, ep.success, ep.crossing_x, ep.start)
            out.append(res)
            if on_episode is not None:
                on_episode(0, e, res)
        return out

    def _disturb(self, perturbations, k, active, disturbed) -> None:
        """Each active run's push at its own time k T (as Simulation.run applies them)."""
        for r in np.flatnonzero(active):
            t = k[r] * self.period
            push = next((p for p in perturbations if p.active(t)), None)
            if push is not None or disturbed[r]:
                self.plant.set_disturbance(r, *(push.force if push else (0.0, 0.0)))
                disturbed[r] = push is not None
