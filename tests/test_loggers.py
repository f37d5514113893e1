"""logger=tensorboard, logger=mlflow and logger=wandb write what episodes.parquet holds, read back by each
library (W&B's offline runs from their own files, without its service or the network)."""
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
    assert proc.stderr.strip().splitlines()[-1] == ("dribble: error: logger='nosuch': expected one of csv, mlflow, none, "
                                                    "tensorboard, wandb")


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


def _offline_wandb(monkeypatch, tmp_path):
    """W&B kept offline and its own folders in ``tmp_path``: nothing is sent, nothing written under HOME."""
    for name in ("WANDB_API_KEY", "WANDB_IDENTITY_TOKEN_FILE", "WANDB_BASE_URL", "WANDB_DIR"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.setenv("NETRC", str(tmp_path / "no-netrc"))
    for name, folder in (("WANDB_CACHE_DIR", "cache"), ("WANDB_CONFIG_DIR", "config"), ("WANDB_DATA_DIR", "data")):
        monkeypatch.setenv(name, str(tmp_path / "wandb-home" / folder))


def _wandb_records(path):
    """The records of a W&B run's transaction log (``run-ID.wandb``): a 7-byte header (``:W&B``, magic 0xBEE1,
    version 0), then LevelDB's log format (32 KiB blocks of chunks, each a 7-byte header: CRC, length, type
    full/first/middle/last) around protocol-buffer ``Record``s, as ``wandb sync`` reads it."""
    import struct

    pb = pytest.importorskip("wandb.proto.wandb_internal_pb2")
    data = path.read_bytes()
    assert struct.unpack("<4sHB", data[:7]) == (b":W&B", 0xBEE1, 0)
    pos, chunks = 7, []
    while pos + 7 <= len(data):
        left = 32768 - pos % 32768
        _, length, kind = struct.unpack("<IHB", data[pos:pos + 7])
        if left < 7 or (kind == 0 and length == 0):  # the block's padding
            pos += left
            continue
        chunks.append(data[pos + 7:pos + 7 + length])
        pos += 7 + length
        if kind in (1, 4):  # full, last
            record = pb.Record()
            record.ParseFromString(b"".join(chunks))
            chunks = []
            yield record


def _wandb_runs(root):
    """{display name: run} of the offline runs in ``root/wandb``: its folder, run record, config, history rows,
    summary, artifacts and whether it ended (its exit record)."""
    import json
    from types import SimpleNamespace

    runs = {}
    for folder in sorted((root / "wandb").glob("offline-run-*")):
        (log,) = folder.glob("run-*.wandb")
        run = SimpleNamespace(folder=folder, record=None, config={}, history=[], summary={}, artifacts=[], ended=False)
        for record in _wandb_records(log):
            kind = record.WhichOneof("record_type")
            if kind == "run":
                run.record = record.run
                run.config = {c.key: json.loads(c.value_json) for c in record.run.config.update}
            elif kind == "history":
                run.history.append({i.key or ".".join(i.nested_key): json.loads(i.value_json) for i in record.history.item})
            elif kind == "summary":
                run.summary.update({u.key or ".".join(u.nested_key): json.loads(u.value_json) for u in record.summary.update})
            elif kind == "artifact":
                run.artifacts.append(record.artifact)
            elif kind == "exit":
                run.ended = record.exit.exit_code == 0
        runs[run.record.display_name] = run
    return runs


@pytest.mark.faults
def test_wandb_has_an_offline_run_per_replicate_holding_every_episode_and_a_redone_job_replaces_them(tmp_path,
                                                                                                   monkeypatch):
    pytest.importorskip("wandb")
    _offline_wandb(monkeypatch, tmp_path)
    out = tmp_path / "job"
    proc = dribble(tmp_path, "logger=wandb", *JOB, f"hydra.run.dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = _wandb_runs(out)
    assert set(runs) == {"DL_zeros__seed0__run0", "DL_zeros__seed0__run1"}  # one run per replicate
    episodes = load_table(out / "episodes.parquet")
    for name, run in runs.items():
        assert run.ended and run.record.project == "dribble" and run.record.job_type == "train"
        assert run.record.run_group == runs["DL_zeros__seed0__run0"].record.run_group
        assert run.record.run_group.startswith("DL_zeros__") and list(run.record.tags) == ["default"]
        assert run.config["learner.episodes"] == 30 and run.config["q_init.name"] == "zeros" and "store" not in run.config
        mine = episodes[episodes["run"] == int(name[-1])]
        for phase in ("train", "test"):
            rows = mine[mine["phase"] == phase]
            points = [h for h in run.history if f"{phase}/t_dp" in h]  # the episode is the step
            assert [h["episode"] for h in points] == rows["episode"].tolist()
            for m in MEASURES:
                assert [h[f"{phase}/{m}"] for h in points] == rows[m].tolist()  # JSON doubles: exact
        assert len(run.history) == 30 and len([h for h in run.history if "train/eps" in h]) == 30
        assert run.summary["final/t_dp"] == pytest.approx(mine[(mine["phase"] == "train") & (mine["episode"] >= 21)]
                                                          ["t_dp"].mean())
        (artifact,) = run.artifacts
        files = {entry.path: entry for entry in artifact.manifest.contents}
        assert {"episodes.parquet", "learning_curve.png", "policies/run_0.npz", "policies/run_1.npz"} <= set(files)
        assert artifact.type == "results" and files["learning_curve.png"].local_path == str(out / "learning_curve.png")
    assert set(episodes.loc[episodes["phase"] == "test", "run"]) == {0, 1}  # evaluate.runs=all: each run tested
    assert all(len([h for h in run.history if "test/beta" in h]) == 10 for run in runs.values())

    plain = tmp_path / "plain"  # the tables are the same numbers without the tracker
    proc = dribble(tmp_path, *JOB, f"hydra.run.dir={plain}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    pd.testing.assert_frame_equal(load_table(plain / "episodes.parquet"), episodes)

    again = dribble(tmp_path, "logger=wandb", *JOB, "resume=false", "learner.episodes=20", f"hydra.run.dir={out}")
    assert again.returncode == 0, again.stderr[-3000:]
    runs = _wandb_runs(out)  # replaced, not added to: one run per replicate, each of the redone job's episodes
    assert set(runs) == {"DL_zeros__seed0__run0", "DL_zeros__seed0__run1"}
    assert len(list((out / "wandb").glob("offline-run-*"))) == 2
    for run in runs.values():
        assert [h["episode"] for h in run.history if "train/t_dp" in h] == list(range(1, 21))
        assert run.config["learner.episodes"] == 20


def test_wandb_is_offline_unless_its_mode_is_set_or_the_user_has_logged_in(tmp_path, monkeypatch):
    from dribble.config import ConfigError
    from dribble.loggers import wandb_mode

    for name in ("WANDB_MODE", "WANDB_API_KEY", "WANDB_IDENTITY_TOKEN_FILE", "WANDB_BASE_URL"):
        monkeypatch.delenv(name, raising=False)
    netrc = tmp_path / "netrc"
    monkeypatch.setenv("NETRC", str(netrc))
    assert wandb_mode() == "offline"  # no netrc file
    netrc.write_text("machine example.org login user password secret\n")
    netrc.chmod(0o600)
    assert wandb_mode() == "offline"  # no entry for W&B's host
    netrc.write_text("machine api.wandb.ai login user password " + "0" * 40 + "\n")
    assert wandb_mode() == "online"  # wandb login's entry
    monkeypatch.setenv("WANDB_BASE_URL", "https://wandb.example.org")
    assert wandb_mode() == "offline"  # another server: its own entry
    monkeypatch.setenv("WANDB_API_KEY", "0" * 40)
    assert wandb_mode() == "online"
    monkeypatch.setenv("WANDB_MODE", "dryrun")
    assert wandb_mode() == "offline"  # the user's WANDB_MODE, W&B's older names too
    assert wandb_mode("disabled") == "disabled"  # logger.mode before all
    monkeypatch.setenv("WANDB_MODE", "nosuch")
    with pytest.raises(ConfigError, match=r"WANDB_MODE='nosuch': expected one of online, offline, disabled"):
        wandb_mode()
    with pytest.raises(ConfigError, match=r"logger.mode='live': expected null or one of online, offline, disabled"):
        wandb_mode("live")


def test_a_project_name_wandb_refuses_is_refused_before_the_job_trains(tmp_path):
    pytest.importorskip("wandb")
    from dribble.config import ConfigError
    from dribble.loggers import WandbLogger

    with pytest.raises(ConfigError, match=r"logger.project='a/b': expected a W&B project name"):
        WandbLogger({}, tmp_path / "job", {"project": "a/b", "mode": "offline"}, "DL zeros", "")


def test_wandb_in_a_shared_folder_a_redone_job_removes_its_own_runs_only(tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    from dribble.loggers import WandbLogger

    _offline_wandb(monkeypatch, tmp_path)
    shared = tmp_path / "shared" / "wandb"
    mine, other = shared / "offline-run-20260101_000000-aaaaaaaa-0f0f0f0f", shared / "offline-run-20260101_000000-bbbbbbbb-0f0f0f0f"
    for folder in (mine, other):
        (folder / "files").mkdir(parents=True)
    WandbLogger({"seed": 0}, tmp_path / "job", {"dir": str(tmp_path / "shared")}, "DL zeros", "a" * 20)
    assert not mine.exists() and other.is_dir()


def test_wandb_online_a_redone_job_deletes_its_earlier_runs_from_the_project(tmp_path, monkeypatch):
    wandb = pytest.importorskip("wandb")
    from dribble.loggers import WandbLogger

    _offline_wandb(monkeypatch, tmp_path)
    deleted = []

    class Api:  # W&B's public API, as far as the logger uses it (nothing is sent)
        default_entity = "someone"

        def run(self, path):
            if path.endswith("neversynced"):
                raise ValueError(f"Could not find run {path}")
            return type("Run", (), {"delete": lambda _: deleted.append(path)})()

    monkeypatch.setattr(wandb, "Api", Api)
    earlier = tmp_path / "job" / "wandb"
    for name in ("run-20260101_000000-k2j4h5g6", "offline-run-20260101_000001-neversynced"):
        (earlier / name).mkdir(parents=True)
    WandbLogger({"seed": 0}, tmp_path / "job", {"mode": "online", "project": "p"}, "DL zeros", "")
    assert deleted == ["someone/p/k2j4h5g6"] and not earlier.exists()


def test_wandb_missing_is_one_line_with_the_install(tmp_path, monkeypatch):
    import importlib.util

    from dribble.config import ConfigError
    from dribble.loggers import WandbLogger

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "wandb" else find_spec(name, *a))
    with pytest.raises(ConfigError, match=r"expected wandb installed \(pip install 'dribble-rl\[tracking\]'\)"):
        WandbLogger({}, tmp_path / "job", {}, "DL zeros", "")
    assert not (tmp_path / "job").exists()  # nothing written
