"""Counter-based randomness: every draw is a pure function of where it is made.

A run's result must not depend on the batch it ran in, its slot, the batch size, the
number of processes or the executor.  So no draw comes from a shared sequential
generator: each is the hash of a 64-bit *key* and a *counter*.

* An episode's key hashes the words that name it, ``episode_key(seed, run, episode)``
  (the callers decide the words: ``airjet train`` uses (seed, episode), table 1
  (seed, run, episode)).
* :func:`period_uniforms` gives the uniform variates of one decision: a pure function of
  (episode key, period, index), where index counts the variates of the period (agent i's
  variates are i * width ... i * width + width - 1).  A batch of runs draws all of them
  in one vectorized call; one run alone draws exactly the same numbers.
* :class:`CounterStream` is a Generator-like sequence of variates of one key (the task's
  start draw, the failure seed, and any user controller that wants a ``random()``): the
  n-th variate is a pure function of (key, n).

The hash is the SplitMix64 finalizer (Steele, Lea and Flood, "Fast splittable
pseudorandom number generators", OOPSLA 2014), which passes BigCrush as a counter-based
generator; a variate is the top 53 bits of a hash, divided by 2^53, in [0, 1[.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError

__all__ = ["episode_key", "mix64", "period_uniforms", "agent_uniforms", "CounterStream", "key_of", "MAX_SEED"]

#: the largest seed a command takes: numpy's SeedSequence takes any non-negative integer; 2^63 - 1 keeps seeds
#: portable (a signed 64-bit integer in every file format that stores them)
MAX_SEED = 2**63 - 1

_M64 = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15
_C1, _C2 = 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
#: domain constants keep the streams of one key apart: period variates, stream variates
_DOMAIN_PERIOD, _DOMAIN_STREAM = 0x5D1C0A7E31A5F00D, 0x2B7E151628AED2A6
_TO_UNIT = 1.0 / (1 << 53)


def _mix_int(z: int) -> int:
    """SplitMix64's finalizer on a Python int (mod 2^64)."""
    z = (z + _GOLDEN) & _M64
    z = ((z ^ (z >> 30)) * _C1) & _M64
    z = ((z ^ (z >> 27)) * _C2) & _M64
    return z ^ (z >> 31)


_U = {k: np.uint64(v) for k, v in (("g", _GOLDEN), ("c1", _C1), ("c2", _C2), (30, 30), (27, 27), (31, 31),
                                   (11, 11))}


def mix64(z: np.ndarray) -> np.ndarray:
    """SplitMix64's finalizer, elementwise on a uint64 array (wrapping arithmetic)."""
    z = z + _U["g"]
    z ^= z >> _U[30]
    z *= _U["c1"]
    z ^= z >> _U[27]
    z *= _U["c2"]
    z ^= z >> _U[31]
    return z


def episode_key(*words: int) -> int:
    """The 64-bit key of an episode named by non-negative integer words, e.g. (seed, run, episode).

    >>> episode_key(1, 0) == episode_key(1, 0) != episode_key(0, 1)
    True
    """
    if not words:
        raise InputError("episode_key: expected at least one integer word")
    h = 0x243F6A8885A308D3
    for w in words:
        if isinstance(w, bool) or not isinstance(w, (int, np.integer)) or w < 0:
            raise InputError(f"episode_key: word {w!r}: expected a non-negative integer")
        h = _mix_int(h ^ _mix_int(int(w) & _M64) ^ (int(w) >> 64))
    return h


def period_uniforms(keys: np.ndarray, periods: np.ndarray, n: int) -> np.ndarray:
    """The ``n`` uniform variates in [0, 1[ of period ``periods[r]`` of the episode of key ``keys[r]``.

    Parameters
    ----------
    keys : ndarray of uint64, shape (R,)
        Episode keys (:func:`episode_key`).
    periods : ndarray of int, shape (R,)
        Period index within each episode (0 at its first decision).
    n : int
        Variates per run.

    Returns
    -------
    ndarray of float64, shape (R, n)
        Row r depends on (keys[r], periods[r]) only.
    """
    return _variates(_heads(keys, periods)[:, None], np.arange(n, dtype=np.uint64))


def agent_uniforms(keys: np.ndarray, periods: np.ndarray, agents: np.ndarray | None, n_agents: int,
                   width: int) -> np.ndarray:
    """The ``width`` variates of some agents of a batch: rows ``agents`` of
    ``period_uniforms(keys, periods, n_agents * width).reshape(-1, width)``, computed for those rows only.

    ``agents`` are flat indices run * n_agents + agent (None: every agent of every run).
    """
    if agents is None:
        return period_uniforms(keys, periods, n_agents * width).reshape(-1, width)
    heads = _heads(keys, periods)
    agents = np.asarray(agents, dtype=np.int64)
    run, agent = np.divmod(agents, n_agents)
    # (index + 1) * golden of variate j of agent i, i * width + j: agent * (width golden) + (j + 1) golden
    # (uint64 array arithmetic wraps silently: no errstate needed, unlike numpy scalars)
    offset = agent.astype(np.uint64) * np.uint64((width * _GOLDEN) & _M64)
    return _finish((heads[run] + offset)[:, None] + _column_offsets(width))


_OFFSETS: dict[int, np.ndarray] = {}


def _column_offsets(width: int) -> np.ndarray:
    if width not in _OFFSETS:
        with np.errstate(over="ignore"):
            _OFFSETS[width] = np.arange(1, width + 1, dtype=np.uint64) * np.uint64(_GOLDEN)
    return _OFFSETS[width]


def _finish(z: np.ndarray) -> np.ndarray:
    """Variates in [0, 1[ from the counters' sums z = head + (index + 1) golden (an array: wrapping, no warning)."""
    z = mix64(z)
    z >>= _U[11]
    u = z.astype(np.float64)
    u *= _TO_UNIT
    return u


def _heads(keys, periods) -> np.ndarray:
    """mix64(key ^ mix64(period ^ domain)) of each run (in Python integers for a few runs: the same bits, faster)."""
    if len(keys) <= 4:
        return np.array([_mix_int(int(k) ^ _mix_int(int(p) ^ _DOMAIN_PERIOD)) for k, p in zip(keys, periods)],
                        dtype=np.uint64)
    keys = np.asarray(keys, dtype=np.uint64)
    periods = np.asarray(periods).astype(np.uint64)
    with np.errstate(over="ignore"):
        return mix64(keys ^ mix64(periods ^ np.uint64(_DOMAIN_PERIOD)))


def _variates(heads: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Variate ``index`` (0-based) of each head, broadcast: top 53 bits of mix64(head + (index + 1) golden) / 2^53."""
    with np.errstate(over="ignore"):
        return _finish(heads + (index + np.uint64(1)) * np.uint64(_GOLDEN))


class CounterStream:
    """A Generator-like source whose n-th variate is a pure function of (key, n).

    It has the three methods of :class:`numpy.random.Generator` the project's tasks and
    controllers use (``random``, ``uniform``, ``integers``).  ``key`` is the episode key;
    built-in controllers draw their per-period variates from it with
    :func:`period_uniforms`, so their draws do not depend on the order of calls.
    """

    def __init__(self, key: int) -> None:
        if isinstance(key, bool) or not isinstance(key, (int, np.integer)) or not 0 <= int(key) <= _M64:
            raise InputError(f"CounterStream: key {key!r}: expected an integer in [0, 2^64)")
        self.key = int(key)
        self._base = _mix_int(self.key ^ _DOMAIN_STREAM)
        self._n = 0

    def random(self, size=None):
        """Uniform variates in [0, 1[ (a float for ``size=None``, else an array of that shape)."""
        if size is None:  # one variate: the same bits in Python integers (no numpy call: an episode's start)
            self._n += 1
            return (_mix_int((self._base + self._n * _GOLDEN) & _M64) >> 11) * _TO_UNIT
        count = int(np.prod(size))
        idx = np.arange(self._n + 1, self._n + 1 + count, dtype=np.uint64)
        self._n += count
        with np.errstate(over="ignore"):
            z = mix64(np.uint64(self._base) + idx * np.uint64(_GOLDEN))
        u = (z >> np.uint64(11)).astype(np.float64) * _TO_UNIT
        return float(u[0]) if size is None else u.reshape(size)

    def uniform(self, low: float = 0.0, high: float = 1.0, size=None):
        """Uniform variates in [low, high[."""
        u = self.random(size)
        return low + (high - low) * u

    def integers(self, low: int, high: int | None = None, size=None):
        """Integers uniform in [low, high[ (``integers(n)``: in [0, n[)."""
        if high is None:
            low, high = 0, low
        if high <= low:
            raise InputError(f"integers: high {high} must exceed low {low}")
        u = self.random(size)
        v = low + np.floor(u * (high - low)).astype(np.int64)
        return int(v) if size is None else v


def key_of(rng) -> int:
    """The episode key a controller's ``reset(rng)`` starts from.

    A :class:`CounterStream` gives its key; a numpy Generator (callers that hold one) gives
    a key drawn from it; None gives 0.
    """
    if rng is None:
        return 0
    if isinstance(rng, CounterStream):
        return rng.key
    if isinstance(rng, np.random.Generator):
        return int(rng.integers(0, 2**63))
    raise InputError(f"reset: rng = {rng!r}: expected a CounterStream, a numpy Generator or None")
