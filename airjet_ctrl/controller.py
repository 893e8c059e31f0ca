"""The one interface every AirJet controller implements, and the observation it receives.

A controller is stepped once per sample period T (the FMU's default step, 0.01 s) by a master (``co_sim`` in
simulation, a hardware loop on a real device)::

    controller.reset(rng)                      # start of an episode (rng: a CounterStream)
    valves = controller.act(obs)               # -> one command in {-1, 0, 1} per nozzle
    ...                                        # the plant advances one period
    controller.learn(reward, next_obs, terminated, truncated)   # learning controllers only

Observations are plain numpy arrays.  The broadcast observation (a camera over the
surface, the paper's section 4) has the fields below, in the paper's units.  The local
observation of fully decentralized controllers (section 5) is the array of detector bits.

==========  =====  =======  ===============================================
field       index  unit     meaning
==========  =====  =======  ===============================================
``x``       0      mm       x of the object's centre G (east)
``y``       1      mm       y of the object's centre G (north)
``theta``   2      rad      orientation of the object
``vx``      3      mm/s     x-speed of G
``vy``      4      mm/s     y-speed of G
``omega``   5      rad/s    angular speed
==========  =====  =======  ===============================================
"""

from __future__ import annotations

import abc

import numpy as np

from .errors import InputError
from .randomness import key_of

__all__ = ["Controller", "BatchController", "OBS_X", "OBS_Y", "OBS_THETA", "OBS_VX", "OBS_VY", "OBS_OMEGA",
           "OBS_FIELDS",
           "VALVE_DTYPE", "VALVE_COMMANDS", "N_ACTIONS", "CLOSED_ACTION", "COMMAND_DELAYS", "valves_of_actions",
           "actions_of_valves"]

OBS_X, OBS_Y, OBS_THETA, OBS_VX, OBS_VY, OBS_OMEGA = range(6)
OBS_FIELDS = ("x", "y", "theta", "vx", "vy", "omega")
#: dtype of valve command arrays
VALVE_DTYPE = np.int8
#: The action coding every learner, policy file, environment and exported table uses: action
#: index ``a`` in 0, 1, 2 commands valve ``VALVE_COMMANDS[a]`` = -1 (blow towards -axis),
#: 0 (closed), +1 (blow towards +axis); the command is the FMU's ``valve[i]`` input.
VALVE_COMMANDS = np.array([-1, 0, 1], dtype=VALVE_DTYPE)
#: number of actions of one nozzle's agent, ``|A_i|`` (the paper's section 4.5)
N_ACTIONS = len(VALVE_COMMANDS)
#: action index of the closed valve (the fixed policy of a non-controlled observation, section 5.2)
CLOSED_ACTION = int(np.flatnonzero(VALVE_COMMANDS == 0)[0])
#: the command timings a loop may run, in periods between a sample and the command's action: 0 (AirJet's loop), 1
#: (a Jacobi FMI master, a real cell's computation time), 2 (a broadcast reward one period late: the learning cells'
#: SSP with its reward FMU).  Typed here only: the masters take their sets from it (co_sim.core.master), and a
#: policy file or checkpoint that records another is refused
COMMAND_DELAYS = (0, 1, 2)


def valves_of_actions(actions: np.ndarray) -> np.ndarray:
    """Valve commands (int8, in {-1, 0, 1}) of action indices in {0, 1, 2}.

    >>> valves_of_actions(np.array([0, 1, 2, 1]))
    array([-1,  0,  1,  0], dtype=int8)
    """
    return VALVE_COMMANDS[actions]


def actions_of_valves(valves: np.ndarray) -> np.ndarray:
    """Action indices (int64, in {0, 1, 2}) of valve commands in {-1, 0, 1}: the inverse of :func:`valves_of_actions`.

    >>> actions_of_valves(np.array([-1, 0, 1], dtype=np.int8))
    array([0, 1, 2])
    """
    valves = np.asarray(valves)
    if not np.isin(valves, VALVE_COMMANDS).all():
        raise InputError(f"valves: expected commands in {{-1, 0, 1}}, got {np.unique(valves).tolist()}")
    return np.searchsorted(VALVE_COMMANDS, valves).astype(np.int64)


class Controller(abc.ABC):
    """Base class of all controllers.

    Attributes
    ----------
    n_nozzles : int
        Length of the valve-command array :meth:`act` returns.
    observation : str
        ``"state"`` for the broadcast observation (array of shape (6,), fields above) or
        ``"detectors"`` for the local detector bits (bool array of shape (D,)).
    """

    n_nozzles: int
    observation: str = "state"

    def reset(self, rng=None) -> None:
        """Start an episode.  ``rng`` is the only source of randomness a controller may use.

        The master passes a :class:`~airjet_ctrl.randomness.CounterStream` (``random``,
        ``uniform``, ``integers`` as a numpy Generator; its ``key`` names the episode), or a
        numpy Generator.
        """

    @abc.abstractmethod
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Valve commands for the coming period: an int8 array of shape (n_nozzles,) in {-1, 0, 1}."""

    def learn(self, reward: float, next_obs: np.ndarray, terminated: bool, truncated: bool) -> None:
        """Learning hook, called after each period with its reward (no-op for fixed controllers).

        ``terminated``: the episode reached a terminal state of the task (no bootstrapping);
        ``truncated``: it was cut by the time limit (bootstrapping from ``next_obs`` is right).
        """


class BatchController(Controller):
    """A controller of R runs at once (``n_runs``): the learners of a batch, stepped on (R, ...) arrays.

    Subclasses implement :meth:`reset_runs`, :meth:`act_batch` and :meth:`learn_batch`; the
    one-run interface (:meth:`reset`, :meth:`act`, :meth:`learn`) is their R = 1 case, here.
    """

    n_runs: int = 1
    _native = None  #: the C step of the period (airjet_ctrl.native.attach), or None: the Python path

    @property
    def path(self) -> str:
        """Where the period runs: ``"c"`` (:mod:`airjet_ctrl.native`) or ``"python"`` (the reference)."""
        return "python" if self._native is None else "c"

    # a copy (copy.deepcopy, pickle) gets a C step of its own: the original's points at the original's arrays
    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        native = state.pop("_native", None)
        state["_native_library"] = None if native is None else str(native.lib.path)
        return state

    def __setstate__(self, state: dict) -> None:
        library = state.pop("_native_library", None)
        self.__dict__.update(state)
        if library is not None:
            from .native import NativeLibrary, attach

            attach(self, NativeLibrary(library))

    def reset(self, rng=None) -> None:
        """Start an episode of every run; ``rng`` (a :class:`~airjet_ctrl.randomness.CounterStream`) gives its key."""
        self.reset_runs(np.arange(self.n_runs), key_of(rng))

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.act_batch(np.asarray(obs)[None])[0]

    def learn(self, reward: float, next_obs: np.ndarray, terminated: bool, truncated: bool) -> None:
        self.learn_batch(np.array([reward], dtype=float), np.asarray(next_obs)[None], np.array([terminated]),
                         np.array([truncated]))

    @abc.abstractmethod
    def reset_runs(self, runs: np.ndarray, keys: np.ndarray) -> None:
        """Start a new episode of the given runs (indices), with their episode keys (uint64)."""

    @abc.abstractmethod
    def act_batch(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """Valve commands (R, M) from the runs' observations (R, ...); ``active`` (R,) bool: the runs that step."""

    @abc.abstractmethod
    def learn_batch(self, rewards, next_obs, terminated, truncated, active: np.ndarray | None = None) -> None:
        """Learn every (active) run's transition: rewards (R,), next observations (R, ...), flags (R,)."""
