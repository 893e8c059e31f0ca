"""The learning controllers' period in C: the same numbers as the Python classes, at the plant's speed.

``fmu_build/src/learn_cell.c`` holds one learning cell (one agent's choice and update, C99,
no heap, no libm) and ``learn_batch.c`` loops it over the agents and runs of a batch, with
the tile coding, the local observations, the counter-based variates and the options'
bookkeeping.  Both are built into ``libairjet_step.so`` (``make fmus``; the wheel ships it).

The Python classes (:mod:`airjet_ctrl.learners`, :class:`~airjet_ctrl.tabular.TabularController`,
:class:`~airjet_ctrl.local.OptionsController`) stay the readable reference: the C step works
on *their* numpy arrays (tables, traces, bookkeeping) and gives their numbers bit for bit
(``tests/ctrl/test_native_learners.py``), so a controller can switch path at any period and its
``state_dict``, policy files and checkpoints are the same whichever path ran.

This module imports neither fmpy nor co_sim: a controller that drives hardware uses the C
step from any build of the library (``NativeLibrary(path)``).  :func:`attach` puts a
controller on the C path; its ``path`` attribute then reads ``"c"``.

What stays on the Python path: a broadcast-state controller of more than
``NativeLibrary.max_agents`` agents per run, and learners that are no class of this module
(:func:`supported` says why).  The options controller's ``diagnostics`` (its counts) are
counted in C too.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from .errors import InputError
from .learners import DistributedQ, HystereticQ, IndependentLearners, QLearners, SOaN, WatkinsQLambda

__all__ = ["NativeLibrary", "NativeError", "attach", "detach", "supported", "rule_values", "LearningCell",
           "CELL_FLAGS", "LEARN_VERSION", "PATHS"]

#: AIRJET_LEARN_VERSION of fmu_build/src/learn_batch.c that this module's structures mirror
LEARN_VERSION = 3
#: the two paths a learning controller runs on (recorded in results as ``learner_path``)
PATHS = ("c", "python")
_KIND = {QLearners: 0, HystereticQ: 1, WatkinsQLambda: 2, SOaN: 3, DistributedQ: 4}
_OPTION = {"count": 0, "skip-frequency": 1, "neutral": 2}


class NativeError(InputError):
    """The C learner library cannot be used (missing, of another version)."""


_p = ctypes.c_void_p
_i32, _f64 = ctypes.c_int32, ctypes.c_double


class _Rule(ctypes.Structure):
    _fields_ = [("kind", _i32), ("n_states", _i32), ("n_actions", _i32), ("alpha", _f64), ("gamma", _f64),
                ("epsilon", _f64), ("lam", _f64), ("trace_threshold", _f64), ("beta", _f64), ("farsighted", _i32),
                ("target_swung", _i32), ("new_max_restart", _i32), ("evaluation_swing", _i32), ("option", _i32),
                ("qmax_init_q0", _i32), ("alpha_f", _f64), ("alpha_max", _f64), ("tol", _f64),
                ("swing_threshold", _f64)]


class _Learners(ctypes.Structure):
    _fields_ = [("rule", _Rule), ("n_agents", _i32), ("n_runs", _i32), ("Q", _p), ("Qmax", _p), ("F", _p),
                ("E", _p), ("visited", _p), ("last_greedy", _p), ("policy", _p), ("trace_cell", _p),
                ("trace_e", _p), ("trace_cap", _i32)]


class _Tabular(ctypes.Structure):
    _fields_ = [("L", _p), ("obs_width", _i32), ("n_pos", _i32), ("pos", _i32 * 2), ("n_axes", _i32),
                ("low", _f64 * 4), ("scale", _f64 * 4), ("last", _f64 * 4), ("stride", ctypes.c_int64 * 4),
                ("keys", _p), ("k", _p), ("prev", _p), ("has_prev", _p), ("pending", _p), ("started", _p),
                ("s", _p), ("a", _p), ("n_nozzles", _i32), ("agent_of_nozzle", _p)]


class _Options(ctypes.Structure):
    _fields_ = [("L", _p), ("on_change", _i32), ("n_detectors", _i32), ("view", _p), ("keys", _p), ("k", _p),
                ("started", _p), ("o", _p), ("a", _p), ("held", _p), ("option", _p), ("s_bar", _p), ("a_bar", _p),
                ("r_bar", _p), ("g_bar", _p), ("counts", _p)]


class NativeLibrary:
    """The C learner step of a built ``libairjet_step.so``.

    Parameters
    ----------
    path : str or Path
        The library (``build/libairjet_step.so``; co_sim finds it with the FMUs).

    Raises
    ------
    NativeError
        The file is missing, not a library, or of another structure version.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            lib = ctypes.CDLL(str(self.path))
            version = lib.airjet_learn_version()
        except (OSError, AttributeError) as exc:
            raise NativeError(f"{self.path}: no C learner step ({exc}); rebuild it with `make fmus`") from None
        if version != LEARN_VERSION:
            raise NativeError(f"{self.path}: C learner step version {version}, this airjet_ctrl needs "
                              f"{LEARN_VERSION}; rebuild it with `make fmus`")
        self.max_agents = int(lib.airjet_learn_max_agents())
        for name in ("airjet_tabular_act", "airjet_options_act"):
            fn = getattr(lib, name)
            fn.argtypes = [_p, _p, _p, _i32, _p]
            fn.restype = None
        for name in ("airjet_tabular_learn", "airjet_options_learn"):
            fn = getattr(lib, name)
            fn.argtypes = [_p, _p, _p, _p, _p, _p, _i32]
            fn.restype = None
        self.lib = lib


def _rule(L: IndependentLearners) -> _Rule:
    cfg = L.config
    r = _Rule(kind=_KIND[_learner_class(L)], n_states=L.n_states, n_actions=L.n_actions, alpha=cfg.alpha,
              gamma=cfg.gamma, epsilon=cfg.epsilon, lam=cfg.lam, trace_threshold=cfg.trace_threshold,
              beta=float(getattr(L, "beta", cfg.alpha)))
    if isinstance(L, SOaN):
        s = L.rule
        r.farsighted, r.target_swung = s.frequency == "farsighted", s.target == "swung"
        r.new_max_restart, r.evaluation_swing = s.new_max == "restart", s.evaluation == "swing"
        r.option, r.qmax_init_q0 = _OPTION[s.option], s.qmax_init == "q0"
        r.alpha_f, r.alpha_max, r.tol, r.swing_threshold = s.alpha_f, s.alpha_max, s.tol, s.swing_threshold
    return r


def rule_values(L: IndependentLearners) -> dict:
    """The learner's settings as the C structure ``AjRule`` of ``learn_cell.h`` holds them (field: value, in order)."""
    r = _rule(L)
    return {name: getattr(r, name) for name, _ in _Rule._fields_}


#: the episode flags of one period call of a learning cell (``AJ_CELL_*`` of ``learning_cell.h``)
CELL_FLAGS = {"start": 1, "end": 2, "terminal": 4}
_N_PAIRS, _N_OBS = 32 * 3, 32


class _Draw(ctypes.Structure):
    _fields_ = [("key", ctypes.c_uint64), ("period", ctypes.c_int64), ("head", ctypes.c_uint64), ("have_head", _i32)]


class _Decision(ctypes.Structure):
    _fields_ = [("o", _i32), ("a", _i32), ("s_bar", _i32), ("a_bar", _i32),
                ("r_bar", _f64), ("g_bar", _f64), ("held", ctypes.c_uint8), ("option", ctypes.c_uint8)]


class _Cell(ctypes.Structure):
    _fields_ = [("rule", _p), ("agent", ctypes.c_uint32), ("on_change", ctypes.c_uint8), ("learning", ctypes.c_uint8),
                ("started", ctypes.c_uint8), ("n_key_words", ctypes.c_uint8), ("key_words", ctypes.c_uint64 * 2),
                ("episode", ctypes.c_uint64), ("draw", _Draw), ("decision", _Decision), ("Q", _f64 * _N_PAIRS),
                ("Qmax", _f64 * _N_PAIRS), ("F", _f64 * _N_PAIRS), ("E", _f64 * _N_PAIRS),
                ("visited", ctypes.c_uint8 * _N_PAIRS), ("greedy", ctypes.c_int64 * _N_OBS)]


class LearningCell:
    """One learning cell of the smart surface in C (``fmu_build/src/learning_cell.c``), driven from Python.

    The cell's firmware is this code: one nozzle's agent of a fully decentralized learner
    (Q-learning, hysteretic, SOaN, distributed Q) on its five detector bits, with the options
    framework of eqs. (14)-(17), its tables in fixed arrays.  :meth:`period` is one period call:
    the agent's bits, the broadcast reward of the period that ended, the episode flags
    (:data:`CELL_FLAGS`); it returns the valve command.

    Parameters
    ----------
    lib : NativeLibrary
        A build of ``libairjet_step.so``.
    learners : IndependentLearners
        Its settings (rule, ``config``) and start tables: those of agent ``agent`` of run 0.
    agent : int
        The cell's index on the surface (its share of each period's variates).
    key_words : sequence of int
        The words that name an episode before its number: the episode's key is
        ``episode_key(*key_words, episode)`` (:func:`airjet_ctrl.randomness.episode_key`).
    decide : {"every-period", "on-change"}
        The decision rule.
    learning : bool
        Explore and learn, or act greedily on frozen tables.
    start : {"learners", "fresh"}
        The cell's start tables: agent ``agent``'s of ``learners``, or the fresh tables a cell's
        firmware starts from (``aj_learning_cell_init``: Q = Qmax = 0, F = f0).
    """

    def __init__(self, lib: NativeLibrary, learners: IndependentLearners, agent: int, key_words=(), *,
                 decide: str = "every-period", learning: bool = True, start: str = "learners") -> None:
        if start not in ("learners", "fresh"):
            raise InputError(f"start = {start!r}: expected 'learners' or 'fresh'")
        if not hasattr(lib.lib, "airjet_cell_period"):
            raise NativeError(f"{lib.path}: no learning cell in this library; rebuild it with `make fmus`")
        if ctypes.sizeof(_Cell) != lib.lib.airjet_cell_size():
            raise NativeError(f"{lib.path}: a learning cell of {lib.lib.airjet_cell_size()} bytes, this airjet_ctrl "
                              f"knows {ctypes.sizeof(_Cell)}")
        if (learners.n_states, learners.n_actions) != (_N_OBS, 3) or _learner_class(learners) not in (
                QLearners, HystereticQ, SOaN, DistributedQ):
            raise NativeError(f"a learning cell takes a local learner of 32 observations x 3 actions (Q-learning, "
                              f"hysteretic, SOaN, distributed Q), not {type(learners).__name__} of "
                              f"{learners.n_states} x {learners.n_actions}")
        if not 0 <= agent < learners.n_agents:
            raise InputError(f"agent = {agent!r}: expected a cell index in [0, {learners.n_agents})")
        words = [int(w) for w in key_words]
        if len(words) > 2 or any(w < 0 or w >= 2**64 for w in words):
            raise InputError(f"key_words = {key_words!r}: expected at most 2 integers in [0, 2^64)")
        self._lib = lib
        self.agent = int(agent)
        self._cell = _Cell()
        fn = lib.lib.airjet_cell_init
        fn.argtypes = [_p, _p, _f64, _f64, _i32, _i32, ctypes.c_uint32, _p, _i32]
        fn.restype = _i32
        self._rule = rule = _rule(learners)  # the cell points at it: kept alive with the cell
        w = (ctypes.c_uint64 * 2)(*words)
        f0 = float(learners.rule.f0) if isinstance(learners, SOaN) else 1.0
        if fn(ctypes.byref(self._cell), ctypes.byref(rule), 0.0, f0, decide == "on-change", bool(learning),
              self.agent, w, len(words)) != 0:
            raise NativeError("the learning cell refused its settings")
        if start == "learners":
            self._load(learners)
        self._period = lib.lib.airjet_cell_period
        self._period.argtypes = [_p, ctypes.c_uint8, _f64, ctypes.c_uint8]
        self._period.restype = ctypes.c_int8

    def _load(self, L: IndependentLearners) -> None:
        """Agent ``agent``'s tables of run 0 as the cell's start tables."""
        i = self.agent
        c = self._cell
        c.Q[:] = np.ravel(L.Q[i]).tolist()
        if isinstance(L, SOaN):
            c.Qmax[:], c.F[:], c.E[:] = (np.ravel(getattr(L, n)[i]).tolist() for n in ("Qmax", "F", "E"))
            c.visited[:] = np.ravel(L.visited[i]).astype(np.uint8).tolist()
            c.greedy[:] = L.last_greedy[i].tolist()
        elif isinstance(L, DistributedQ):
            c.greedy[:] = L.policy[i].tolist()

    def period(self, bits: int, reward: float = 0.0, flags: int = 0) -> int:
        """One period call: the valve command (-1, 0, +1) for the coming period."""
        return int(self._period(ctypes.byref(self._cell), int(bits) & 31, float(reward), int(flags) & 7))

    def tables(self) -> dict:
        """Copies of the cell's tables: Q, Qmax, F, E (32, 3), visited (32, 3) bool, greedy (32,) int64."""
        c = self._cell
        out = {n: np.array(getattr(c, n)[:]).reshape(_N_OBS, 3) for n in ("Q", "Qmax", "F", "E")}
        out["visited"] = np.array(c.visited[:], dtype=bool).reshape(_N_OBS, 3)
        out["greedy"] = np.array(c.greedy[:], dtype=np.int64)
        return out


def _learner_class(L):
    for cls in type(L).__mro__:
        if cls in _KIND:
            return cls
    return None


def _addr(a: np.ndarray | None) -> int | None:
    return None if a is None else a.ctypes.data


def _check_arrays(owner, names) -> None:
    for name in names:
        a = getattr(owner, name)
        if not (isinstance(a, np.ndarray) and a.flags.c_contiguous and a.flags.writeable):
            raise NativeError(f"{type(owner).__name__}.{name}: expected a writable C-contiguous array")


class _Kernel:
    """One controller's binding: the C structures pointing at its arrays (kept alive with them)."""

    def __init__(self, lib: NativeLibrary, ctl) -> None:
        L = ctl.learners
        self.lib, self.ctl, self.learners = lib, ctl, L
        _check_arrays(L, ("Q",) + tuple(n for n in ("Qmax", "F", "E", "visited", "last_greedy", "policy", "_cell",
                                                      "_e") if hasattr(L, n)))
        self._rule_of = (getattr(L, "rule", None), getattr(L, "beta", None))
        self.c_learners = _Learners(rule=_rule(L), n_agents=L.n_agents, n_runs=L.n_runs, Q=_addr(L.Q),
                                    Qmax=_addr(getattr(L, "Qmax", None)), F=_addr(getattr(L, "F", None)),
                                    E=_addr(getattr(L, "E", None)), visited=_addr(getattr(L, "visited", None)),
                                    last_greedy=_addr(getattr(L, "last_greedy", None)),
                                    policy=_addr(getattr(L, "policy", None)),
                                    trace_cell=_addr(getattr(L, "_cell", None)), trace_e=_addr(getattr(L, "_e", None)),
                                    trace_cap=int(getattr(L, "_cap", 0)))
        self.valves = np.zeros((ctl.n_runs, ctl.n_nozzles), dtype=np.int8)
        self._valves = self.valves.ctypes.data

    what = "observations"  #: what the controller reads, for the messages

    def act(self, obs, active) -> np.ndarray:
        """The C act of every run (``active``: the runs that step, None: all); the valves (R, M)."""
        self.sync()
        i = self.inputs
        self._act(self._ref, i.put_obs(obs, f"act_batch: {self.what}"), i.put_flags("active", active),
                  int(self.ctl.learning), self._valves)
        return self.valves.copy()

    def learn(self, rewards, next_obs, terminated, truncated, active) -> None:
        """The C learn of every run's transition."""
        self.sync()
        i = self.inputs
        self._learn(self._ref, i.put_rewards(rewards), i.put_obs(next_obs, f"learn_batch: next {self.what}"),
                    i.put_flags("terminated", terminated), i.put_flags("truncated", truncated),
                    i.put_flags("active", active), int(self.ctl.learning))

    def sync(self) -> None:
        """Take a learner's rule again if it changed (``load_state_dict`` reads it from the file)."""
        L = self.learners
        now = (getattr(L, "rule", None), getattr(L, "beta", None))
        if now[0] is not self._rule_of[0] or now[1] != self._rule_of[1]:
            self.c_learners.rule = _rule(L)
            self._rule_of = now


class _Inputs:
    """A kernel's input buffers, allocated once with their addresses (numpy's ``.ctypes`` costs microseconds a
    call): each period's arrays are copied in (and checked by shape), then one C call reads them."""

    def __init__(self, R: int, width: int, dtype) -> None:
        self.R = R
        self.obs = np.zeros((R, width), dtype=dtype)
        self.rewards = np.zeros(R)
        self.flags = {name: np.zeros(R, dtype=np.bool_) for name in ("terminated", "truncated", "active")}
        self.addr = {"obs": self.obs.ctypes.data, "rewards": self.rewards.ctypes.data,
                     **{k: v.ctypes.data for k, v in self.flags.items()}}

    def put_obs(self, x, what: str) -> int:
        x = np.asarray(x)
        if x.ndim != 2 or x.shape[0] != self.R or x.shape[1] < self.obs.shape[1]:
            raise InputError(f"{what} of shape {x.shape}: expected ({self.R}, {self.obs.shape[1]})")
        np.copyto(self.obs, x[:, : self.obs.shape[1]] if x.shape[1] != self.obs.shape[1] else x, casting="unsafe")
        return self.addr["obs"]

    def put_flags(self, name: str, x) -> int | None:
        if x is None:
            return None
        try:
            np.copyto(self.flags[name], x, casting="unsafe")
        except ValueError:
            raise InputError(f"{name}: expected {self.R} flags (one per run), got shape {np.shape(x)}") from None
        return self.addr[name]

    def put_rewards(self, x) -> int:
        try:
            np.copyto(self.rewards, x, casting="unsafe")
        except ValueError:
            raise InputError(f"rewards: expected {self.R} values (one per run), got shape {np.shape(x)}") from None
        return self.addr["rewards"]


class _TabularKernel(_Kernel):
    def __init__(self, lib, ctl) -> None:
        super().__init__(lib, ctl)
        t = ctl.tiling
        low, scale, last, stride = t._arrays
        _check_arrays(ctl, ("_keys", "_k", "_prev", "_has_prev", "_pending", "_started", "_s", "_a"))
        self.agent_of_nozzle = np.ascontiguousarray(ctl.agent_of_nozzle, dtype=np.int64)
        self.c = _Tabular(L=ctypes.addressof(self.c_learners), obs_width=6, n_pos=len(ctl._pos),
                          n_axes=len(t.sizes), keys=_addr(ctl._keys), k=_addr(ctl._k), prev=_addr(ctl._prev),
                          has_prev=_addr(ctl._has_prev), pending=_addr(ctl._pending), started=_addr(ctl._started),
                          s=_addr(ctl._s), a=_addr(ctl._a), n_nozzles=ctl.n_nozzles,
                          agent_of_nozzle=_addr(self.agent_of_nozzle))
        for j, p in enumerate(ctl._pos):
            self.c.pos[j] = p
        for j in range(len(t.sizes)):
            self.c.low[j], self.c.scale[j], self.c.last[j], self.c.stride[j] = low[j], scale[j], last[j], stride[j]
        self._ref = ctypes.addressof(self.c)
        self.inputs = _Inputs(ctl.n_runs, 6, float)
        self._act, self._learn = lib.lib.airjet_tabular_act, lib.lib.airjet_tabular_learn


class _OptionsKernel(_Kernel):
    what = "detectors"

    def __init__(self, lib, ctl) -> None:
        super().__init__(lib, ctl)
        _check_arrays(ctl, ("_keys", "_k", "_started", "_o", "_a", "held", "option", "s_bar", "a_bar", "r_bar",
                            "g_bar"))
        self.view = np.ascontiguousarray(ctl.view, dtype=np.int64)
        if self.view.ndim != 2 or self.view.shape[1] != 5:
            raise NativeError(f"OptionsController.view: shape {self.view.shape}, the C step takes (M, 5)")
        self.c = _Options(L=ctypes.addressof(self.c_learners), on_change=int(ctl.decide == "on-change"),
                          n_detectors=ctl.n_detectors, view=_addr(self.view), keys=_addr(ctl._keys), k=_addr(ctl._k),
                          started=_addr(ctl._started), o=_addr(ctl._o), a=_addr(ctl._a), held=_addr(ctl.held),
                          option=_addr(ctl.option), s_bar=_addr(ctl.s_bar), a_bar=_addr(ctl.a_bar),
                          r_bar=_addr(ctl.r_bar), g_bar=_addr(ctl.g_bar),
                          counts=_addr(ctl._counts) if ctl.diagnostics else None)
        if ctl.diagnostics:
            _check_arrays(ctl, ("_counts",))
        self._ref = ctypes.addressof(self.c)
        self.inputs = _Inputs(ctl.n_runs, ctl.n_detectors, np.bool_)
        self._act, self._learn = lib.lib.airjet_options_act, lib.lib.airjet_options_learn


def supported(ctl, lib: NativeLibrary | None = None) -> str | None:
    """Why ``ctl`` cannot run on the C path (None: it can).

    A controller class says which C kernel steps it (its ``native_kernel``: ``"tabular"`` or ``"options"``) and
    which learners that kernel takes (``native_learners``; None: every learner with a C step); this module
    imports no controller class."""
    L = getattr(ctl, "learners", None)
    kernel = getattr(type(ctl), "native_kernel", None)
    if kernel not in _KERNELS:
        return f"{type(ctl).__name__} is not a learning controller of airjet_ctrl"
    cls = _learner_class(L)
    takes = getattr(type(ctl), "native_learners", None)
    if cls is None or (takes is not None and cls not in takes):
        return f"learner {type(L).__name__} has no C step in this controller"
    if L.n_actions + 2 > 16 or L.n_actions > 8:
        return f"{L.n_actions} actions: the C step takes at most 8"
    if kernel == "tabular" and lib is not None and L.n_agents > lib.max_agents:
        return f"{L.n_agents} agents: the C step takes at most {lib.max_agents} per run"
    return None


def attach(ctl, lib: NativeLibrary) -> None:
    """Put a learning controller on the C path (its ``act_batch`` and ``learn_batch`` then run in C).

    Raises :class:`NativeError` when the controller cannot (:func:`supported`).
    """
    why = supported(ctl, lib)
    if why is not None:
        raise NativeError(f"no C path: {why}")
    ctl._native = _KERNELS[type(ctl).native_kernel](lib, ctl)


#: the C kernels, by the name a controller class gives in its ``native_kernel``
_KERNELS = {"tabular": _TabularKernel, "options": _OptionsKernel}


def detach(ctl) -> None:
    """Put a controller back on the Python path (the reference)."""
    ctl._native = None
