"""The results schema: every column of a job's episodes table, of a sweep's collected table and of
``jobs.csv``, with its dtype, its meaning and who fills it.

A job's ``episodes.parquet`` has one row per run, phase and episode: the job's identity (the same on
every row, so tables of many jobs concatenate without joins), the run's, then the episode's
measures. A collection puts ``job`` in front and adds one column per config value its jobs differ
in (a dotted key, ``learner.alpha``). Writers check their frames against this module before
writing (:func:`check`), and the report checks what it is given, so a column nobody declared is
an error where it is made, not a surprise where it is read.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Iterable

# who fills a column
IDENTITY = "identity"  # the job's config and plugins (the same on every row of a job)
RUN = "run"            # the run and phase the row belongs to
MEASURE = "measure"    # the episode's measures (dribble.measures.episode_measures)
COLLECT = "collect"    # the collection (dribble.collect)
SWEPT = "swept"        # a config value the sweep's jobs differ in, named by its dotted key
RECORD = "record"      # the job's record (job.json)


@dataclass(frozen=True)
class Column:
    name: str
    dtype: str  # int64, float64, text (a category in memory), category (a closed set), bool
    filled_by: str
    meaning: str


def _columns(*specs: tuple[str, str, str, str]) -> dict[str, Column]:
    return {name: Column(name, dtype, by, meaning) for name, dtype, by, meaning in specs}


IDENTITY_COLUMNS = _columns(
    ("method", "text", IDENTITY, "the method's name as the paper writes it (label=, or what the plugins say)"),
    ("experiment", "text", IDENTITY, "experiment_name"),
    ("profile", "text", IDENTITY, "profile_name: original (the authors' code) or paper (the paper's text)"),
    ("simulator", "text", IDENTITY, "the simulator that ran the row (evaluate.simulator for test rows)"),
    ("learner", "text", IDENTITY, "learner.name"),
    ("q_init", "text", IDENTITY, "q_init.name"),
    ("transfer", "text", IDENTITY, "transfer.name"),
    ("source", "text", IDENTITY, "source.name"),
    ("seed", "int64", IDENTITY, "seed: with the run, what every random stream of the run comes from"),
    ("table2_row", "text", IDENTITY, "evaluate.table2_row: how the per-row Table 2 makes this method's row"),
    ("trained_on", "text", IDENTITY, "the simulator the tested tables were trained on"),
)
RUN_COLUMNS = _columns(
    ("run", "int64", RUN, "the run, numbered from 0 (policies/run_R.npz)"),
    ("phase", "text", RUN, "train (learning episodes) or test (the test protocol on frozen tables)"),
    ("noise", "float64", RUN, "NOISE of the simulator that ran the row"),
)
MEASURE_COLUMNS = _columns(
    ("episode", "int64", MEASURE, "the episode, numbered from 1 within its run and phase"),
    ("t_dp", "float64", MEASURE, "t_DP: time to dribble the ball to the goal (s)"),
    ("pct_t_fs", "float64", MEASURE, "%t_FS: percentage of the episode's steps in a fault state"),
    ("reward_x", "float64", MEASURE, "agent x's mean reward per step"),
    ("reward_y", "float64", MEASURE, "agent y's mean reward per step"),
    ("reward_theta", "float64", MEASURE, "agent theta's mean reward per step"),
    ("fitness", "float64", MEASURE, "F of the episode (eq. 1, with fitness.t_dp_max)"),
    ("steps", "int64", MEASURE, "decision steps of the episode"),
    ("termination", "category", MEASURE, "why the episode ended (dribble.interfaces.TERMINATIONS)"),
)
EPISODE_COLUMNS = {**IDENTITY_COLUMNS, **RUN_COLUMNS, **MEASURE_COLUMNS}  # a job's table, in its order
FLOAT_MEASURES = tuple(c.name for c in MEASURE_COLUMNS.values() if c.dtype == "float64")  # what trackers log
CONFIGURATION = ("configuration", "int64", COLLECT,
                 "the configuration the job's runs belong to, from 0: jobs equal but for seed and shard share one "
                 "(dribble.replicates)")
SWEEP_COLUMNS = {**_columns(("job", "int64", COLLECT, "the job's number in the sweep (its folder)"), CONFIGURATION),
                 **EPISODE_COLUMNS}  # then one column per swept value
JOBS_COLUMNS = _columns(  # jobs.csv, one row per job folder; then one column per swept value
    ("job", "int64", COLLECT, "the job's number in the sweep"),
    ("dir", "text", COLLECT, "the job's folder, relative to the sweep's"),
    CONFIGURATION,
    ("status", "text", RECORD, "ok, failed or incomplete"),
    ("error", "text", RECORD, "why the job failed (empty when ok)"),
    ("method", "text", RECORD, "the method's name"),
    ("family", "text", RECORD, "the group of methods it is compared within (the learner's method_family)"),
    ("seconds", "float64", RECORD, "the job's wall time"),
    ("objective", "float64", RECORD, "the job's score for a sweeper (objective.name), lower is better"),
    ("pruned_after_runs", "float64", RECORD, "the runs after which the pruner of hydra/sweeper=optuna_study stopped the trial (empty: not pruned)"),
)
TABLES = {"episodes": EPISODE_COLUMNS, "sweep": SWEEP_COLUMNS, "jobs": JOBS_COLUMNS}
TEXT = tuple(c.name for c in EPISODE_COLUMNS.values() if c.dtype == "text")  # held as categories in memory
CATEGORIES = tuple(c.name for c in EPISODE_COLUMNS.values() if c.dtype == "category")  # closed sets


class SchemaError(ValueError):
    """A column the results schema does not declare, or one it declares missing."""


def is_swept(name: str) -> bool:
    """A column made for a config value a sweep's jobs differ in: its dotted key (``learner.alpha``)."""
    return "." in str(name)


@functools.lru_cache(maxsize=None)
def top_level_keys() -> frozenset[str]:
    """The config's own keys (``seed``, ``runs``, ...): a sweep over one adds its column to ``jobs.csv``."""
    import dataclasses

    from .schema import DribbleConfig

    return frozenset(f.name for f in dataclasses.fields(DribbleConfig))


def declared(name: str, table: str = "sweep") -> bool:
    """Whether ``table`` (episodes, sweep, jobs) has a column ``name``: declared here, or a swept config
    value (a dotted key, or one of the config's own keys)."""
    name = str(name)
    return name in TABLES[table] or (table != "episodes" and (is_swept(name) or name in top_level_keys()))


def check(columns: Iterable[str], table: str, complete: bool = False) -> None:
    """Refuse columns ``table`` does not declare (and, with ``complete``, declared ones missing)."""
    columns = [str(c) for c in columns]
    unknown = [c for c in columns if not declared(c, table)]
    if unknown:
        swept = "" if table == "episodes" else " or swept config keys"
        raise SchemaError(f"{table} table: column(s) {', '.join(unknown)} are not in the results schema "
                          f"(dribble.columns; expected {', '.join(TABLES[table])}{swept})")
    if complete:
        missing = [c for c in TABLES[table] if c not in columns and c != "objective"]
        if missing:
            raise SchemaError(f"{table} table: column(s) {', '.join(missing)} missing (dribble.columns declares them)")


def markdown() -> str:
    """The schema as the tables of docs/results.md's section on columns."""
    lines = []
    for table, columns in TABLES.items():
        lines += [f"### {table}", "", "| column | dtype | filled by | meaning |", "|---|---|---|---|"]
        lines += [f"| `{c.name}` | {c.dtype} | {c.filled_by} | {c.meaning} |" for c in columns.values()]
        if table != "episodes":
            lines.append(f"| `section.key`, `seed`, ... | as the config value | {SWEPT} | a config value the sweep's jobs "
                         "differ in, by its key |")
        lines.append("")
    return "\n".join(lines)
