"""The top-level config schema: typos and wrong types fail when Hydra composes the config."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from hydra.core.config_store import ConfigStore


@dataclass
class EvaluateConfig:
    """The paper's test protocol (MODEL.md, Measures) for the best run of a job."""

    enabled: bool = False
    episodes: int = 100
    noise: float = 0.15
    beta_kappa: float = 23.965858  # beta still decays with E = 8 over the test episodes
    beta_offset: int = 1
    window: List[int] = field(default_factory=lambda: [70, 100])  # Table 2: mean and SD over these episodes
    simulator: Optional[str] = None  # test on another registered simulator (the job's shared task values), e.g. physics
    # How this method's row of the per-row Table 2 is computed, as the authors made it: test (the test
    # protocol above) or learning (the best run's mean over its final training window, each SD the
    # mean over runs of each run's SD there: the committed file of Table 2's CoSh row).
    table2_row: str = "test"
    # a policy file (a job's policies/run_R.npz, or one written by dribble-import) tested instead of
    # training: the job trains nothing and runs the test protocol on it, as run 0; it must fit the learner
    policy: Optional[str] = None


@dataclass
class FitnessConfig:
    t_dp_max: float = 100.0  # t_DP,max of eq. (1), seconds
    thresholds: List[float] = field(default_factory=lambda: [0.12, 0.20, 0.40])  # the paper's and the calibrated one
    smooth: int = 50  # moving-average window (episodes) before the threshold test


@dataclass
class ReportConfig:
    """How a sweep's report draws its figures."""

    band: str = "ci"  # ci: the 95 % bootstrap CI of the mean over runs | sd: one SD over runs


@dataclass
class ObjectiveConfig:
    """What a job returns to a sweeper such as Optuna's (lower is better); null: its record."""

    name: Optional[str] = None  # null | table2_row (distance of the test row from `row`) | fitness (final F)
    row: str = "Slow source"  # the Table 2 row of table2_row


@dataclass
class DribbleConfig:
    simulator: Any = None
    learner: Any = None
    q_init: Any = None
    transfer: Any = None
    source: Any = None
    seed: int = 0
    runs: int = 5
    engine: str = "auto"  # auto | fast | reference
    chunk: int = 100  # episodes per compiled call (progress is reported between chunks)
    label: Optional[str] = None  # method name in tables and figures; derived from the plugins when null
    profile_name: str = "original"
    experiment_name: str = "default"
    store: Optional[str] = None  # trained runs shared between jobs and commands; null: none
    resume: bool = True  # skip jobs whose results are complete
    figures: bool = True
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)
    fitness: FitnessConfig = field(default_factory=FitnessConfig)
    report: ReportConfig = field(default_factory=ReportConfig)
    logger: Any = None  # the logger group: csv (default) | tensorboard | mlflow (dribble.loggers)
    objective: ObjectiveConfig = field(default_factory=ObjectiveConfig)


def store_schema() -> None:
    ConfigStore.instance().store(name="dribble_schema", node=DribbleConfig, provider="dribble")
