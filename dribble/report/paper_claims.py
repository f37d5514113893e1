"""The claims of the paper's section 6 as hypotheses: each one registered definition (:mod:`.claim_registry`)
with a declared statistic, test and tolerance, judged in the order they are registered.

The definitions live by topic, and importing a topic registers its claims. :data:`TOPICS` is imported in
its order here, which is the order of summary.md and claims.csv (``dribble.report`` imports this module
first, so importing one topic directly does not change it).
"""
from __future__ import annotations

from importlib import import_module

import pandas as pd

from .claim_registry import ClaimInputs, evaluate_claims
from .claim_tables import claims_frame, claims_markdown
from .claim_tolerances import ASYMPTOTE_SLACK, RATIO_FACTOR, SPEEDUP_POINTS
from .configuration import Configuration
from .fitness import Fitness
from .settings import Settings
from .verdicts import (BY_CONSTRUCTION, CONTRADICTED, EPISODES, INFORMATION, NOT_CHECKED, REPRODUCED, RUNS,
                       UNDECIDED, Claim, Comparison)

TOPICS = ("claims_learning",    # DL's asymptote, the Q initializations
          "claims_threshold",   # the time to threshold and its ratios (Figure 5)
          "claims_table2",      # Table 2: NASh's shorter t_DP, NASh's speed over runs, D-RL against RL-FLC, sources
          "claims_transfer")    # the source's quality (experiment iv), the mean rewards (Figure 5)
for _topic in TOPICS:
    import_module(f".{_topic}", __package__)

__all__ = ["ASYMPTOTE_SLACK", "BY_CONSTRUCTION", "CONTRADICTED", "EPISODES", "INFORMATION", "NOT_CHECKED",
           "RATIO_FACTOR", "REPRODUCED", "RUNS", "SPEEDUP_POINTS", "TOPICS", "UNDECIDED", "Claim", "Comparison",
           "claims", "claims_frame", "claims_markdown"]


def claims(configs: dict[str, Configuration], table: pd.DataFrame, training: pd.DataFrame, settings: Settings,
           fit: Fitness | None = None) -> list[Claim]:
    """Every registered claim as a hypothesis on run-level values (for Table 2's claims, on the distribution
    of the paper's best-of-5 procedure over our runs, or with N <= 5 on the test episodes of each best run;
    for the time to threshold, on the mean curves of ``fit``, the F of Figure 5's comparison), with its
    verdict, in registration order."""
    return evaluate_claims(ClaimInputs(configs, table, training, settings, fit))
