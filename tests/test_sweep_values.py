"""A sweep says what it swept: the config values its jobs differ in are columns, labels and titles."""
from __future__ import annotations

import pandas as pd
import pytest

from dribble import collect, report
from dribble.results import load_table

from test_pipeline import dribble  # the tests folder is on sys.path
from test_report import rows


def test_swept_values_are_the_config_leaves_that_differ():
    configs = {0: {"seed": 0, "engine": "fast", "learner": {"name": "decentralized", "alpha": 0.3, "lam": 0.9},
                   "evaluate": {"window": [70, 100]}},
               1: {"seed": 0, "engine": "reference", "learner": {"name": "decentralized", "alpha": 0.5, "lam": 0.9},
                   "evaluate": {"window": [60, 100]}}}
    swept = collect.swept_values(configs)
    # how a job runs (engine) is not a swept value of its results; a list is one value
    assert swept == {"learner.alpha": {0: 0.3, 1: 0.5}, "evaluate.window": {0: "[70, 100]", 1: "[60, 100]"}}


def test_labels_name_the_swept_value():
    df = pd.concat([rows("DL zeros", 0).assign(**{"learner.alpha": 0.3}),
                    rows("DL zeros", 1).assign(**{"learner.alpha": 0.5})])
    assert list(report.configurations(df)) == ["DL zeros (learner.alpha=0.3)", "DL zeros (learner.alpha=0.5)"]


def test_figure_titles_name_the_experiment_and_only_the_methods_it_ran(tmp_path, monkeypatch):
    from dribble import figures

    titles = []
    monkeypatch.setattr(figures, "curves", lambda panels, columns, path, title, *a, **k: titles.append(title) or path)
    df = pd.concat([rows("NASh optimistic", 0), rows("NASh zeros", 1)])
    report.draw_figures(report.configurations(df), tmp_path, report.Settings(smooth=2, experiment="exp3_nash"))
    assert titles == ["exp3_nash: Figure 3: learning evolution of NASh (best source)"]


@pytest.mark.slow
def test_a_sweep_over_alpha_has_an_alpha_column_and_legend(tmp_path):
    out = tmp_path / "sweep"
    proc = dribble(tmp_path, "-m", "learner.alpha=0.3,0.5", "learner.episodes=20", "runs=2", "store=null",
                   f"hydra.sweep.dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    jobs = pd.read_csv(out / "jobs.csv")
    assert list(jobs["learner.alpha"]) == [0.3, 0.5]
    episodes = load_table(out / "episodes.parquet")
    assert episodes.groupby("job")["learner.alpha"].unique().map(list).tolist() == [[0.3], [0.5]]
    summary = (out / "summary.md").read_text()
    assert "DL zeros (learner.alpha=0.3)" in summary and "DL zeros (learner.alpha=0.5)" in summary
