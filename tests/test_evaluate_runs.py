"""evaluate.runs: the test protocol on every trained run (all) or on the best one (best), and the
best run's test rows the same either way, trained or taken from the store."""
from __future__ import annotations

import pandas as pd
import pytest

from dribble.config import ConfigError
from dribble.job import Job
from dribble.results import read_json, load_table

SMALL = ["runs=3", "learner.episodes=20", "evaluate.enabled=true", "evaluate.episodes=10", "evaluate.window=[5,10]",
         "figures=false"]


def job_rows(compose_config, folder, *overrides) -> tuple[pd.DataFrame, dict]:
    Job(compose_config(*SMALL, *overrides), folder).run()
    return load_table(folder / "episodes.parquet"), read_json(folder / "job.json")


@pytest.fixture(scope="module")
def both(compose_config, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("evaluate_runs")
    every = job_rows(compose_config, tmp / "all", "store=null")
    best = job_rows(compose_config, tmp / "best", "store=null", "evaluate.runs=best")
    return every, best


def test_every_trained_run_is_tested_on_its_own_streams(both):
    (rows, record), _ = both
    test = rows[rows["phase"] == "test"]
    assert sorted(test["run"].unique()) == [0, 1, 2] and (test.groupby("run").size() == 10).all()
    assert record["tested_runs"] == [0, 1, 2]
    # each run's test is its own: no two runs' test episodes are the same
    t = test.pivot(index="episode", columns="run", values="t_dp")
    assert not t[0].equals(t[1]) and not t[1].equals(t[2])


def test_the_best_runs_test_rows_and_every_training_row_are_those_of_evaluate_runs_best(both):
    (every, rec_all), (best, rec_best) = both
    assert rec_all["best_run"] == rec_best["best_run"] and rec_best["tested_runs"] == [rec_best["best_run"]]
    b = rec_all["best_run"]
    pd.testing.assert_frame_equal(every[every["phase"] == "train"].reset_index(drop=True),
                                  best[best["phase"] == "train"].reset_index(drop=True))
    pd.testing.assert_frame_equal(every[(every["phase"] == "test") & (every["run"] == b)].reset_index(drop=True),
                                  best[best["phase"] == "test"].reset_index(drop=True))


def test_runs_taken_from_the_store_are_tested_as_when_they_trained(compose_config, tmp_path, both):
    (every, _), _ = both
    store = tmp_path / "store"
    first, _ = job_rows(compose_config, tmp_path / "a", f"store={store}")
    again, _ = job_rows(compose_config, tmp_path / "b", f"store={store}")  # every run from the store
    for rows in (first, again):
        pd.testing.assert_frame_equal(rows, every)


def test_a_given_policy_is_tested_once_as_run_0(compose_config, tmp_path, both):
    policy = tmp_path / "trained" / "policies" / "run_1.npz"
    job_rows(compose_config, tmp_path / "trained", "store=null", "runs=2")
    rows, record = job_rows(compose_config, tmp_path / "given", "store=null", f"evaluate.policy={policy}")
    assert set(rows["phase"]) == {"test"} and set(rows["run"]) == {0} and record["tested_runs"] == [0]


def test_evaluate_runs_is_one_of_all_and_best(compose_config, tmp_path):
    with pytest.raises(ConfigError, match="evaluate.runs"):
        Job(compose_config(*SMALL, "store=null", "evaluate.runs=every"), tmp_path)


def test_the_job_record_and_log_give_the_best_runs_test_result(both, caplog):
    (rows, record), (_, rec_best) = both
    t = record["test"]
    best = rows[(rows["phase"] == "test") & (rows["run"] == record["best_run"]) & rows["episode"].between(5, 10)]
    assert (t["run"], t["window"], t["episodes"]) == (record["best_run"], [5, 10], 6)
    assert t["t_dp"] == pytest.approx(best["t_dp"].mean()) and t["pct_t_fs_sd"] == pytest.approx(best["pct_t_fs"].std())
    assert rec_best["test"] == t  # the same policy and streams whichever runs were tested
    from dribble.job_table import describe_test

    assert describe_test(t).startswith(f"test of run {t['run']}: t_DP {t['t_dp']:.2f} ± ")
