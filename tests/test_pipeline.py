"""One real sweep end to end: ``dribble experiment=table2`` -> collect -> figures -> Table 2 -> summary.

A short sweep (30 training episodes, 2 runs, 10 test episodes) in a subprocess, into tmp_path;
the experiment commands also compose with the profile and launcher overrides.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from dribble import reference
from dribble.results import load_table, read_json

TABLE2_METHODS = {"DL zeros", "CoSh pessimistic", "NASh optimistic", "Best source", "Fast source", "Slow source",
                  "RL-FLC"}


def dribble(tmp_path: Path, *overrides: str) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("dribble")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "dribble"]
    env = {**os.environ, "HYDRA_FULL_ERROR": "1"}
    return subprocess.run([*cmd, *overrides], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pipeline")
    out = tmp / "sweep"
    proc = dribble(tmp, "experiment=table2", "learner.episodes=30", "runs=2", "evaluate.episodes=10",
                   "evaluate.window=[5,10]", f"hydra.sweep.dir={out}", f"store={tmp / 'store'}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


@pytest.mark.slow
def test_every_job_of_the_sweep_is_collected(sweep):
    jobs = pd.read_csv(sweep / "jobs.csv")
    assert len(jobs) == 7 and (jobs["status"] == "ok").all()
    episodes = load_table(sweep / "episodes.parquet")
    assert set(episodes["method"]) == TABLE2_METHODS
    train = episodes[episodes["phase"] == "train"]
    # Sources do not learn; every learning method trains runs 0 and 1 for 30 episodes each.
    assert set(train["method"]) == TABLE2_METHODS - {"Best source", "Fast source", "Slow source"}
    assert (train.groupby("method")["run"].nunique() == 2).all()
    assert (train.groupby(["method", "run"]).size() == 30).all()
    test = episodes[episodes["phase"] == "test"]
    # evaluate.runs=all: each learned method's two runs are tested, each source once (as run 0)
    runs = test.groupby("method", observed=True)["run"].unique().map(sorted)
    assert runs.to_dict() == {m: ([0] if m.endswith("source") else [0, 1]) for m in TABLE2_METHODS}
    assert (test.groupby(["method", "run"], observed=True).size() == 10).all()
    assert (test["noise"] == 0.15).all()
    assert set(jobs["family"]) == {"DL", "CoSh", "NASh", "source", "RL-FLC"}  # what each job's learner says
    assert not (sweep / "episodes.csv").exists()  # the text table only when asked (collect.csv=true)


@pytest.mark.slow
def test_collect_csv_writes_the_text_table_and_a_later_collection_without_it_removes_it(sweep, tmp_path):
    import shutil

    from dribble.collect import collect

    copy = tmp_path / "sweep"
    shutil.copytree(sweep, copy)
    collect(copy, figures=False, csv=True)
    text = pd.read_csv(copy / "episodes.csv")
    assert len(text) == len(load_table(copy / "episodes.parquet")) and list(text.columns)[0] == "job"
    # with a text copy the rows go through frames, without it as arrow columns: the same file, byte for byte
    through_frames = (copy / "episodes.parquet").read_bytes()
    collect(copy, figures=False)
    assert not (copy / "episodes.csv").exists()  # no stale text table beside a newer parquet one
    assert (copy / "episodes.parquet").read_bytes() == through_frames == (sweep / "episodes.parquet").read_bytes()


@pytest.mark.slow
def test_table2_is_computed_from_the_test_window(sweep):
    table = pd.read_csv(sweep / "table2.csv")
    assert list(table.columns) == [*reference.TABLE2_COLUMNS, "protocol"]
    assert set(table["protocol"]) == {"test 5..10"}
    per_row = pd.read_csv(sweep / "table2_per_row.csv").set_index("method")
    assert per_row.loc["CoSh pessimistic", "protocol"] == "learning 21..30"  # as the paper's CoSh row was made
    assert (per_row.drop("CoSh pessimistic")["protocol"] == "test 5..10").all()
    assert set(table["method"]) == TABLE2_METHODS == set(reference.table2()["method"])
    episodes = load_table(sweep / "episodes.parquet")
    # each row is the test of the job's best run, the run its job.json names (the report finds it by the same rule)
    best = {r["method"]: r["best_run"] for r in (read_json(p) for p in sweep.glob("*/job.json"))}
    tested = episodes[(episodes["phase"] == "test") & episodes["episode"].between(5, 10)]
    window = tested[tested["run"] == tested["method"].astype(str).map(best)]
    expected = window.groupby("method", observed=True)["t_dp"].agg(["mean", "std"])
    assert len(expected) == 7
    got = table.set_index("method")
    for method, row in expected.iterrows():
        assert got.loc[method, "t_dp_s"] == pytest.approx(row["mean"], abs=1e-3)
        assert got.loc[method, "t_dp_sd"] == pytest.approx(row["std"], abs=1e-3)
    md = (sweep / "table2.md").read_text()
    assert "| NASh optimistic |" in md and "47.49 ± 0.61" in md  # the paper's value beside ours
    assert "| NASh optimistic | test 5..10 | 2 (2) | 47.49 |" in md  # over runs: 2 runs, both tested


@pytest.mark.slow
def test_the_figures_the_sweep_supports_are_drawn(sweep):
    for name in ("fig2_dl", "fig3_transfer", "fig5_best"):
        assert (sweep / f"{name}.png").stat().st_size > 10_000
        assert (sweep / f"{name}.pdf").exists()
    assert not (sweep / "fig4_sources.png").exists()  # table2 transfers from the best source only


@pytest.mark.slow
def test_the_summary_checks_the_papers_claims(sweep):
    text = (sweep / "summary.md").read_text()
    assert "## Time to threshold" in text and "## Claims of the paper" in text
    # The sweep holds the three sources' test rows, so their ordering is checked, not skipped.
    claim = next(line for line in text.splitlines() if "Sources: the fast source" in line)
    assert "not checked" not in claim


@pytest.mark.parametrize("experiment, jobs", [("exp1_dl", 3), ("exp2_cosh", 3), ("exp3_nash", 3),
                                              ("exp4_sources", 6), ("table2", 7), ("paper", 17)])
def test_experiments_compose_with_profile_and_launcher_overrides(compose_config, experiment, jobs):
    cfg = compose_config(f"experiment={experiment}", "profile=paper", "hydra/launcher=joblib", hydra=True)
    assert cfg.hydra.mode.name == "MULTIRUN"
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher")
    methods = [m.strip() for m in str(cfg.hydra.sweeper.params.method).split(",")]
    assert len(methods) == jobs and len(set(methods)) == jobs
    assert cfg.experiment_name == experiment and cfg.runs == 10  # the paper profile's run count
    assert cfg.evaluate.enabled == (experiment in ("table2", "paper"))


@pytest.mark.parametrize("method, noise, plugins", [
    ("dl_zeros", 0.05, ("decentralized", "zeros", "none", "best")),
    ("cosh_pessimistic", 0.1, ("decentralized", "pessimistic", "cosh", "best")),
    ("nash_optimistic_slow", 0.1, ("decentralized", "optimistic", "nash", "slow")),
    ("fast_source", 0.1, ("source_only", "zeros", "none", "fast")),
    ("rl_flc", 0.05, ("rl_flc", "zeros", "none", "best")),
])
def test_a_method_sets_its_plugins_and_learning_noise(compose_config, method, noise, plugins):
    cfg = compose_config(f"method={method}", "profile=paper")
    assert (cfg.learner.name, cfg.q_init.name, cfg.transfer.name, cfg.source.name) == plugins
    assert cfg.simulator.noise == noise
    assert cfg.learner.gamma == 0.995  # the profile still applies under the method


@pytest.mark.slow
@pytest.mark.faults
def test_a_collection_lists_what_it_wrote_and_a_failed_one_leaves_nothing_stale(sweep, tmp_path, monkeypatch):
    import json
    import shutil

    import dribble.report
    from dribble.collect import MANIFEST, collect
    from dribble.results import file_digest

    copy = tmp_path / "sweep"
    shutil.copytree(sweep, copy)
    manifest = json.loads((copy / MANIFEST).read_text())
    assert manifest["status"] == "complete" and manifest["ok"] == manifest["jobs"] == list(range(7))
    assert {"jobs.csv", "episodes.parquet", "summary.md", "table2.csv", "claims.csv"} <= set(manifest["files"])
    assert all(file_digest(copy / n) == d for n, d in manifest["files"].items())
    (copy / ".summary.md.abc123.tmp").write_text("half a file")  # a write killed before its rename

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device", str(copy / "summary.md"))

    monkeypatch.setattr(dribble.report, "report", broken)
    with pytest.raises(OSError):
        collect(copy, figures=False)
    assert json.loads((copy / MANIFEST).read_text())["status"] == "writing"  # says it is not a whole collection
    left = {p.name for p in copy.iterdir() if p.is_file()}
    assert not left & {"summary.md", "claims.csv", "table2.csv", ".summary.md.abc123.tmp"}  # nothing of before
    monkeypatch.undo()
    collect(copy, figures=False)
    again = json.loads((copy / MANIFEST).read_text())
    assert again["status"] == "complete" and set(again["files"]) == set(manifest["files"]) - {
        n for n in manifest["files"] if n.endswith((".png", ".pdf"))}  # figures=false draws none
    assert not any(n.endswith((".png", ".pdf")) for n in {p.name for p in copy.iterdir()})
