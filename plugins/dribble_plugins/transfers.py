"""Transfer plugins: ``none`` (eps-greedy), ``cosh`` (Control Sharing), ``nash`` (Nearby Action Sharing)."""
from __future__ import annotations

from dataclasses import dataclass

from dribble.config import PluginConfig, field, nonneg, one_of
from dribble.interfaces import Transfer
from dribble.registry import register

from . import selection as sel


class _SpecTransfer(Transfer):
    """A transfer whose choice is :func:`.selection.select` on its :class:`~.selection.TransferSpec`."""

    mode = sel.NONE

    def __init__(self, cfg):
        super().__init__(cfg)
        self.t = self._spec()

    def _spec(self) -> sel.TransferSpec:
        return sel.TransferSpec(self.mode, 0.0, 0, self._own_branch())

    def _own_branch(self) -> int:
        return sel.GAUSSIAN if getattr(self.cfg, "own_branch", "eps_greedy") == "gaussian" else sel.EPS_GREEDY

    def kernel_spec(self) -> sel.TransferSpec:
        """The compiled kernels' record (``dribble.interfaces.has_kernel`` says whether it stands for this transfer)."""
        return self.t

    def select(self, q, src, eps, beta, first, rng):
        return sel.select(self.t, q, len(q), src, eps, beta, first, rng)


@dataclass
class NoTransferConfig(PluginConfig):
    name: str = "none"


@register("transfer", "none", NoTransferConfig)
class NoTransfer(_SpecTransfer):
    """Plain eps-greedy on the agent's own Q: the decentralized learner from scratch (DL)."""

    label = ""  # no transfer: the learner alone (DL)
    uses_source = False
    mode = sel.NONE


OWN_BRANCHES = one_of("eps_greedy", "gaussian")


@dataclass
class CoShConfig(PluginConfig):
    name: str = "cosh"
    own_branch: str = field("eps_greedy", check=OWN_BRANCHES,
                            doc="eps_greedy: the original from commit 9616eb8 on (its CoSh runs); "
                                "gaussian: clip(round(greedy + beta N(0,1))), its code before (58ce140)")


@register("transfer", "cosh", CoShConfig)
class CoSh(_SpecTransfer):
    """Control Sharing: the source's action with probability beta, else the own branch (eps-greedy)."""

    label = "CoSh"
    mode = sel.COSH


@dataclass
class NAShConfig(PluginConfig):
    name: str = "nash"
    spread: float = field(2.0, check=nonneg, doc="rho: SD of the perturbation is spread * (1 - beta) bins")
    source_branch: str = field("perturb", check=one_of("perturb", "softmax"),
                               doc="perturb: clip(round(src + N(0, sd^2))); softmax: the paper's Gaussian weights")
    own_branch: str = field("gaussian", check=OWN_BRANCHES,
                            doc="gaussian: clip(round(greedy + beta N(0,1))) as the original; or eps-greedy")


@register("transfer", "nash", NAShConfig)
class NASh(_SpecTransfer):
    """Nearby Action Sharing: a Gaussian perturbation of the source's action with probability beta."""

    label = "NASh"
    mode = sel.NASH

    def _spec(self) -> sel.TransferSpec:
        c = self.cfg
        return sel.TransferSpec(self.mode, float(c.spread), sel.PERTURB if c.source_branch == "perturb" else sel.SOFTMAX,
                                self._own_branch())
