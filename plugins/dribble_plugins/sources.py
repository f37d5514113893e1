"""Knowledge sources: linear controllers (MODEL.md, Knowledge sources).

    vx = k_rho * rho * (cos(gamma) if vx_cos_gamma else 1)
    vy = k_phi_y * phi
    vtheta = k_gamma * gamma + k_phi_theta * phi

rho in mm, angles in degrees; the learner clips the speeds to its action range and maps them to
the nearest action index. The spec is the named record :class:`LinearSpec`; the kernels reach
:func:`linear_speeds` through ``dribble.protocol.source_speeds``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba.extending import overload, register_jitable

from dribble import protocol
from dribble.config import PluginConfig, field, finite
from dribble.interfaces import Source
from dribble.registry import register


class LinearSpec(NamedTuple):
    """The gains of a linear source; ``vx_cos_gamma`` is 1.0 or 0.0."""

    k_rho: float
    vx_cos_gamma: float
    k_phi_y: float
    k_gamma: float
    k_phi_theta: float


NO_SOURCE = LinearSpec(0.0, 0.0, 0.0, 0.0, 0.0)  # the kernels' source when none is asked


@register_jitable
def linear_speeds(s, obs, out):
    c = math.cos(math.radians(obs[1])) if s.vx_cos_gamma > 0.0 else 1.0
    out[0] = s.k_rho * obs[0] * c
    out[1] = s.k_phi_y * obs[2]
    out[2] = s.k_gamma * obs[1] + s.k_phi_theta * obs[2]


@overload(protocol.source_speeds)
def _source_speeds(s, obs, out):
    if protocol.is_record(s, LinearSpec):
        return linear_speeds


@register_jitable
def sigmoid(x, m, d):
    """S(x; m, d) = 1 / (1 + exp(d (x - m))): falls from 1 to 0 around m when d > 0."""
    return 1.0 / (1.0 + math.exp(d * (x - m)))


@register_jitable
def alignment_speeds(obs, out):
    """RL-FLC's sigmoid alignment controller for vy and vtheta (Leottau et al. 2014); ``out[0]`` is left alone.

    vy = -S(rho; 650, 0.0085) phi; vtheta = gamma - 0.3 K phi with K = S(rho; 50, -0.062) below
    rho = 200 mm and S(rho; 500, 0.02) from there on (MODEL.md, RL-FLC baseline).
    """
    rho = obs[0]
    out[1] = -sigmoid(rho, 650.0, 0.0085) * obs[2]
    k = sigmoid(rho, 50.0, -0.062) if rho < 200.0 else sigmoid(rho, 500.0, 0.02)
    out[2] = obs[1] - 0.3 * k * obs[2]


@dataclass
class LinearSourceConfig(PluginConfig):
    name: str = "linear"
    k_rho: float = field(1.2, check=finite, doc="vx gain on rho (1/s)")
    vx_cos_gamma: bool = field(True, doc="multiply vx by cos(gamma)")
    k_phi_y: float = field(-1.0, check=finite, doc="vy gain on phi")
    k_gamma: float = field(1.0, check=finite, doc="vtheta gain on gamma")
    k_phi_theta: float = field(-0.3, check=finite, doc="vtheta gain on phi")


class LinearSource(Source):
    def __init__(self, cfg):
        super().__init__(cfg)
        c = cfg
        self.s = LinearSpec(float(c.k_rho), 1.0 if c.vx_cos_gamma else 0.0, float(c.k_phi_y), float(c.k_gamma),
                            float(c.k_phi_theta))

    def kernel_spec(self) -> LinearSpec:
        """The compiled kernels' record (``dribble.interfaces.has_kernel`` says whether it stands for this source)."""
        return self.s

    def speeds(self, obs):
        out = np.zeros(3)
        linear_speeds(self.s, obs, out)
        return out


@dataclass
class BestSourceConfig(LinearSourceConfig):
    name: str = "best"


@register("source", "best", BestSourceConfig)
class BestSource(LinearSource):
    """The hand-tuned controller the CoSh/NASh runs transfer from: vx = 1.2 rho cos(gamma), vy = -phi,
    vtheta = gamma - 0.3 phi."""

    default = True


@dataclass
class FastSourceConfig(LinearSourceConfig):
    name: str = "fast"
    k_rho: float = field(3.6, check=finite)
    vx_cos_gamma: bool = False
    k_phi_y: float = field(-10.0, check=finite)
    k_phi_theta: float = field(-0.4, check=finite)


@register("source", "fast", FastSourceConfig)
class FastSource(LinearSource):
    """Tuned for speed (shortest t_DP, most faults): vx = 3.6 rho, vy = -10 phi, vtheta = gamma - 0.4 phi."""


@dataclass
class SlowSourceConfig(LinearSourceConfig):
    # The paper never published these gains. The best source's with k_rho lowered from 1.2 to 1.0
    # reproduce Table 2's slow row under the test protocol (docs/sources.md, the search).
    name: str = "slow"
    k_rho: float = field(1.0, check=finite)


@register("source", "slow", SlowSourceConfig)
class SlowSource(LinearSource):
    """Tuned for ball control (fewest faults, longest t_DP): vx = 1.0 rho cos(gamma)."""
