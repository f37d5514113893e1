"""The top-level config: the one place its defaults and value domains are declared.

Hydra composes ``conf/config.yaml`` onto :class:`DribbleConfig`, so typos and wrong types fail at
composition; each field's ``check`` (``dribble.config.field``, as in the plugins' configs) is the
domain :func:`dribble.job_checks.check_top_level` holds the composed values to before a job starts. The
report's settings (``dribble.report.Settings``) take their defaults from here too.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Optional

from hydra.core.config_store import ConfigStore

from .config import field, finite, length, nonneg, nonneg_int, one_of, positive, positive_int

CONF_DIR = Path(__file__).resolve().parent / "conf"  # shipped in the package (and in its wheel)
ENGINES = ("auto", "fast", "reference")
TABLE2_ROWS = ("test", "learning")  # evaluate.table2_row: how a method's per-row Table 2 row is computed
TEST_RUNS = ("all", "best")  # evaluate.runs: which trained runs the test protocol runs on
BANDS = ("sd_bars", "ci", "sd")  # report.band
SMOOTHERS = ("rloess", "moving")  # report.smoother
CROSSINGS = ("after_peak", "first")  # fitness.crossing
MAX_SEED = 2**63 - 1  # the seed column of every table is int64


def _seed(v: Any) -> str | None:
    return nonneg_int(v) or (None if v <= MAX_SEED else f"an integer <= 2**63 - 1 = {MAX_SEED}")


def plain_name(v: Any) -> str | None:
    """A name that is one folder of a path (``experiment_name`` names the sweep's folder under outputs/)."""
    ok = isinstance(v, str) and v not in ("", ".", "..") and "/" not in v and "\\" not in v and v.isprintable()
    return None if ok else "a plain name (no / or \\, not . or ..): the sweep's folder under outputs/multirun/"


def _finite_list(v: Any) -> str | None:
    return None if isinstance(v, list) and all(finite(x) is None for x in v) else "a list of finite numbers"


def _test_simulator(v: Any) -> str | None:
    from . import registry

    known = registry.names("simulator")
    return None if v is None or v in known else f"null or a registered simulator (one of {', '.join(known)})"


@dataclass
class EvaluateConfig:
    """The paper's test protocol (MODEL.md, Measures) for the trained runs of a job. Every field is
    checked whether or not the protocol is ``enabled``: a wrong value fails now, not in the job that
    turns it on."""

    enabled: bool = False
    # which trained runs are tested: all (each run right after it trains, on its own test streams, so that
    # the report can show the spread of the paper's best-of-5 procedure) or best (only the best run by the
    # paper's rule, the final-window reward sum: the one Table 2 row). A job that trains nothing (a source,
    # evaluate.policy) tests once, as run 0, either way.
    runs: str = field("all", check=one_of(*TEST_RUNS))
    episodes: int = field(100, check=positive_int)
    noise: float = field(0.15, check=nonneg)
    beta_kappa: float = field(23.965858, check=nonneg)  # beta decays with E = 8 over the test episodes
    beta_offset: int = 1
    # Table 2: mean and SD over these test episodes (1 <= first <= last <= episodes: check_window)
    window: List[int] = field(check=length(2, positive_int), factory=lambda: [70, 100])
    # test on another registered simulator (the job's shared task values), e.g. physics: policies learned on kinematic
    simulator: Optional[str] = field(None, check=_test_simulator)
    # How this method's row of the per-row Table 2 is computed, as the authors made it: test (the test
    # protocol above) or learning (the best run's mean over its final training window, each SD the
    # mean over runs of each run's SD there: the committed file of Table 2's CoSh row); table2.md shows both.
    table2_row: str = field("test", check=one_of(*TABLE2_ROWS))
    # a policy file (a job's policies/run_R.npz, or one written by dribble-import from the authors' .mat
    # tables) tested instead of training: the job trains nothing and runs the test protocol on it, as
    # run 0; it must be of the job's learner and layout
    policy: Optional[str] = None

    @staticmethod
    def check_window(window: list[int], episodes: int) -> str | None:
        """What ``window`` must be for ``episodes`` test episodes (None: it is)."""
        return None if window[0] <= window[1] <= episodes else f"[first, last] with 1 <= first <= last <= {episodes}"


def _t_max(v: Any) -> str | None:
    if v == "compared":
        return None
    return positive(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else "'compared' or a positive number"


def _span(v: Any) -> str | None:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and (0 < v < 1 or (v >= 1 and float(v).is_integer()))
    return None if ok else "a fraction of the episodes in (0, 1) or a whole number of episodes"


@dataclass
class FitnessConfig:
    """The global fitness F (eq. 1) and its time to threshold (MODEL.md, Fitness and figures)."""

    # t_DP,max of the per-episode F column of the tables (seconds); the report's F uses t_max
    t_dp_max: float = field(100.0, check=positive)
    # the report's t_DP,max: compared (the largest smoothed mean t_DP over the configurations one figure or
    # claim compares, as the authors) or a number of seconds
    t_max: Any = field("compared", check=_t_max)
    # after_peak: the first episode at or after the curve's highest F with F <= threshold (the authors');
    # first: the first episode with F <= threshold
    crossing: str = field("after_peak", check=one_of(*CROSSINGS))
    # the paper's (judged); two more shown as information
    thresholds: List[float] = field(check=_finite_list, factory=lambda: [0.12, 0.20, 0.40])
    smooth: int = field(50, check=positive_int)  # moving-average window (episodes): report.smoother=moving, asymptote


@dataclass
class ReportConfig:
    """How a sweep's report draws its figures."""

    # the figures' spread: sd_bars (error bars of the SD over runs at 9 points, as the authors drew them),
    # ci (a band: the 95 % bootstrap CI of the mean over runs) or sd (a band of one SD over runs)
    band: str = field("sd_bars", check=one_of(*BANDS))
    # the curves' smoother: rloess (MATLAB's smooth(y, span, 'rloess'), the authors') or moving
    # (a trailing moving average of fitness.smooth episodes)
    smoother: str = field("rloess", check=one_of(*SMOOTHERS))
    span: float = field(0.05, check=_span)  # rloess: the fraction of the episodes in each window (or a count)


@dataclass
class ObjectiveConfig:
    """What a job returns to a sweeper such as Optuna (``hydra/sweeper=optuna_study``); lower is better;
    null: its record."""

    name: Optional[str] = None  # null | table2_row (distance of the test row from `row`) | fitness (final-window F)
    row: str = "Slow source"  # the Table 2 row of table2_row


@dataclass
class CollectConfig:
    """What a sweep's collection writes besides its parquet table, Table 2, the figures and the summary."""

    csv: bool = False  # also episodes.csv, the collected table as text (slow and large: 800 MB at 100 runs)


@dataclass
class DribbleConfig:
    simulator: Any = None
    learner: Any = None
    q_init: Any = None
    transfer: Any = None
    source: Any = None
    seed: int = field(0, check=_seed)  # runs r = 0..runs-1 draw from SeedSequence([seed, r])
    runs: int = field(5, check=positive_int)  # runs per configuration (the profile sets the paper's 5 or 10)
    # the job runs the shard-th of `shards` contiguous slices of runs 0..runs-1 (dribble.replicates); in a
    # sweep, shards=N makes N jobs of every configuration (shard=0..N-1), pooled again by the collection
    shards: int = field(1, check=positive_int)
    shard: int = field(0, check=nonneg_int)
    # auto: compiled when every plugin has a kernel; fast; reference
    engine: str = field("auto", check=one_of(*ENGINES))
    chunk: int = field(100, check=positive_int)  # episodes per compiled call; progress is reported between chunks
    label: Optional[str] = None  # method name in tables and figures; null derives it ("DL zeros", "NASh optimistic")
    profile_name: str = "original"
    experiment_name: str = field("default", check=plain_name)  # names the sweep's folder: outputs/multirun/NAME/
    # trained runs, reused by later jobs and commands (null: off)
    store: Optional[str] = "${hydra:runtime.cwd}/outputs/store"
    resume: bool = True  # skip jobs (and stored runs) that are complete
    figures: bool = True
    evaluate: EvaluateConfig = field(factory=EvaluateConfig)
    fitness: FitnessConfig = field(factory=FitnessConfig)
    report: ReportConfig = field(factory=ReportConfig)
    collect: CollectConfig = field(factory=CollectConfig)
    logger: Any = None  # the logger group: csv (default) | tensorboard | mlflow | wandb (dribble.loggers)
    objective: ObjectiveConfig = field(factory=ObjectiveConfig)


def store_schema() -> None:
    ConfigStore.instance().store(name="dribble_schema", node=DribbleConfig, provider="dribble")
