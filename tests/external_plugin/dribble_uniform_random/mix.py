"""``transfer=mix``: the source's action with probability share * beta, else eps-greedy; compiled.

A transfer with a kernel, from outside dribble: its record (:class:`MixSpec`), its choice written
once as a ``register_jitable`` function (plain Python on the reference path, compiled inline in
the built-in learners' kernels) and its overload of ``dribble.protocol.transfer_select`` for that
record. ``kernel_spec()`` hands the record to the kernels.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from numba.extending import overload, register_jitable

from dribble import protocol
from dribble.config import PluginConfig, field, unit_closed
from dribble.interfaces import Transfer
from dribble.registry import register
from dribble_plugins.selection import eps_greedy


class MixSpec(NamedTuple):
    share: float


@register_jitable
def mix_select(t, q, n, src, eps, beta, first, rng):
    if not first and rng.random() < t.share * beta:
        return src
    return eps_greedy(q, n, eps, rng)  # ties to the lowest index, as the built-ins


@overload(protocol.transfer_select)
def _mix_select(t, q, n, src, eps, beta, first, rng):
    if protocol.is_record(t, MixSpec):
        return mix_select


@dataclass
class MixConfig(PluginConfig):
    name: str = "mix"
    share: float = field(0.5, check=unit_closed, doc="probability of the source's action is share * beta")


@register("transfer", "mix", MixConfig)
class Mix(Transfer):
    """The source's action with probability share * beta, else eps-greedy on the own Q."""

    def kernel_spec(self) -> MixSpec:
        return MixSpec(float(self.cfg.share))

    def select(self, q, src, eps, beta, first, rng):
        return mix_select(self.kernel_spec(), q, len(q), src, eps, beta, first, rng)
