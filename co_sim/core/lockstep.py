"""The learning lockstep in one C crossing (``fmu_build/src/lockstep.c``): plant, task and learners per period.

When every controller of a :class:`~co_sim.core.batch.BatchSimulation` runs on the C path
(:mod:`airjet_ctrl.native`), the plant has its one-call batch, the task has a C reward
(:meth:`~co_sim.core.tasks.Task.native_terms`) and no push is scheduled, the periods of
:meth:`BatchSimulation._periods <co_sim.core.batch.BatchSimulation._periods>` run in C until an
episode ends: the learners act, every plant steps, the task gives rewards and ends, the
learners learn.  Python then records the ended episodes and starts the next ones, as it does
in its own loop.  The Python loop is the reference: the tests hold both to the same episodes,
tables and trajectories, bit for bit.  ``BatchSimulation.last_loop`` says which ran.
"""

from __future__ import annotations

import ctypes

import numpy as np

from airjet_ctrl.local import OptionsController

from .master import TO_OBSERVATION

__all__ = ["native_lockstep", "LOCKSTEP_VERSION"]

#: AIRJET_LOCKSTEP_VERSION of fmu_build/src/lockstep.c that the structure below mirrors
LOCKSTEP_VERSION = 1

_p, _i32, _i64, _f64 = ctypes.c_void_p, ctypes.c_int32, ctypes.c_int64, ctypes.c_double


class _Member(ctypes.Structure):
    _fields_ = [("kind", _i32), ("first", _i32), ("n", _i32), ("learning", _i32), ("ctl", _p)]


class _CLockstep(ctypes.Structure):
    _fields_ = [("periods", _p), ("rows", _p), ("time", _p), ("t_base", _p), ("plant_k", _p), ("period", _f64),
                ("t_rows", _p), ("h_rows", _p), ("get_boolean", _p), ("vr_sensor", _p), ("n_detectors", _i32),
                ("sensor_raw", _p), ("sensors", _p), ("outputs", _p), ("n_outputs", _i32), ("cmd", _p),
                ("task", _i32), ("bx0", _f64), ("bx1", _f64), ("by0", _f64), ("by1", _f64), ("ax0", _f64),
                ("ax1", _f64), ("ay0", _f64), ("ay1", _f64), ("y_g", _f64), ("rho", _f64), ("x_target", _f64),
                ("to_obs", _f64 * 6), ("R", _i32), ("M", _i32), ("n_max", _i32), ("delayed", _i32), ("learn", _i32),
                ("uses_detectors", _i32), ("k", _p), ("active", _p), ("states", _p), ("rewards", _p), ("valves", _p),
                ("pending", _p), ("terminated", _p), ("truncated", _p), ("acting", _p), ("obs", _p),
                ("obs_next", _p), ("r_now", _p), ("sampled", _p), ("n_members", _i32), ("members", _p),
                ("status", _i32), ("failed_plant", _i64)]


def _function():
    """``airjet_lockstep_run`` of the learner library, or None (an older library, or none)."""
    from airjet_ctrl.native import NativeError

    from .learner_path import library

    try:
        lib = library().lib
        if lib.airjet_lockstep_version() != LOCKSTEP_VERSION:
            return None
        fn = lib.airjet_lockstep_run
    except (NativeError, AttributeError):
        return None
    fn.argtypes, fn.restype = [_p, _i64], _i64
    return fn


class NativeLockstep:
    """The C structure of one :meth:`BatchSimulation.run`, pointing at its arrays (kept alive here)."""

    def __init__(self, fn, sim, lock, k: np.ndarray, learn: bool, members: list, terms: dict) -> None:
        plant, R, m = sim.plant, sim.n, sim.layout.n_nozzles
        self.fn, self.plant, self.members = fn, plant, members
        self.terminated, self.truncated = np.zeros(R, np.bool_), np.zeros(R, np.bool_)
        # scratch
        self._keep = [self.terminated, self.truncated, np.zeros(R, np.bool_), np.zeros((R, 6)), np.zeros((R, 6)),
                      np.zeros(R), np.zeros((R, m), np.int8)]
        acting, obs, obs_next, r_now, sampled = self._keep[2:]
        self._periods = (ctypes.c_void_p * R)(*(ctypes.addressof(p) for p in plant._periods))
        self._rows = (ctypes.c_void_p * R)()
        self._t_rows, self._h_rows = np.zeros(R), np.zeros(R)
        self._members = (_Member * len(members))()
        for j, (ctl, first) in enumerate(members):
            self._members[j] = _Member(kind=int(isinstance(ctl, OptionsController)), first=first, n=ctl.n_runs,
                                       learning=int(ctl.learning), ctl=ctypes.addressof(ctl._native.c))
        c = _CLockstep(periods=ctypes.addressof(self._periods), rows=ctypes.addressof(self._rows),
                      time=plant.time.ctypes.data, t_base=plant._t_base.ctypes.data, plant_k=plant._k.ctypes.data,
                      period=plant.period, t_rows=self._t_rows.ctypes.data, h_rows=self._h_rows.ctypes.data,
                      get_boolean=plant._get_boolean, vr_sensor=plant._sensor_vr.ctypes.data,
                      n_detectors=plant.sensors.shape[1], sensor_raw=plant._sensor_raw.ctypes.data,
                      sensors=plant.sensors.ctypes.data, outputs=plant.outputs.ctypes.data,
                      n_outputs=plant.outputs.shape[1], cmd=plant._cmd.ctypes.data, R=R, M=m, n_max=lock.n_max,
                      delayed=int(sim.command_delay == 1), learn=int(learn), uses_detectors=int(lock.uses_detectors),
                      k=k.ctypes.data, active=lock.active.ctypes.data, states=lock.states.ctypes.data,
                      rewards=lock.rewards.ctypes.data,
                      valves=None if lock.valves is None else lock.valves.ctypes.data, pending=lock.pending.ctypes.data,
                      terminated=self.terminated.ctypes.data, truncated=self.truncated.ctypes.data,
                      acting=acting.ctypes.data, obs=obs.ctypes.data, obs_next=obs_next.ctypes.data,
                      r_now=r_now.ctypes.data, sampled=sampled.ctypes.data, n_members=len(members),
                      members=ctypes.addressof(self._members), **terms)
        c.to_obs[:] = [float(v) for v in TO_OBSERVATION]
        self.c = c
        self._ref = ctypes.byref(c)
        self._arrays = (k, lock)  # the pointed-at arrays live as long as this structure

    def run(self) -> np.ndarray:
        """Periods until an episode ends; the runs whose episode ended (ascending)."""
        for j, (ctl, _) in enumerate(self.members):
            self._members[j].learning = int(ctl.learning)
            ctl._native.sync()
        if self.fn(self._ref, 1 << 40) < 0:
            r = int(self.c.failed_plant)
            self.plant._fail(r, int(self.c.status), self.plant._periods[r].failed)
        return np.flatnonzero(self.terminated | self.truncated)


def native_lockstep(sim, lock, k: np.ndarray, learn: bool) -> NativeLockstep | None:
    """The C lockstep of one run of ``sim`` (a BatchSimulation), or None when it cannot run in C: a controller
    on the Python path, a plant without its batch call, a task without a C reward, a library without it."""
    ctl = lock.controller
    parts = getattr(ctl, "controllers", None)
    controllers = list(parts) if parts is not None and all(hasattr(c, "learners") for c in parts) else [ctl]
    if any(getattr(c, "_native", None) is None for c in controllers) or sim.plant._fn is None:
        return None
    if len(controllers) > 1 and ctl.n_runs != sum(c.n_runs for c in controllers):
        return None
    terms = sim.task.native_terms(sim.layout)
    if terms is None or not all(a.flags.c_contiguous for a in (lock.states, lock.rewards, lock.pending, k)):
        return None
    fn = _function()
    if fn is None:
        return None
    firsts = np.cumsum([0] + [c.n_runs for c in controllers])[:-1]
    return NativeLockstep(fn, sim, lock, k, learn, list(zip(controllers, (int(f) for f in firsts))), terms)
