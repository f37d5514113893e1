"""Hydra's Optuna sweeper over dribble: a job returns its objective, the study is written beside the tables."""
from __future__ import annotations

import pandas as pd
import pytest
import yaml

from dribble.config import ConfigError
from dribble.job import Job
from dribble.objective import objective

from test_pipeline import dribble  # the tests folder is on sys.path
from test_report import rows


def test_the_table2_row_objective_is_the_distance_from_the_row(compose_config, tmp_path):
    job = Job(compose_config("method=slow_source", "evaluate.enabled=true", "objective.name=table2_row",
                             "store=null"), tmp_path)
    test = rows("Slow source", 0, phase="test", runs=1, episodes=100, t_dp=lambda r, e: 90.0, pct=lambda r, e: 1.56)
    assert objective(job.cfg, job.plugins, test) == pytest.approx(abs(90.0 - 93.38) / 93.38 + abs(1.56 - 0.56) / 100)


@pytest.mark.parametrize("overrides, key", [
    (("objective.name=nosuch",), "objective.name"),
    (("objective.name=table2_row", "objective.row=Nobody", "evaluate.enabled=true"), "objective.row"),
    (("objective.name=table2_row",), "evaluate.enabled"),
])
def test_a_bad_objective_is_refused_before_any_episode(compose_config, tmp_path, overrides, key):
    with pytest.raises(ConfigError, match=key):
        Job(compose_config("method=slow_source", "store=null", *overrides), tmp_path)


@pytest.mark.slow
def test_an_optuna_study_of_the_slow_source(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_optuna_sweeper")
    out = tmp_path / "study"
    proc = dribble(tmp_path, "experiment=tune_slow_source", "hydra.sweeper.n_trials=4", "evaluate.episodes=20",
                   "evaluate.window=[10,20]", "store=null", f"hydra.sweep.dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    best = yaml.safe_load((out / "optimization_results.yaml").read_text())
    study = pd.read_csv(out / "study.csv")
    assert len(study) == 4 and study["objective"].is_monotonic_increasing
    assert study["objective"].iat[0] == pytest.approx(best["best_value"])
    assert study["source.k_rho"].iat[0] == pytest.approx(best["best_params"]["source.k_rho"])
    assert "Table 2" in (out / "study.md").read_text()
