"""The fully decentralized environment under PettingZoo's names: ``airjet_local_v0``.

    from co_sim.interop import airjet_local_v0
    env = airjet_local_v0.parallel_env(render_mode="rgb_array")   # the Parallel API
    aec = airjet_local_v0.env()                                    # the AEC API (parallel_to_aec)

:func:`raw_env` and :func:`parallel_env` are :class:`co_sim.interop.envs.AirJetLocalParallelEnv`; :func:`env` is its
AEC view through PettingZoo's ``parallel_to_aec``, as PettingZoo's own parallel environments give theirs.
"""

from __future__ import annotations

from pettingzoo.utils.conversions import parallel_to_aec

from .envs import AirJetLocalParallelEnv

__all__ = ["env", "parallel_env", "raw_env"]


def raw_env(**kwargs) -> AirJetLocalParallelEnv:
    """The environment itself (``task``, ``parameters``, ``render_mode``: :class:`AirJetLocalParallelEnv`'s)."""
    return AirJetLocalParallelEnv(**kwargs)


def parallel_env(**kwargs) -> AirJetLocalParallelEnv:
    """The Parallel API: every agent acts at once each period."""
    return raw_env(**kwargs)


def env(**kwargs):
    """The AEC API: the agents act in turn, the plant steps when the last one has (``parallel_to_aec``)."""
    return parallel_to_aec(raw_env(**kwargs))
