"""Optuna over dribble (hydra/sweeper=optuna_study, dribble.optuna_sweeper): a job returns its objective,
the study lives in its storage (resumable), a learning trial is pruned between runs, the study is written
beside the tables. The studies are read back with Optuna's own API."""
from __future__ import annotations

import json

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


TUNE_SLOW = ("experiment=tune_slow_source", "evaluate.episodes=20", "evaluate.window=[10,20]", "store=null")
TUNE_DL = ("experiment=tune_dl", "learner.episodes=60", "runs=3", "store=null")


def load_study(out, name):
    optuna = pytest.importorskip("optuna")
    return optuna.load_study(study_name=name, storage=f"sqlite:///{out / 'optuna.db'}")


@pytest.mark.slow
def test_an_optuna_study_of_the_slow_source(tmp_path):
    pytest.importorskip("optuna")
    out = tmp_path / "study"
    proc = dribble(tmp_path, *TUNE_SLOW, "hydra.sweeper.n_trials=4", f"hydra.sweep.dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    best = yaml.safe_load((out / "optimization_results.yaml").read_text())
    study = pd.read_csv(out / "study.csv")
    assert len(study) == 4 and study["objective"].is_monotonic_increasing
    assert study["objective"].iat[0] == pytest.approx(best["best_value"])
    assert study["source.k_rho"].iat[0] == pytest.approx(best["best_params"]["source.k_rho"])
    assert "Table 2" in (out / "study.md").read_text()
    stored = load_study(out, "tune_slow_source")  # the study, as Optuna reads it
    assert [t.state.name for t in stored.trials] == ["COMPLETE"] * 4
    assert stored.best_value == pytest.approx(best["best_value"])
    by_job = study.set_index("job")
    for t in stored.trials:  # trial n is job n, which ran the trial's parameters
        assert by_job.at[t.number, "objective"] == pytest.approx(t.value)
        assert by_job.at[t.number, "source.k_phi_theta"] == pytest.approx(t.params["source.k_phi_theta"])


@pytest.mark.slow
def test_the_same_command_again_continues_the_study(tmp_path):
    pytest.importorskip("optuna")
    out = tmp_path / "study"
    for n in (2, 4):
        proc = dribble(tmp_path, *TUNE_SLOW, f"hydra.sweeper.n_trials={n}", f"hydra.sweep.dir={out}")
        assert proc.returncode == 0, proc.stderr[-3000:]
    assert "2 of 4 trials finished before" in proc.stdout + proc.stderr
    stored = load_study(out, "tune_slow_source")
    assert [t.number for t in stored.trials] == [0, 1, 2, 3]
    assert sorted(int(d.name) for d in out.iterdir() if d.name.isdigit()) == [0, 1, 2, 3]
    params = [tuple(t.params.values()) for t in stored.trials]
    assert len(set(params)) == 4  # the resumed sampler does not draw the first trials again
    assert len(pd.read_csv(out / "study.csv")) == 4


@pytest.mark.slow
def test_a_resumed_study_runs_the_trials_a_killed_sweep_left_even_at_its_limit(tmp_path):
    optuna = pytest.importorskip("optuna")
    out = tmp_path / "study"
    (out / "0").mkdir(parents=True)
    (out / "0" / "episodes.parquet.tmp").write_text("a killed job's half-written file")
    study = optuna.create_study(study_name="tune_slow_source", storage=f"sqlite:///{out / 'optuna.db'}")
    left = study.ask({"source.k_rho": optuna.distributions.FloatDistribution(0.6, 1.4),
                      "source.k_phi_theta": optuna.distributions.FloatDistribution(-0.6, 0.0)})
    # n_trials=1: the interrupted trial does not count, so its parameters still run
    proc = dribble(tmp_path, *TUNE_SLOW, "hydra.sweeper.n_trials=1", f"hydra.sweep.dir={out}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    trials = load_study(out, "tune_slow_source").trials
    assert [t.state.name for t in trials] == ["FAIL", "COMPLETE"] and trials[0].user_attrs["interrupted"]
    assert trials[1].params == left.params
    assert (out / "0.interrupted" / "episodes.parquet.tmp").exists() and not (out / "0").exists()
    assert json.loads((out / "collection.json").read_text())["jobs"] == [1]  # the moved folder is no job


def test_a_trial_whose_job_finished_before_the_kill_is_told_from_its_record(tmp_path):
    optuna = pytest.importorskip("optuna")
    from omegaconf import OmegaConf

    from dribble.optuna_sweeper import StudySweeper
    from dribble.study_storage import open_storage

    url = f"sqlite:///{tmp_path / 'optuna.db'}"
    study = optuna.create_study(study_name="s", storage=url)
    space = {"x": optuna.distributions.FloatDistribution(0.0, 1.0)}
    study.ask(space)  # trial 0: its job finished before the kill
    killed = study.ask(space)  # trial 1: its job did not
    (tmp_path / "0").mkdir()
    (tmp_path / "0" / "job.json").write_text(json.dumps({"status": "ok", "objective": 0.25}))
    (tmp_path / "1").mkdir()
    sweeper = StudySweeper()
    sweeper.config, sweeper.db = OmegaConf.create({"hydra": {"sweeper": {}}}), open_storage(url)
    sweeper.recover(study, tmp_path)
    trials = study.trials
    assert trials[0].state.name == "COMPLETE" and trials[0].value == 0.25
    assert trials[1].state.name == "FAIL" and trials[1].user_attrs["interrupted"]
    assert trials[2].state.name == "WAITING"  # asked again, next
    assert trials[2].system_attrs["fixed_params"] == killed.params
    assert (tmp_path / "1.interrupted").is_dir() and (tmp_path / "0").is_dir()


@pytest.mark.slow
def test_a_sweep_with_no_objective_is_refused_before_any_trial(tmp_path):
    pytest.importorskip("optuna")
    out = tmp_path / "study"
    proc = dribble(tmp_path, *TUNE_SLOW, "objective.name=null", "hydra.sweeper.n_trials=2", f"hydra.sweep.dir={out}")
    assert proc.returncode != 0
    assert "objective.name" in proc.stderr and "table2_row or fitness" in proc.stderr
    assert not list(out.glob("[0-9]*"))


@pytest.mark.slow
def test_a_learning_trial_is_pruned_between_runs(tmp_path):
    pytest.importorskip("optuna")
    out = tmp_path / "study"
    # a pruner that stops every trial at its second run (F > 0 always): each job keeps 2 of its 3 runs
    proc = dribble(tmp_path, *TUNE_DL, "hydra.sweeper.n_trials=2", f"hydra.sweep.dir={out}",
                   "hydra.sweeper.pruner._target_=optuna.pruners.ThresholdPruner", "~hydra.sweeper.pruner.n_startup_trials",
                   "+hydra.sweeper.pruner.upper=0.0", "hydra.sweeper.pruner.n_warmup_steps=2")
    assert proc.returncode == 0, proc.stderr[-3000:]
    trials = load_study(out, "tune_dl").trials
    assert [t.state.name for t in trials] == ["PRUNED", "PRUNED"]
    for t in trials:
        assert sorted(t.intermediate_values) == [1, 2] and t.user_attrs["pruned_after_runs"] == 2
        record = json.loads((out / str(t.number) / "job.json").read_text())
        assert record["pruned_after_runs"] == 2 and sorted(record["scores"]) == ["0", "1"]
        assert record["objective"] == pytest.approx(t.intermediate_values[2])  # its score over the runs it kept
        table = pd.read_parquet(out / str(t.number) / "episodes.parquet", columns=["run"])
        assert sorted(table["run"].unique()) == [0, 1]
    assert yaml.safe_load((out / "optimization_results.yaml").read_text())["trials"]["pruned"] == 2
    assert pd.read_csv(out / "study.csv")["pruned_after_runs"].tolist() == [2, 2]
    assert "| 2 runs |" in (out / "study.md").read_text() and "## Best trial" not in (out / "study.md").read_text()
    # the same folder under another study with no pruner: a pruned job is no complete job, it is redone
    proc = dribble(tmp_path, *TUNE_DL, "hydra.sweeper.n_trials=2", f"hydra.sweep.dir={out}", "hydra.sweeper.pruner=null",
                   "hydra.sweeper.study_name=again")
    assert proc.returncode == 0, proc.stderr[-3000:]
    again = load_study(out, "again").trials
    assert [t.state.name for t in again] == ["COMPLETE", "COMPLETE"]
    assert all(sorted(t.intermediate_values) == [1, 2, 3] for t in again)


@pytest.mark.slow
def test_the_pruner_is_not_asked_after_the_last_run(tmp_path):
    pytest.importorskip("optuna")
    out = tmp_path / "study"
    # a pruner that would stop every trial from its second run; with two runs there is nothing left to stop
    proc = dribble(tmp_path, *TUNE_DL, "runs=2", "hydra.sweeper.n_trials=1", f"hydra.sweep.dir={out}",
                   "hydra.sweeper.pruner._target_=optuna.pruners.ThresholdPruner", "~hydra.sweeper.pruner.n_startup_trials",
                   "+hydra.sweeper.pruner.upper=0.0", "hydra.sweeper.pruner.n_warmup_steps=2")
    assert proc.returncode == 0, proc.stderr[-3000:]
    (trial,) = load_study(out, "tune_dl").trials
    assert trial.state.name == "COMPLETE" and sorted(trial.intermediate_values) == [1, 2]


@pytest.mark.slow
def test_without_a_pruner_a_learning_trial_trains_every_run(tmp_path):
    pytest.importorskip("optuna")
    out = tmp_path / "study"
    # a relative sweep folder and jobs run inside their own folders: they still find the study's database
    proc = dribble(tmp_path, *TUNE_DL, "hydra.sweeper.n_trials=2", "hydra.sweeper.pruner=null", "hydra.sweep.dir=study",
                   "hydra.job.chdir=true")
    assert proc.returncode == 0, proc.stderr[-3000:]
    trials = load_study(out, "tune_dl").trials
    assert [t.state.name for t in trials] == ["COMPLETE", "COMPLETE"]
    assert all(sorted(t.intermediate_values) == [1, 2, 3] for t in trials)  # reported after every run
    for t in trials:
        record = json.loads((out / str(t.number) / "job.json").read_text())
        assert "pruned_after_runs" not in record and len(record["scores"]) == 3
        assert record["objective"] == pytest.approx(t.value)


def test_the_search_space_in_hydras_grammar():
    d = pytest.importorskip("optuna.distributions")
    from dribble.optuna_sweeper import search_space

    space, fixed = search_space({"a": "interval(0.1, 0.9)", "b": "int(interval(1, 5))", "c": "tag(log, interval(1e-3, 1.0))",
                                 "d": "range(2, 10, 3)", "e": "choice(x, y)"}, ["runs=3", "a=interval(0.2, 0.3)"])
    assert space["a"] == d.FloatDistribution(0.2, 0.3)  # the command line's sweep wins
    assert space["b"] == d.IntDistribution(1, 5)
    assert space["c"] == d.FloatDistribution(1e-3, 1.0, log=True)
    assert space["d"] == d.IntDistribution(2, 8, step=3)
    assert space["e"] == d.CategoricalDistribution(["x", "y"])
    assert fixed == ["runs=3"]


@pytest.mark.parametrize("params, key", [({"learner.alpha": "0.5"}, "hydra.sweeper.params.learner.alpha"),
                                         ({"learner.alpha": "range(1.5, 0.5)"}, "hydra.sweeper.params.learner.alpha")])
def test_a_search_space_that_is_no_sweep_is_refused_by_key(params, key):
    pytest.importorskip("optuna")
    from dribble.optuna_sweeper import search_space

    with pytest.raises(ConfigError, match=key):
        search_space(params, [])


def test_a_bad_direction_is_refused_by_key():
    from dribble.optuna_sweeper import StudySweeper

    with pytest.raises(ConfigError, match="hydra.sweeper.direction.*minimize or maximize"):
        StudySweeper(direction="down")
