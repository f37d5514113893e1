"""``learner=centralized``: one SARSA(lambda) agent over the joint action, on both paths."""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from dribble import registry
from dribble.config import ConfigError
from dribble.runner import build, choose_engine
from dribble.runner import train as run_train
from dribble_plugins.learners import sarsa
from dribble_plugins.learners.centralized import CentralizedConfig, CentralizedLearner, trace_capacity
from dribble_plugins.learners.config import SarsaConfig
from dribble_plugins.learners.decentralized import DecentralizedConfig


def train(cfg, engine: str, episodes: int, seed: int = 0):
    """Stats and final table of the first ``episodes`` episodes of run 0 on ``engine``."""
    p = build(cfg)
    fast = choose_engine(p, engine)
    stats = run_train(p, fast, seed, 0, 2, episodes)  # chunks of 2: traces carry over
    return stats, p.learner.W.copy(), p


def test_registered_with_every_decentralized_field():
    entry = registry.get("learner", "centralized")
    assert entry.cls is CentralizedLearner and issubclass(entry.config_cls, SarsaConfig)
    names = {f.name for f in dataclasses.fields(DecentralizedConfig)}
    assert names == {f.name for f in dataclasses.fields(CentralizedConfig)}


def test_one_table_over_the_joint_action(compose_config):
    p = build(compose_config("learner=centralized"))
    L = p.learner
    assert L.n_joint == 17 ** 3 == 4913
    p.learner.begin_run(np.random.default_rng(0))
    assert L.W.shape == (1, 13 * 7 * 7, 4913)
    assert L.W.nbytes == 637 * 4913 * 8


def test_joint_index_round_trip(compose_config):
    L = build(compose_config("learner=centralized", "learner.actions.vy.n=5", "learner.actions.vtheta.n=3")).learner
    seen = set()
    for ax in range(17):
        for ay in range(5):
            for ath in range(3):
                a = L.joint_index(ax, ay, ath)
                assert L.components(a) == (ax, ay, ath)
                seen.add(a)
    assert seen == set(range(17 * 5 * 3))


def test_source_index_combines_the_three_nearest_actions(compose_config):
    L = build(compose_config("learner=centralized", "transfer=cosh")).learner
    # vx 0:6.25:100, vy -40:5:40, vtheta -40:5:40; out-of-range speeds clip to the grid's ends
    assert L._source_index(np.array([12.5, -40.0, 40.0])) == L.joint_index(2, 0, 16)
    assert L._source_index(np.array([500.0, 3.0, -100.0])) == L.joint_index(16, 9, 0)


def test_first_update_is_alpha_times_the_summed_reward(compose_config):
    """Q = 0, one transition: Q(s, a) += alpha (r_x + r_y + r_theta + gamma * 0)."""
    p = build(compose_config("learner=centralized"))
    L = p.learner
    L.begin_run(np.random.default_rng(1))
    obs = np.array([100.0, 0.0, 0.0])
    L.begin_episode(obs, 0.5, 0.5, True)
    f, a = int(L.feat[0][0]), L.act
    L.step(np.array([300.0, 20.0, -20.0]), np.array([-1.5, 2.0, -1.0]))
    assert L.W[0, f, a] == pytest.approx(0.5 * (-1.5 + 2.0 - 1.0))
    assert np.count_nonzero(L.W) == 1


CASES = {
    "dl": (["learner=centralized", "simulator.noise=0.05"], 6),
    "cosh_textbook": (["learner=centralized", "transfer=cosh", "simulator.noise=0.1", "q_init=optimistic",
                       "learner.reset_traces=true", "learner.bootstrap_terminal=false"], 3),
    "rbf": (["learner=centralized", "learner.features=rbf", "learner.actions.vx.n=5", "learner.actions.vy.n=5",
             "learner.actions.vtheta.n=5", "learner.gamma=0.995"], 4),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_and_reference_paths_agree_bit_for_bit(compose_config, case):
    overrides, episodes = CASES[case]
    cfg = compose_config(*overrides)
    stats_fast, W_fast, p = train(cfg, "fast", episodes)
    assert choose_engine(p, "auto") is not None  # the built-ins take the compiled path
    stats_ref, W_ref, _ = train(cfg, "reference", episodes)
    assert stats_fast[:, 0].sum() > 50  # the comparison covers real episodes
    np.testing.assert_array_equal(stats_fast, stats_ref)
    np.testing.assert_array_equal(W_fast, W_ref)
    assert np.count_nonzero(W_fast) > 10


def test_the_lazy_trace_update_is_refused_naming_the_key(compose_config):
    with pytest.raises(ConfigError, match=r"learner.trace_update='lazy': expected eager with learner=centralized"):
        build(compose_config("learner=centralized", "learner.trace_update=lazy"))


def test_nash_is_refused_naming_the_transfer(compose_config):
    with pytest.raises(ConfigError, match=r"transfer.name='nash': expected none, cosh"):
        build(compose_config("learner=centralized", "transfer=nash"))


def test_a_plain_python_transfer_takes_the_generic_path(compose_config):
    p = build(compose_config("learner=centralized", "transfer=ppr"))
    assert choose_engine(p, "auto") is None
    with pytest.raises(ConfigError, match="engine='fast'"):
        choose_engine(p, "fast")
    stats, W, _ = train(compose_config("learner=centralized", "transfer=ppr", "simulator.noise=0.1"), "auto", 2)
    assert len(stats) == 2 and np.isfinite(W).all()


@pytest.mark.parametrize("k_max, gl, cutoff", [(1, 0.9, 1e-4), (27, 0.9 * 0.995, 1e-4), (8, 0.5, 0.3), (1, 0.97, 1e-5)])
def test_trace_list_never_outgrows_its_capacity(k_max, gl, cutoff):
    """The compiled path allocates ``trace_capacity`` slots; the worst case (new features every step)
    must fit, since numba does not check bounds."""
    n_features, n_actions = 4000, 30  # a step revisits no (feature, action) of a live trace
    cap = trace_capacity(k_max, gl, cutoff, n_features, n_actions)
    assert cap < n_features * n_actions
    t = sarsa.sparse_traces(1, n_features, n_actions)
    W = np.zeros((1, n_features, n_actions))
    peak = 0
    lifetime = int(np.log(cutoff) / np.log(gl)) + 1
    for step in range(2 * lifetime + 10):  # past the steady state, where marks and drops balance
        first = (step * k_max) % n_features
        idx = (first + np.arange(k_max)) % n_features
        sarsa.mark(0, idx, np.ones(k_max), k_max, step % n_actions, t)
        peak = max(peak, int(t.count[0]))
        sarsa.apply(0, W, 0.1, gl, cutoff, t)
    assert peak <= cap
    assert peak > cap - 3 * k_max  # and the bound is tight (at most the rounding margin)


def test_no_decay_keeps_room_for_the_whole_table():
    assert trace_capacity(1, 1.0, 1e-4, 637, 4913) == 637 * 4913
    assert trace_capacity(1, 0.9, 0.0, 637, 4913) == 637 * 4913


@pytest.mark.slow
def test_the_experiment_runs_both_learners(tmp_path):
    cmd = [sys.executable, "-m", "dribble", "experiment=centralized", "runs=1", "learner.episodes=4",
           f"hydra.sweep.dir={tmp_path}/sweep", "store=null", "figures=false"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    methods = {json.loads((tmp_path / "sweep" / str(n) / "job.json").read_text())["method"] for n in (0, 1)}
    assert "DL zeros" in methods and any("entralized" in m for m in methods)
    assert (tmp_path / "sweep" / "0" / "policies" / "run_0.npz").exists()
