"""logger=tensorboard and logger=mlflow write what episodes.parquet holds, read back by each library."""
from __future__ import annotations

import time

import numpy as np
import pandas as pd
import pytest

from dribble.results import load_table

from test_pipeline import dribble  # the tests folder is on sys.path

MEASURES = ("t_dp", "pct_t_fs", "reward_x", "reward_y", "reward_theta", "fitness")
JOB = ("learner.episodes=30", "runs=2", "evaluate.enabled=true", "evaluate.episodes=10", "evaluate.window=[5,10]",
       "store=null")


def _tensorboard_runs(root):
    """{run folder name: EventAccumulator} of every run folder under ``root``, as TensorBoard finds them."""
    multiplexer = pytest.importorskip("tensorboard.backend.event_processing.event_multiplexer")
    accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
    runs = multiplexer.EventMultiplexer(size_guidance={accumulator.SCALARS: 0}).AddRunsFromDirectory(str(root))
    runs.Reload()
    return {name: runs.GetAccumulator(name) for name in runs.Runs()}


@pytest.mark.faults
def test_tensorboard_has_a_run_folder_per_replicate_holding_every_episode(tmp_path):
    pytest.importorskip("tensorboardX")
    out = tmp_path / "job"
    proc = dribble(tmp_path, "logger=tensorboard", *JOB, f"hydra.run.dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = _tensorboard_runs(out / "tensorboard")
    assert {"DL_zeros__seed0__run0", "DL_zeros__seed0__run1"} <= set(runs)
    assert (out / "tensorboard" / "DL_zeros__seed0__run0" / "hparams").is_dir()
    episodes = load_table(out / "episodes.parquet")
    for (phase, run), rows in episodes.groupby(["phase", "run"], observed=True):
        events = runs[f"DL_zeros__seed0__run{run}"]
        for m in MEASURES:
            scalars = events.Scalars(f"{phase}/{m}")
            assert [s.step for s in scalars] == rows["episode"].tolist()
            np.testing.assert_allclose([s.value for s in scalars], rows[m], rtol=1e-6)  # stored as float32
    assert len(runs["DL_zeros__seed0__run0"].Scalars("train/eps")) == 30
    assert len(runs["DL_zeros__seed0__run1"].Scalars("test/beta")) == 10

    again = dribble(tmp_path, "logger=tensorboard", *JOB, "resume=false", "learner.episodes=20", f"hydra.run.dir={out}")
    assert again.returncode == 0, again.stderr[-3000:]
    for name, events in _tensorboard_runs(out / "tensorboard").items():  # replaced, not appended to
        if not name.endswith("hparams"):
            assert [s.step for s in events.Scalars("train/t_dp")] == list(range(1, 21)), name


@pytest.mark.slow
def test_tensorboard_overlays_a_seed_sweeps_replicates(tmp_path):
    pytest.importorskip("tensorboardX")
    sweep = tmp_path / "sweep"
    proc = dribble(tmp_path, "-m", "seed=0,1", "logger=tensorboard", "learner.episodes=20", "runs=2", "store=null",
                   "figures=false", f"hydra.sweep.dir={sweep}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = {name.split("/")[-1]: events for name, events in _tensorboard_runs(sweep).items()
            if not name.endswith("hparams")}
    assert set(runs) == {f"DL_zeros__seed{s}__run{r}" for s in (0, 1) for r in (0, 1)}
    assert all(len(events.Scalars("train/t_dp")) == 20 for events in runs.values())  # one tag, one chart


def _mlflow_jobs(folder):
    """The client on the sweep's SQLite store (no environment variable), the sweep's run and its job runs."""
    tracking = pytest.importorskip("mlflow.tracking")
    client = tracking.MlflowClient(tracking_uri=f"sqlite:///{folder / 'mlflow.db'}")
    experiment = client.get_experiment_by_name("default")
    runs = client.search_runs([experiment.experiment_id])
    parents = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    return client, parents, {r.info.run_name: r for r in runs if "mlflow.parentRunId" in r.data.tags}


@pytest.mark.faults
@pytest.mark.slow
def test_mlflow_runs_of_a_sweep_are_nested_hold_every_episode_and_are_replaced_when_redone(tmp_path):
    pytest.importorskip("mlflow")
    out = tmp_path / "sweep"
    t0 = time.time() * 1000
    proc = dribble(tmp_path, "-m", "logger=mlflow", "q_init=zeros,optimistic", *JOB, f"hydra.sweep.dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    client, (parent,), jobs = _mlflow_jobs(out)
    assert set(jobs) == {"0", "1"} and all(r.data.tags["mlflow.parentRunId"] == parent.info.run_id
                                           for r in jobs.values())
    assert parent.info.status == "FINISHED" and all(r.info.status == "FINISHED" for r in jobs.values())
    episodes = load_table(out / "episodes.parquet")
    for name, run in jobs.items():
        assert run.data.params["q_init.name"] == ("zeros", "optimistic")[int(name)]
        mine = episodes[episodes["job"] == int(name)]
        train = mine[mine["phase"] == "train"].groupby("episode")["pct_t_fs"].mean()  # over the runs
        history = sorted(client.get_metric_history(run.info.run_id, "train/pct_t_fs"), key=lambda h: h.step)
        assert [h.step for h in history] == train.index.tolist()
        assert [h.value for h in history] == pytest.approx(train.tolist())
        assert all(t0 <= h.timestamp <= time.time() * 1000 for h in history)  # when it was logged
        test = mine[mine["phase"] == "test"].groupby("episode")["t_dp"].mean()  # over the tested runs
        history = sorted(client.get_metric_history(run.info.run_id, "test/t_dp"), key=lambda h: h.step)
        assert [h.step for h in history] == test.index.tolist()
        assert [h.value for h in history] == pytest.approx(test.tolist())
        artifacts = {a.path for a in client.list_artifacts(run.info.run_id)}
        assert {"episodes.parquet", "learning_curve.png", "policies"} <= artifacts

    from dribble.collect import main as collect_main

    assert collect_main([str(out), "--no-figures"]) == 0  # collected again: nothing logged twice
    assert set(_mlflow_jobs(out)[2]) == {"0", "1"} and len(_mlflow_jobs(out)[1]) == 1
    redo = dribble(tmp_path, "-m", "logger=mlflow", "q_init=zeros,optimistic", *JOB, "learner.episodes=20",
                   f"hydra.sweep.dir={out}")
    assert redo.returncode == 0, redo.stderr[-3000:]
    client, parents, jobs = _mlflow_jobs(out)
    assert len(parents) == 1 and set(jobs) == {"0", "1"}  # each redone job's run replaced its earlier one
    for run in jobs.values():
        assert [h.step for h in client.get_metric_history(run.info.run_id, "train/t_dp")] == list(range(1, 21))


@pytest.mark.slow
def test_mlflow_a_single_run_logs_itself_and_a_tracking_uri_is_used(tmp_path):
    pytest.importorskip("mlflow")
    out = tmp_path / "job"
    proc = dribble(tmp_path, "logger=mlflow", "learner.episodes=20", "runs=1", "store=null", f"hydra.run.dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    client, parents, jobs = _mlflow_jobs(out)
    (run,) = [r for r in parents if r.info.run_name == "job"]
    assert len(client.get_metric_history(run.info.run_id, "train/t_dp")) == 20
    db = tmp_path / "elsewhere" / "track.db"
    db.parent.mkdir()
    proc = dribble(tmp_path, "logger=mlflow", f"logger.tracking_uri=sqlite:///{db}", "learner.episodes=20", "runs=1",
                   "store=null", f"hydra.run.dir={tmp_path / 'job2'}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert db.is_file() and not (tmp_path / "job2" / "mlflow.db").exists()


def test_mlflow_in_a_sweep_the_job_writes_nothing_and_does_not_import_mlflow(tmp_path):
    import subprocess
    import sys

    code = ("import sys; from dribble.loggers import MLflowLogger; import pandas as pd\n"
            f"logger = MLflowLogger({{}}, {str(tmp_path / 'sweep' / '0')!r}, {str(tmp_path / 'sweep')!r})\n"
            "logger.log_run(pd.DataFrame({'phase': ['train'], 'episode': [1]}))\n"
            "logger.finish({}, [])\nprint('mlflow' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False" and not (tmp_path / "sweep").exists()


def test_mlflow_missing_is_one_line_with_the_install(tmp_path, monkeypatch):
    import importlib.util

    from dribble.config import ConfigError
    from dribble.loggers import MLflowLogger

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "mlflow" else find_spec(name, *a))
    with pytest.raises(ConfigError, match=r"expected mlflow installed \(pip install 'dribble-rl\[tracking\]'\)"):
        MLflowLogger({}, tmp_path / "job", None)
    assert not (tmp_path / "job").exists()  # nothing written


def test_an_unknown_logger_is_one_line(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    exe = Path(sys.executable).with_name("dribble")
    env = {k: v for k, v in os.environ.items() if k not in ("HYDRA_FULL_ERROR", "DRIBBLE_FULL_ERROR")}
    proc = subprocess.run([str(exe), "logger=nosuch", "learner.episodes=2", "runs=1", "store=null"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == "dribble: error: logger='nosuch': expected one of csv, mlflow, none, tensorboard"


def test_logger_csv_writes_the_jobs_table_as_text_and_none_writes_nothing(compose_config, tmp_path):
    from dribble.job import Job
    from dribble.results import load_table

    cfg = compose_config("learner.episodes=4", "runs=2", "store=null", "figures=false", "logger=csv")
    Job(cfg, tmp_path / "csv").run()
    text = pd.read_csv(tmp_path / "csv" / "episodes.csv")
    table = load_table(tmp_path / "csv" / "episodes.parquet")
    assert list(text.columns) == list(table.columns) and len(text) == len(table) == 8
    assert text["t_dp"].tolist() == table["t_dp"].tolist()
    Job(compose_config("learner.episodes=4", "runs=2", "store=null", "figures=false"), tmp_path / "csv").run()
    assert not (tmp_path / "csv" / "episodes.csv").exists()  # the default (none) writes no tracker; redone: cleared
