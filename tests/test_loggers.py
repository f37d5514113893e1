"""logger=tensorboard and logger=mlflow write what episodes.parquet holds, read back by each library."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dribble.results import load_table

from test_pipeline import dribble  # the tests folder is on sys.path

MEASURES = ("t_dp", "pct_t_fs", "reward_x", "reward_y", "reward_theta", "fitness")
JOB = ("learner.episodes=30", "runs=2", "evaluate.enabled=true", "evaluate.episodes=10", "evaluate.window=[5,10]",
       "store=null")


def test_tensorboard_event_files_hold_every_episode(tmp_path):
    pytest.importorskip("tensorboardX")
    accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
    out = tmp_path / "job"
    proc = dribble(tmp_path, "logger=tensorboard", *JOB, f"hydra.run.dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    events = accumulator.EventAccumulator(str(out / "tensorboard"), size_guidance={accumulator.SCALARS: 0})
    events.Reload()
    episodes = load_table(out / "episodes.parquet")
    for (phase, run), rows in episodes.groupby(["phase", "run"], observed=True):
        for m in MEASURES:
            scalars = events.Scalars(f"{phase}/run_{run}/{m}")
            assert [s.step for s in scalars] == rows["episode"].tolist()
            np.testing.assert_allclose([s.value for s in scalars], rows[m], rtol=1e-6)  # stored as float32
    best = int(episodes.loc[episodes["phase"] == "test", "run"].iat[0])
    assert len(events.Scalars("train/run_0/eps")) == 30 and len(events.Scalars(f"test/run_{best}/beta")) == 10
    assert (out / "tensorboard" / "hparams").is_dir()


@pytest.mark.slow
def test_mlflow_runs_of_a_sweep_are_nested_and_hold_every_episode(tmp_path):
    tracking = pytest.importorskip("mlflow.tracking")
    out = tmp_path / "sweep"
    proc = dribble(tmp_path, "-m", "logger=mlflow", "q_init=zeros,optimistic", *JOB, f"hydra.sweep.dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    import os

    os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
    client = tracking.MlflowClient(tracking_uri=(out / "mlruns").as_uri())
    experiment = client.get_experiment_by_name("default")
    runs = client.search_runs([experiment.experiment_id])
    parent = (out / "mlflow_sweep_run").read_text().strip()
    jobs = {r.info.run_name: r for r in runs if r.info.run_id != parent}
    assert set(jobs) == {"0", "1"} and all(r.data.tags["mlflow.parentRunId"] == parent for r in jobs.values())
    episodes = load_table(out / "episodes.parquet")
    for name, run in jobs.items():
        assert run.data.params["q_init.name"] == ("zeros", "optimistic")[int(name)]
        mine = episodes[episodes["job"] == int(name)]
        train = mine[mine["phase"] == "train"].groupby("episode")["pct_t_fs"].mean()  # over the runs
        history = sorted(client.get_metric_history(run.info.run_id, "train/pct_t_fs"), key=lambda h: h.step)
        assert [h.step for h in history] == train.index.tolist()
        assert [h.value for h in history] == pytest.approx(train.tolist())
        test = mine[mine["phase"] == "test"]
        history = sorted(client.get_metric_history(run.info.run_id, "test/t_dp"), key=lambda h: h.step)
        assert [h.value for h in history] == pytest.approx(test["t_dp"].tolist())
        artifacts = {a.path for a in client.list_artifacts(run.info.run_id)}
        assert {"episodes.parquet", "learning_curve.png"} <= artifacts


def test_mlflow_metric_files_are_what_its_own_client_writes(tmp_path):
    """The histories written into the file store are the text MLflow's log_batch appends, byte for byte,
    and read back by its client as the means over the runs (train) and the test episodes."""
    tracking = pytest.importorskip("mlflow.tracking")
    from dribble.loggers import MLflowLogger

    rng = np.random.default_rng(3)

    def table(phase, run, episodes):
        values = {m: rng.normal(50.0, 40.0, len(episodes)) for m in MEASURES}
        values["t_dp"][:3] = [0.1 + 0.2, 1e-17, 123456789.0]  # reprs that differ from str(np.float64)
        return pd.DataFrame({"run": run, "phase": phase, "episode": episodes, **values})

    tables = [table("train", 0, np.arange(1, 41)), table("train", 1, np.arange(1, 41)),
              table("test", 1, np.arange(1, 9))]
    cfg = {"seed": 0, "learner": {"name": "dl", "episodes": 40}, "store": None}
    loggers = {}
    for how in ("direct", "client"):
        logger = MLflowLogger(cfg, tmp_path / how / "job", None, None)
        assert logger.run_dir is not None  # a file store
        if how == "client":
            logger.run_dir = None  # MLflow's own writer: log_batch
        for t in tables:
            logger.log_run(t)
        logger.finish({}, [])
        loggers[how] = logger
    keys = [f"{phase}/{m}" for phase in ("train", "test") for m in MEASURES]
    runs = {how: lg.root / "mlruns" / lg.experiment_id / lg.run_id for how, lg in loggers.items()}
    for key in keys:
        assert (runs["direct"] / "metrics" / key).read_bytes() == (runs["client"] / "metrics" / key).read_bytes()

    train = pd.concat(tables[:2]).groupby("episode")[list(MEASURES)].mean()
    client = tracking.MlflowClient(tracking_uri=(loggers["direct"].root / "mlruns").as_uri())
    run = client.get_run(loggers["direct"].run_id)
    assert run.info.status == "FINISHED" and set(run.data.metrics) == set(keys)
    for m in MEASURES:
        history = sorted(client.get_metric_history(run.info.run_id, f"train/{m}"), key=lambda h: h.step)
        assert [h.step for h in history] == train.index.tolist()
        assert [h.value for h in history] == train[m].tolist()  # exact: the repr round-trips
        history = sorted(client.get_metric_history(run.info.run_id, f"test/{m}"), key=lambda h: h.step)
        assert [h.value for h in history] == tables[2][m].tolist()
        assert run.data.metrics[f"test/{m}"] == tables[2][m].iat[-1]  # the latest value: the last step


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
    assert proc.stderr.strip().splitlines()[-1] == "dribble: error: logger='nosuch': expected one of csv, mlflow, tensorboard"
