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
    sweep_run = client.get_run(parent).info  # ended by the launching process once the sweep is collected
    assert sweep_run.status == "FINISHED" and sweep_run.end_time >= max(r.info.end_time for r in jobs.values())
    episodes = load_table(out / "episodes.parquet")
    for name, run in jobs.items():
        assert run.data.params["q_init.name"] == ("zeros", "optimistic")[int(name)]
        mine = episodes[episodes["job"] == int(name)]
        train = mine[mine["phase"] == "train"].groupby("episode")["pct_t_fs"].mean()  # over the runs
        history = sorted(client.get_metric_history(run.info.run_id, "train/pct_t_fs"), key=lambda h: h.step)
        assert [h.step for h in history] == train.index.tolist()
        assert [h.value for h in history] == pytest.approx(train.tolist())
        test = mine[mine["phase"] == "test"].groupby("episode")["t_dp"].mean()  # over the tested runs
        assert mine.loc[mine["phase"] == "test", "run"].nunique() == 2  # evaluate.runs=all: both runs tested
        history = sorted(client.get_metric_history(run.info.run_id, "test/t_dp"), key=lambda h: h.step)
        assert [h.step for h in history] == test.index.tolist()
        assert [h.value for h in history] == pytest.approx(test.tolist())
        artifacts = {a.path for a in client.list_artifacts(run.info.run_id)}
        assert {"episodes.parquet", "learning_curve.png"} <= artifacts


def _job_tables(rng):
    """Two training runs of 40 episodes and a test of 8, with values whose repr differs from str(np.float64)."""
    def table(phase, run, episodes):
        values = {m: rng.normal(50.0, 40.0, len(episodes)) for m in MEASURES}
        values["t_dp"][:3] = [0.1 + 0.2, 1e-17, 123456789.0]
        return pd.DataFrame({"run": run, "phase": phase, "episode": episodes, **values})

    return [table("train", 0, np.arange(1, 41)), table("train", 1, np.arange(1, 41)), table("test", 1, np.arange(1, 9))]


def _tree(root, renames):
    """Every path under ``root``, relative, with the ids of ``renames`` put as their counterparts."""
    paths = set()
    for path in root.rglob("*"):
        rel = path.relative_to(root).as_posix()
        for old, new in renames.items():
            rel = rel.replace(old, new)
        paths.add(rel)
    return paths


def test_mlflow_store_is_what_its_own_client_writes(tmp_path, monkeypatch, compose_config):
    """One job of a sweep written by the logger, and the same content by MLflow's client into another
    store: the same folders and files, metrics, params and tags byte for byte, each meta.yaml the same
    keys, types and values but for ids and times; and MLflow reads the logger's store back whole."""
    tracking = pytest.importorskip("mlflow.tracking")
    import mlflow
    import yaml
    from mlflow.entities import Metric, Param
    from mlflow.tracking.context.registry import resolve_tags
    from omegaconf import OmegaConf

    from dribble.config import flatten
    from dribble.loggers import MLflowLogger

    monkeypatch.setenv("MLFLOW_ALLOW_FILE_STORE", "true")
    monkeypatch.delenv("MLFLOW_TRACKING_USERNAME", raising=False)  # the user tag: the login name
    cfg = OmegaConf.to_container(compose_config("evaluate.enabled=true", "experiment_name=paper"), resolve=False)
    tables = _job_tables(np.random.default_rng(3))
    sweep = tmp_path / "sweep"
    (sweep / "0").mkdir(parents=True)
    files = [sweep / "0" / "episodes.csv", sweep / "0" / "learning_curve.png"]
    files[0].write_text("run,episode\n0,1\n")
    files[1].write_bytes(bytes(range(256)))
    files[1].chmod(0o640)
    t0 = int(time.time() * 1000)
    logger = MLflowLogger(cfg, sweep / "0", None, sweep)
    for t in tables:
        logger.log_run(t)
    logger.finish({}, files)
    t1 = int(time.time() * 1000)

    theirs = tmp_path / "theirs" / "mlruns"
    client = tracking.MlflowClient(tracking_uri=theirs.as_uri())
    context = resolve_tags()  # what mlflow.start_run adds: user, source (and git's, when GitPython is there)
    experiment = client.create_experiment("paper")
    parent = client.create_run(experiment, tags={**context, "mlflow.runName": "sweep"}).info.run_id
    run = client.create_run(experiment, tags={**context, "mlflow.runName": "0", "mlflow.parentRunId": parent})
    run_id = run.info.run_id
    params = [Param(k[:250], str(v)[:500]) for k, v in flatten(cfg).items() if k != "store"]
    train = pd.concat(tables[:2]).groupby("episode")[list(MEASURES)].mean()
    test = tables[2].set_index("episode")
    metrics = [Metric(f"{phase}/{m}", v, 0, int(s)) for phase, rows in (("test", test), ("train", train))
               for m in MEASURES for s, v in rows[m].items()]
    for i in range(0, len(params), 100):
        client.log_batch(run_id, params=params[i:i + 100])
    client.log_batch(run_id, metrics=metrics)
    for f in files:
        client.log_artifact(run_id, str(f))
    client.set_terminated(run_id)

    ours = logger.mlruns
    our_parent = (sweep / "mlflow_sweep_run").read_text()
    ids = {logger.experiment_id: experiment, logger.run_id: run_id, our_parent: parent}
    git = {f"tags/{k}" for k in context if k.startswith("mlflow.source.git")}  # not written by the logger
    assert _tree(ours, ids) == _tree(theirs, ids) - {f"{experiment}/{r}/{g}" for r in (run_id, parent) for g in git}
    runs = [(ours / logger.experiment_id / r, theirs / experiment / ids[r]) for r in (logger.run_id, our_parent)]
    for mine, their in runs:  # metrics, params, tags, artifacts: the bytes and the mode
        for f in (p.relative_to(their) for p in their.rglob("*") if p.is_file() and p.name != "meta.yaml"):
            if f.as_posix() not in git:
                assert (mine / f).read_bytes() == (their / f).read_bytes().replace(parent.encode(), our_parent.encode())
                assert (mine / f).stat().st_mode == (their / f).stat().st_mode, f

    times = {"creation_time", "last_update_time", "start_time", "end_time"}
    for mine, their in [(ours / "0", theirs / "0"), (ours / logger.experiment_id, theirs / experiment), *runs]:
        text = (mine / "meta.yaml").read_text()
        for old, new in {**ids, ours.as_uri(): theirs.as_uri()}.items():
            text = text.replace(old, new)
        mine_meta, their_meta = yaml.safe_load(text), yaml.safe_load((their / "meta.yaml").read_text())
        assert {k: type(v) for k, v in mine_meta.items()} == {k: type(v) for k, v in their_meta.items()}, mine
        assert {k: v for k, v in mine_meta.items() if k not in times} == \
            {k: v for k, v in their_meta.items() if k not in times}, mine
        assert all(v is None or t0 <= v <= t1 for k, v in mine_meta.items() if k in times), mine
        assert (mine / "meta.yaml").stat().st_mode == (their / "meta.yaml").stat().st_mode

    client = tracking.MlflowClient(tracking_uri=ours.as_uri())
    assert client.get_experiment_by_name("paper").experiment_id == logger.experiment_id
    assert client.get_experiment("0").name == "Default"
    got = client.get_run(logger.run_id)
    assert got.info.status == "FINISHED" and got.info.run_name == "0" and got.info.end_time <= t1
    assert got.data.params == {p.key: p.value for p in params}
    tags = {**context, "mlflow.runName": "0", "mlflow.parentRunId": our_parent}
    assert got.data.tags == {k: v for k, v in tags.items() if f"tags/{k}" not in git}
    assert got.data.metrics == {**{f"train/{m}": train[m].iat[-1] for m in MEASURES},
                                **{f"test/{m}": test[m].iat[-1] for m in MEASURES}}
    for phase, rows in (("train", train), ("test", test)):
        for m in MEASURES:
            history = client.get_metric_history(logger.run_id, f"{phase}/{m}")
            assert [(h.step, h.value, h.timestamp) for h in history] == [(s, v, 0) for s, v in rows[m].items()]
    assert {a.path for a in client.list_artifacts(logger.run_id)} == {"episodes.csv", "learning_curve.png"}
    nested = client.search_runs([logger.experiment_id], filter_string=f"tags.mlflow.parentRunId = '{our_parent}'")
    assert [r.info.run_id for r in nested] == [logger.run_id]
    assert client.get_run(our_parent).info.run_name == "sweep"

    monkeypatch.setenv("MLFLOW_TRACKING_URI", ours.as_uri())
    frame = mlflow.search_runs(experiment_names=["paper"])
    assert set(frame["run_id"]) == {logger.run_id, our_parent}
    assert frame.set_index("run_id").at[logger.run_id, "params.seed"] == str(cfg["seed"])
    assert mlflow.search_runs().empty  # the default experiment 0, there and empty


_JOB = """
import sys, time
from pathlib import Path
import numpy as np, pandas as pd
from dribble.loggers import MEASURES, MLflowLogger
sweep, name, start = Path(sys.argv[1]), sys.argv[2], float(sys.argv[3])
job = sweep / name
job.mkdir(parents=True)
(job / "episodes.csv").write_text("run\\n0\\n")
time.sleep(max(0.0, start - time.time()))  # the jobs of a test start together
logger = MLflowLogger({"seed": 0, "learner": {"name": "dl"}}, job, None, sweep)
rows = {m: np.arange(3.0) for m in MEASURES}
logger.log_run(pd.DataFrame({"run": 0, "phase": "train", "episode": [1, 2, 3], **rows}))
logger.log_run(pd.DataFrame({"run": 0, "phase": "test", "episode": [1, 2, 3], **rows}))
logger.finish({}, [job / "episodes.csv"])
print(sorted(m for m in sys.modules if m.split(".")[0] == "mlflow"))
"""


def _job_process(sweep, name, start=0.0):
    """A job's whole use of the mlflow logger in a fresh process, from ``start`` (a wall-clock time)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    import dribble.loggers

    path = os.pathsep.join([str(Path(dribble.loggers.__file__).parents[1]), os.environ.get("PYTHONPATH", "")])
    return subprocess.Popen([sys.executable, "-c", _JOB, str(sweep), name, str(start)], env={**os.environ,
                            "PYTHONPATH": path}, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_mlflow_logger_does_not_import_mlflow(tmp_path):
    """MLflow is found, never imported."""
    pytest.importorskip("mlflow.tracking")
    out, err = _job_process(tmp_path / "sweep", "0").communicate(timeout=120)
    assert out.strip() == "[]", err
    assert (tmp_path / "sweep" / "mlruns" / "0" / "meta.yaml").is_file()


def test_mlflow_jobs_in_parallel_processes_share_one_experiment_and_sweep_run(tmp_path, monkeypatch):
    tracking = pytest.importorskip("mlflow.tracking")
    sweep, start = tmp_path / "sweep", time.time() + 2.5  # after each process's imports
    for proc in [_job_process(sweep, str(j), start) for j in range(4)]:
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
    monkeypatch.setenv("MLFLOW_ALLOW_FILE_STORE", "true")
    client = tracking.MlflowClient(tracking_uri=(sweep / "mlruns").as_uri())
    assert sorted(e.name for e in client.search_experiments()) == ["Default", "default"]
    runs = client.search_runs([client.get_experiment_by_name("default").experiment_id])
    assert sorted(r.info.run_name for r in runs) == ["0", "1", "2", "3", "sweep"]
    parent = (sweep / "mlflow_sweep_run").read_text()
    assert {r.data.tags.get("mlflow.parentRunId") for r in runs} == {parent, None}
    assert all(r.info.status == "FINISHED" for r in runs if r.info.run_id != parent)
    assert not list(sweep.glob(".mlruns-*"))  # no folder left half-built

    from dribble.loggers import end_sweep

    assert client.get_run(parent).info.status == "RUNNING"  # no job ends it
    end_sweep({"logger": {"name": "mlflow", "dir": None}}, sweep, failed=True)  # a job of the sweep failed
    assert client.get_run(parent).info.status == "FAILED" and client.get_run(parent).info.end_time
    end_sweep({"logger": {"name": "csv"}}, sweep, failed=False)  # another tracker: the store is not touched
    assert client.get_run(parent).info.status == "FAILED"


def test_mlflow_missing_is_one_line_with_the_install(tmp_path, monkeypatch):
    import importlib.util

    from dribble.config import ConfigError
    from dribble.loggers import MLflowLogger

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "mlflow" else find_spec(name, *a))
    with pytest.raises(ConfigError, match=r"expected mlflow installed \(pip install 'dribble-rl\[tracking\]'\)"):
        MLflowLogger({}, tmp_path / "job", None, None)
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
