"""The results schema (dribble.columns): what writers write and the report reads is declared there."""
from __future__ import annotations

import pandas as pd
import pytest

from dribble import columns
from dribble.job import Job
from dribble.job_table import CURVE_COLUMNS, LEARNING_COLUMNS, JobTable
from dribble.results import load_table


def test_a_jobs_table_has_the_declared_columns_in_order(compose_config, tmp_path):
    Job(compose_config("learner.episodes=5", "runs=1", "store=null", "figures=false", "evaluate.enabled=true",
                       "evaluate.episodes=3", "evaluate.window=[1,3]"), tmp_path).run()
    df = load_table(tmp_path / "episodes.parquet")
    assert list(df.columns) == list(columns.EPISODE_COLUMNS)
    for name, column in columns.EPISODE_COLUMNS.items():
        if column.dtype == "text":
            assert pd.api.types.is_string_dtype(df[name]), name
        elif column.dtype == "category":
            assert isinstance(df[name].dtype, pd.CategoricalDtype), name
        else:
            assert str(df[name].dtype) == column.dtype, name


def test_a_column_the_schema_does_not_declare_is_refused_where_it_is_written(compose_config, tmp_path):
    job = Job(compose_config("learner.episodes=3", "runs=1", "store=null", "figures=false"), tmp_path)
    table = JobTable({**job.table.identity, "colour": "red"}, 100.0)
    table.add(job.training.run(0), 0, "train", job.plugins.simulator)
    with pytest.raises(columns.SchemaError, match="colour"):
        table.rows()


def test_a_declared_column_missing_is_refused():
    with pytest.raises(columns.SchemaError, match="missing"):
        columns.check([c for c in columns.EPISODE_COLUMNS if c != "noise"], "episodes", complete=True)


def test_the_report_refuses_a_table_with_an_undeclared_column():
    from dribble.report import configurations

    df = pd.DataFrame({c: pd.Series(dtype=object) for c in columns.SWEEP_COLUMNS}).assign(colour=[])
    with pytest.raises(columns.SchemaError, match="colour"):
        configurations(df)


def test_swept_values_are_declared_by_their_dotted_keys():
    assert columns.declared("learner.alpha", "sweep") and columns.declared("learner.alpha", "jobs")
    assert not columns.declared("learner.alpha", "episodes")  # a job's own table has no swept columns


def test_what_the_job_reads_of_its_table_is_declared():
    for name in (*CURVE_COLUMNS, *LEARNING_COLUMNS):
        assert columns.declared(name, "episodes"), name


def test_the_schema_renders_as_markdown():
    text = columns.markdown()
    assert "| `t_dp` | float64 | measure |" in text and "### jobs" in text


def test_docs_columns_md_is_the_schema():
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "columns.md").read_text()
    assert text.endswith(columns.markdown())


def test_a_sweep_over_a_top_level_key_is_declared_in_jobs_csv():
    assert columns.declared("seed", "jobs") and columns.declared("runs", "jobs")
    assert not columns.declared("colour", "jobs")
