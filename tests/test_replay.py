"""``dribble-replay``: a stored policy rebuilt from its metadata, one greedy episode, drawn."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from dribble import replay
from dribble.interfaces import TERMINATIONS
from dribble.identity import plugin_container
from dribble.measures import STEPS, TERM
from dribble.results import save_policy
from dribble.runner import build, generic_episodes, run_episodes
from dribble.schedules import epsilon


def trained_policy(cfg, path, episodes=4):
    """A policy file as a job writes it: the learner's arrays, the plugin configs in the metadata."""
    p = build(cfg)
    rng = np.random.default_rng(5)
    p.simulator.np_random = np.random.default_rng(6)
    p.learner.begin_run(rng)
    eps = epsilon(p.learner.cfg.episodes, p.learner.cfg.eps_kappa, p.learner.cfg.eps_offset)[:episodes]
    stats = run_episodes(p, None, eps, eps, True, rng, 100)
    save_policy(path, {**p.learner.policy(), "train_stats": stats},
                {"config": plugin_container(cfg), "seed": 0, "run": 2, "method": "test method"})
    return path


@pytest.fixture(scope="module")
def policy(tmp_path_factory, compose_config):
    return trained_policy(compose_config("simulator.noise=0.05"), tmp_path_factory.mktemp("policy") / "run_2.npz")


def test_the_episode_is_the_loaded_policy_acting_greedily(policy):
    """The replay's episode is the runner's greedy, frozen episode from the same streams."""
    from dribble.results import load_policy

    arrays, meta = load_policy(policy)
    traj = replay.run_episode(replay.rebuild(meta), arrays, seed=3)
    p = replay.rebuild(meta)
    world, agents = np.random.SeedSequence(3).spawn(2)
    p.simulator.np_random = np.random.default_rng(world)
    p.learner.begin_run(np.random.default_rng(agents))
    p.learner.load_policy(arrays)
    stats = generic_episodes(p.simulator, p.learner, np.zeros(1), np.zeros(1), False)
    assert traj.steps == stats[0, STEPS]
    assert traj.termination == TERMINATIONS[int(stats[0, TERM])]
    assert traj.robot.shape == (traj.steps + 1, 3) and traj.ball.shape == (traj.steps + 1, 2)
    assert traj.robot[0, 0] == pytest.approx(0.2, abs=0.1) and traj.ball[0, 0] == 250.0  # the start of MODEL.md


def test_same_seed_same_episode_other_seed_or_noise_another(policy):
    from dribble.results import load_policy

    arrays, meta = load_policy(policy)
    a = replay.run_episode(replay.rebuild(meta), arrays, seed=1)
    b = replay.run_episode(replay.rebuild(meta), arrays, seed=1)
    c = replay.run_episode(replay.rebuild(meta), arrays, seed=2)
    d = replay.run_episode(replay.rebuild(meta, noise=0.3), arrays, seed=1)
    np.testing.assert_array_equal(a.robot, b.robot)
    assert not np.array_equal(a.robot[:20], c.robot[:20])
    assert not np.array_equal(a.robot[:20], d.robot[:20])


def test_command_writes_the_plot_and_the_animation(policy, tmp_path, capsys):
    assert replay.main([str(policy), "--seed", "4", "--out", str(tmp_path), "--frames", "6", "--fps", "5"]) == 0
    out = capsys.readouterr().out
    assert "wrote" in out and "after" in out and "t_DP" in out
    png, gif = tmp_path / "run_2_replay_seed4.png", tmp_path / "run_2_replay_seed4.gif"
    with Image.open(png) as im:
        assert im.size[0] > 1000 and im.size[1] > 600
    with Image.open(gif) as im:
        assert im.n_frames == 6


def test_title_names_the_termination_reason(policy):
    from dribble.results import load_policy

    arrays, meta = load_policy(policy)
    traj = replay.run_episode(replay.rebuild(meta), arrays, seed=0)
    text = replay.title(traj, "label")
    assert replay.REASONS[traj.termination] in text and f"{traj.steps} steps" in text
    assert f"%t_FS = {traj.pct_t_fs:.1f}" in text


def test_a_centralized_policy_replays(compose_config, tmp_path):
    path = trained_policy(compose_config("learner=centralized"), tmp_path / "run_0.npz", episodes=2)
    assert replay.main([str(path), "--no-animation", "--name", "c"]) == 0
    assert (tmp_path / "c.png").exists() and not (tmp_path / "c.gif").exists()


def test_a_file_that_is_not_a_policy_is_refused(tmp_path, capsys):
    bad = tmp_path / "x.npz"
    bad.write_bytes(b"not a zip")
    assert replay.main([str(bad)]) == 1
    assert "not a readable policy file" in capsys.readouterr().err


@pytest.mark.slow
def test_runs_as_a_module(policy, tmp_path):
    out = subprocess.run([sys.executable, "-m", "dribble.replay", str(policy), "--out", str(tmp_path), "--no-animation"],
                         capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stderr[-2000:]
    assert (tmp_path / "run_2_replay_seed0.png").exists()


def test_titles_name_the_run_as_its_file_and_the_tables_do(policy, tmp_path, monkeypatch):
    """run_2.npz (run 2 in its metadata, the tables' `run` column and job.json's best_run) is "run 2"."""
    labels = []
    real = replay.title
    monkeypatch.setattr(replay, "title", lambda traj, label: labels.append(label) or real(traj, label))
    assert replay.main([str(policy), "--out", str(tmp_path), "--frames", "3"]) == 0
    assert len(labels) >= 2  # the plot's title and the animation's (set again with each frame)
    assert all(", run 2," in label and "run 3" not in label for label in labels)


def test_a_second_replay_into_the_same_folder_is_refused_and_the_first_kept(policy, tmp_path, capsys):
    args = [str(policy), "--out", str(tmp_path), "--frames", "3", "--name", "r"]
    assert replay.main([*args, "--seed", "1"]) == 0
    png, gif = tmp_path / "r.png", tmp_path / "r.gif"
    before = {p: p.read_bytes() for p in (png, gif)}
    capsys.readouterr()
    assert replay.main([*args, "--seed", "2"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("dribble-replay: error: ")
    assert str(png) in err and str(gif) in err and "--force" in err and "--out" in err
    assert {p: p.read_bytes() for p in (png, gif)} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.gif", "r.png"]  # nothing else written

    assert replay.main([*args, "--seed", "2", "--force"]) == 0
    assert png.read_bytes() != before[png] and gif.read_bytes() != before[gif]  # another episode drawn
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.gif", "r.png"]


def test_only_the_files_a_replay_would_write_are_refused(policy, tmp_path, capsys):
    assert replay.main([str(policy), "--out", str(tmp_path), "--name", "r", "--no-animation"]) == 0
    png = (tmp_path / "r.png").read_bytes()
    (tmp_path / "q.gif").write_bytes(b"an earlier animation")
    assert replay.main([str(policy), "--out", str(tmp_path), "--name", "q", "--no-animation"]) == 0  # no GIF asked
    assert (tmp_path / "q.gif").read_bytes() == b"an earlier animation"
    capsys.readouterr()
    assert replay.main([str(policy), "--out", str(tmp_path), "--name", "r", "--frames", "3"]) == 1
    err = capsys.readouterr().err
    assert str(tmp_path / "r.png") in err and "r.gif" not in err
    assert not (tmp_path / "r.gif").exists() and (tmp_path / "r.png").read_bytes() == png


def test_a_replay_that_lost_the_race_leaves_the_winners_file(policy, tmp_path, monkeypatch):
    """The file appears between the check and the move: the move refuses too, and cleans up."""
    real = replay.plot_trajectory

    def racing(traj, path, label=""):
        (tmp_path / "r.png").write_bytes(b"the other replay's")
        return real(traj, path, label)

    monkeypatch.setattr(replay, "plot_trajectory", racing)
    with pytest.raises(replay.ReplayExists):
        replay.replay(policy, out=tmp_path, stem="r", animation=False)
    assert (tmp_path / "r.png").read_bytes() == b"the other replay's"
    assert [p.name for p in tmp_path.iterdir()] == ["r.png"]


def test_a_jobs_replay_goes_into_the_jobs_replays_folder_not_its_policies(tmp_path):
    job = tmp_path / "job"
    (job / "policies").mkdir(parents=True)
    (job / "job.json").write_text("{}")
    assert replay.default_out(job / "policies" / "run_0.npz") == job / "replays"
    assert replay.default_out(tmp_path / "store" / "ab" / "run_0.npz") == tmp_path / "store" / "ab"  # not a job's
