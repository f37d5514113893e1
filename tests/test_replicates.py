"""Seeds and shards are replicates of one configuration: a run is the same numbers whichever job ran it,
and a sweep over seeds or shards collects as one configuration with all their runs."""
from __future__ import annotations

import pandas as pd
import pytest

from dribble.config import ConfigError
from dribble.replicates import check_shard, number_replicates, pool_ids, pooled_order, run_range, shard_argv
from dribble.report.configuration import configurations

from test_app import dribble_command, run_app

SHORT = ["learner.episodes=30", "evaluate.enabled=true", "evaluate.episodes=8", "evaluate.window=[4,8]",
         "store=null"]


@pytest.mark.parametrize("runs,shards", [(1, 1), (5, 2), (20, 4), (7, 7), (1000, 20), (10, 3)])
def test_shards_partition_the_runs_in_order(runs, shards):
    slices = [run_range(runs, k, shards) for k in range(shards)]
    assert [r for s in slices for r in s] == list(range(runs))
    assert all(len(s) >= 1 for s in slices)
    assert max(map(len, slices)) - min(map(len, slices)) <= 1


def test_shard_values_are_checked_with_the_key():
    with pytest.raises(ConfigError, match="shards.*at most runs = 3"):
        check_shard(3, 0, 4)
    with pytest.raises(ConfigError, match=r"shard.*0\.\.1"):
        check_shard(5, 2, 2)
    check_shard(5, 1, 2)


def test_shards_on_the_command_line_become_a_sweep_over_shard():
    assert shard_argv(["dribble", "-m", "runs=20", "shards=4"]) == ["dribble", "-m", "runs=20", "shards=4",
                                                                    "shard=range(0,4)"]
    assert shard_argv(["dribble", "shards=1"]) == ["dribble", "shards=1"]
    assert shard_argv(["dribble", "shards=4", "shard=0,1"]) == ["dribble", "shards=4", "shard=0,1"]  # the user's own
    assert shard_argv(["dribble", "shards=4", "shard=2"]) == ["dribble", "shards=4", "shard=2"]  # one shard of four
    with pytest.raises(ConfigError, match="shards"):
        shard_argv(["dribble", "-m", "shards=2,4"])


def test_jobs_equal_but_for_seed_and_shard_share_a_configuration():
    base = {"seed": 0, "shard": 0, "runs": 4, "shards": 2, "learner": {"alpha": 0.5}, "store": "/a", "logger": {}}
    configs = {0: base, 1: {**base, "shard": 1}, 2: {**base, "seed": 3, "store": "/b"},
               3: {**base, "learner": {"alpha": 0.3}}, 4: {**base, "runs": 6}}
    assert pool_ids(configs) == {0: 0, 1: 0, 2: 0, 3: 1, 4: 2}


def _rows(job, configuration, seed, runs, phases=("train", "test")):
    return pd.DataFrame([{"job": job, "configuration": configuration, "seed": seed, "run": r, "phase": p,
                          "episode": e, "t_dp": float(100 * seed + 10 * r + e)}
                         for p in phases for r in runs for e in (1, 2)])


def test_pooled_rows_are_ordered_as_one_job_and_a_run_held_twice_is_kept_once():
    one_job = _rows(0, 0, 0, range(4))
    shards = pd.concat([_rows(0, 0, 0, range(0, 2)), _rows(1, 0, 0, range(2, 4)),
                        _rows(2, 0, 0, [3], phases=("test",))], ignore_index=True)  # run 3's test twice
    pooled = pooled_order(shards)
    assert pooled.drop(columns="job").equals(one_job.drop(columns="job"))
    assert set(pooled.loc[pooled["run"] == 3, "job"]) == {1}  # the first job's copy


def test_several_seeds_number_their_replicates_over_seed_and_run():
    train = pd.concat([_rows(0, 0, 5, range(2), ("train",)), _rows(1, 0, 2, range(2), ("train",))])
    test = _rows(1, 0, 2, [1], ("test",))
    t, s, pairs = number_replicates(train, test)
    assert pairs == [(2, 0), (2, 1), (5, 0), (5, 1)]
    assert sorted(t["run"].unique()) == [0, 1, 2, 3]
    assert t.loc[(train["seed"] == 5).to_numpy(), "run"].tolist() == [2, 2, 3, 3]
    assert s["run"].unique().tolist() == [1]
    one_seed = _rows(0, 0, 0, [2, 3], ("train",))
    assert number_replicates(one_seed, one_seed.iloc[:0])[0] is one_seed  # one seed: its runs, as they are


def _text_as_str(df: pd.DataFrame) -> pd.DataFrame:
    """Text columns as str (a job's table holds categories, the collected one text): the numbers as they are."""
    return df.astype({c: str for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])})


def assert_one_job_rows(pooled: pd.DataFrame, one: pd.DataFrame) -> None:
    """A sharded configuration's collected rows are the unsharded job's row for row, every number bit for
    bit, but for the collection's ``job``, ``configuration`` and ``shard`` columns."""
    rows = pooled.drop(columns=["job", "configuration", "shard"]).reset_index(drop=True)
    assert list(rows.columns) == list(one.columns)
    pd.testing.assert_frame_equal(_text_as_str(rows), _text_as_str(one))


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    root = tmp_path_factory.mktemp("replicates")
    command = dribble_command()
    run_app(command, ["-m", "seed=0,1", "runs=4", "shards=2", *SHORT, f"hydra.sweep.dir={root / 'sweep'}"], cwd=root)
    run_app(command, ["runs=4", *SHORT, f"hydra.run.dir={root / 'one'}"], cwd=root)
    return root


@pytest.mark.slow
def test_a_seed_and_shard_sweep_is_one_configuration_of_all_its_runs(sweeps):
    jobs = pd.read_csv(sweeps / "sweep" / "jobs.csv")
    assert len(jobs) == 4 and set(jobs["configuration"]) == {0}
    assert sorted(zip(jobs["seed"], jobs["shard"])) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    episodes = pd.read_parquet(sweeps / "sweep" / "episodes.parquet")
    (config,) = configurations(episodes).values()
    assert config.label == "DL zeros" and config.runs == 8
    assert config.replicates == [(s, r) for s in (0, 1) for r in range(4)]
    assert len(config.test.groupby("run")) == 8  # every replicate tested once
    assert "1 configurations" in (sweeps / "sweep" / "summary.md").read_text()


@pytest.mark.slow
def test_a_sharded_configuration_collects_as_one_job_of_all_its_runs(sweeps):
    episodes = pd.read_parquet(sweeps / "sweep" / "episodes.parquet")
    one = pd.read_parquet(sweeps / "one" / "episodes.parquet")
    assert_one_job_rows(episodes[episodes["seed"] == 0], one)
    assert (one["phase"] == "test").sum() == 4 * 8


@pytest.mark.slow
def test_a_pooled_table_through_frames_is_the_same_file_as_through_arrow(sweeps, tmp_path):
    import shutil

    from dribble.collect import collect

    copy = tmp_path / "sweep"
    shutil.copytree(sweeps / "sweep", copy)
    collect(copy, figures=False, csv=True)  # a text copy: the rows go through frames
    assert (copy / "episodes.parquet").read_bytes() == (sweeps / "sweep" / "episodes.parquet").read_bytes()


@pytest.mark.slow
def test_the_scaling_bench_checks_the_pooled_table_against_one_job():
    from dribble.bench import bench_scale

    lines = bench_scale(4, 2, ["learner.episodes=20"])
    assert lines[-1].startswith("scale speed-up") and "equals the one job's row for row" in lines[-1], lines


@pytest.mark.slow
def test_shards_with_another_sweeper_are_refused_before_any_job(tmp_path):
    pytest.importorskip("optuna")
    import subprocess

    out = subprocess.run([*dribble_command(), "experiment=tune_slow_source", "shards=2", "runs=2", "store=null",
                          f"hydra.sweep.dir={tmp_path / 'sweep'}"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300, stdin=subprocess.DEVNULL)
    assert out.returncode == 1
    assert out.stderr.strip().splitlines()[-1].startswith("dribble: error: shards=2: expected 1 with the sweeper")
    assert not list((tmp_path / "sweep").glob("[0-9]*"))  # no job ran
