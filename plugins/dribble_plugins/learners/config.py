"""The config of the SARSA(lambda) learners: action and state grids, the update's parameters."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dribble.config import (ConfigError, Grid, LearnerConfig, field, nonneg, one_of, positive, unit_closed,
                            unit_open_closed)


@dataclass
class ActionGrids:
    vx: Grid = field(factory=lambda: Grid(0.0, 100.0, 17), doc="vx actions (mm/s)")
    vy: Grid = field(factory=lambda: Grid(-40.0, 40.0, 17), doc="vy actions (mm/s)")
    vtheta: Grid = field(factory=lambda: Grid(-40.0, 40.0, 17), doc="vtheta actions (deg/s)")

    def speeds(self) -> list[np.ndarray]:
        """Each grid's speeds, vx, vy, vtheta (``Learner.action_grids``)."""
        return [np.linspace(g.min, g.max, g.n) for g in (self.vx, self.vy, self.vtheta)]


@dataclass
class StateGrids:
    rho: Grid = field(factory=lambda: Grid(0.0, 600.0, 13), doc="rho cells or centres (mm)")
    gamma: Grid = field(factory=lambda: Grid(-30.0, 30.0, 7), doc="gamma cells or centres (deg)")
    phi: Grid = field(factory=lambda: Grid(-30.0, 30.0, 7), doc="phi cells or centres (deg)")


def _positive_int(v) -> str | None:
    return None if isinstance(v, int) and not isinstance(v, bool) and v > 0 else "an integer > 0"


@dataclass
class SarsaConfig(LearnerConfig):
    """The SARSA(lambda) learners' fields (decentralized, RL-FLC, source-only, centralized): each means
    the same for all of them."""

    alpha: float = field(0.5, check=unit_open_closed, doc="learning rate")
    gamma: float = field(1.0, check=unit_closed, doc="discount")
    lam: float = field(0.9, check=unit_closed, doc="trace decay lambda")
    # The original keeps every trace (dense, never dropped). Below 1e-10 what a trace can still add,
    # 1e-10 * alpha * |delta| / (1 - gamma * lambda) at most, changes nothing measurable (1e-13 gives the
    # same curves); the earlier 1e-4 did: DL's late %t_FS 21.8 against 16.7 on 100 runs (README).
    trace_cutoff: float = field(1e-10, check=nonneg, doc="traces below this are dropped (both paths)")
    # lazy (the default) defers each trace's share of the updates to a running sum, read when its Q value
    # is (sarsa.py): a step's cost no longer grows with the number of live traces; eager is the update as
    # written. Same algorithm, other roundings: in the original profile the episodes are identical, in the
    # paper profile an exact tie between two actions can break the other way (README, "Speed").
    trace_update: str = field("lazy", check=one_of("eager", "lazy"),
                              doc="eager: every live trace updates W each step; lazy: deferred to a running sum")
    reset_traces: bool = field(False, doc="clear traces at each episode start (textbook); the original keeps them")
    bootstrap_terminal: bool = field(True, doc="bootstrap on the terminal state, as the original; false: textbook")
    features: str = field("onehot", check=one_of("onehot", "rbf"))
    state: StateGrids = field(factory=StateGrids)
    rbf_sigma: float = field(0.5, check=positive, doc="RBF width in grid spacings")
    rbf_neighbours: int = field(3, check=_positive_int, doc="RBF centres kept per dimension (>= grid size: dense)")
    actions: ActionGrids = field(factory=ActionGrids)

    def check(self, prefix: str) -> None:
        if self.features == "rbf" and self.rbf_neighbours < 2:
            raise ConfigError(f"{prefix}.rbf_neighbours", self.rbf_neighbours, "at least 2 with rbf features")
