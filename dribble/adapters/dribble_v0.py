"""``dribble_v0``: the dribbling task made as PettingZoo's environments are (``pistonball_v6``).

    from dribble.adapters import dribble_v0
    env = dribble_v0.parallel_env(simulator_config={"noise": 0.05}, render_mode="rgb_array")
    aec = dribble_v0.env()  # the same, stepped one agent at a time (PettingZoo's AEC API)

The arguments are :class:`dribble.adapters.pettingzoo.DribbleParallelEnv`'s. The version in the name
changes whenever what an agent observes, does or is rewarded for changes, so results stay comparable.
"""
from __future__ import annotations

from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from .pettingzoo import DribbleParallelEnv


def parallel_env(**kwargs) -> DribbleParallelEnv:
    """The parallel environment: the three agents ``x``, ``y``, ``theta`` act at once."""
    return DribbleParallelEnv(**kwargs)


def env(**kwargs):
    """The AEC environment (the agents act in turn; the world steps when the last has acted), with
    PettingZoo's order-enforcing wrapper."""
    return parallel_to_aec(DribbleParallelEnv(**kwargs))


def raw_env(**kwargs):
    """:func:`env` without the order-enforcing wrapper."""
    return parallel_to_aec_wrapper(DribbleParallelEnv(**kwargs))
