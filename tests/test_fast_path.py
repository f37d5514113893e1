"""The compiled path and the reference path give the same numbers, bit for bit.

Each case trains one run as a job does (``run_streams(seed, run)``, eps schedule, chunks), then
runs the test protocol on the frozen tables (NOISE 0.15, eps = 0, beta decaying from 1), once
with ``engine=fast`` and once with ``engine=reference``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from dribble import registry
from dribble.config import ConfigError, PluginConfig
from dribble.interfaces import Transfer
from dribble.runner import at_noise, build, choose_engine, run_test_protocol, train

TEST_EPISODES = 12


@dataclass
class Outcome:
    train: np.ndarray  # raw per-episode statistics of training
    W: np.ndarray  # the tables after training
    test: np.ndarray  # raw statistics of the test protocol
    W_after_test: np.ndarray


def run(cfg, engine: str, seed: int = 0, run_index: int = 0, chunk: int = 100) -> Outcome:
    """One training run and its test, as ``dribble.job.Job`` drives them."""
    p = build(cfg)
    fast = choose_engine(p, engine)
    assert (fast is None) == (engine == "reference")
    stats = train(p, fast, seed, run_index, chunk) if p.learner.trains() else np.zeros((0, 7))
    policy = {k: np.array(v) for k, v in p.learner.policy().items()}  # the tables the agents read
    tp = at_noise(p, 0.15)  # the test protocol's simulator
    test = run_test_protocol(tp, choose_engine(tp, engine), seed, run_index, policy, TEST_EPISODES, 23.965858, 1, chunk)
    return Outcome(stats, policy["W"], test, np.array(p.learner.policy()["W"]))


def assert_identical(a: Outcome, b: Outcome) -> None:
    assert a.train.shape == b.train.shape
    if len(a.train):
        bad = np.nonzero((a.train != b.train).any(axis=1))[0]
        assert not len(bad), f"training episode {bad[0] + 1} differs: {a.train[bad[0]]} vs {b.train[bad[0]]}"
    assert np.array_equal(a.W, b.W), f"Q tables differ in {np.count_nonzero(a.W != b.W)} entries"
    assert np.array_equal(a.test, b.test)
    assert np.array_equal(a.W_after_test, b.W_after_test)
    assert np.array_equal(a.W, a.W_after_test)  # the test protocol never updates


NASH = ["transfer=nash", "q_init=optimistic", "simulator.noise=0.1"]
CASES = {
    "dl_zeros": (["q_init=zeros"], 40),
    "dl_textbook": (["learner.reset_traces=true", "learner.bootstrap_terminal=false"], 40),
    "cosh_pessimistic": (["transfer=cosh", "q_init=pessimistic", "simulator.noise=0.1"], 40),
    "nash_optimistic": (NASH, 40),
    "nash_softmax": (NASH + ["transfer.source_branch=softmax"], 40),
    "nash_own_eps_greedy": (NASH + ["transfer.own_branch=eps_greedy"], 40),
    "nash_softmax_eps_greedy": (NASH + ["transfer.source_branch=softmax", "transfer.own_branch=eps_greedy"], 40),
    "cosh_fast_source": (["transfer=cosh", "source=fast", "simulator.noise=0.1"], 30),
    "rl_flc": (["learner=rl_flc"], 20),
    "rl_flc_rho_lookup": (["learner=rl_flc", "learner.test_lookup=rho"], 20),
    "cosh_own_gaussian": (["transfer=cosh", "q_init=pessimistic", "simulator.noise=0.1", "transfer.own_branch=gaussian"],
                          40),
    "nash_ball_line": (NASH + ["simulator.ball_line_goal=true"], 40),
    "dl_sum_penalty": (["simulator.rx_penalty=sum"], 40),
    "source_only": (["learner=source_only", "source=slow", "simulator.noise=0.1"], 40),
    "paper_rbf": (["profile=paper", "transfer=nash", "q_init=optimistic", "simulator.noise=0.1"], 25),
    # the eager trace update (the cases above run the default, lazy): both paths run the same eager functions
    "dl_eager": (["q_init=zeros", "learner.trace_update=eager"], 40),
    "dl_textbook_eager": (["learner.reset_traces=true", "learner.bootstrap_terminal=false",
                           "learner.trace_update=eager"], 40),
    "nash_eager": (NASH + ["learner.trace_update=eager"], 40),
    "rl_flc_eager": (["learner=rl_flc", "learner.trace_update=eager"], 20),
    "paper_rbf_eager": (["profile=paper", "transfer=nash", "q_init=optimistic", "simulator.noise=0.1",
                         "learner.trace_update=eager"], 25),
}


@pytest.mark.parametrize("case", CASES)
def test_fast_and_reference_paths_are_bit_identical(compose_config, case):
    overrides, episodes = CASES[case]
    cfg = compose_config(*overrides, f"learner.episodes={episodes}")
    fast, reference = run(cfg, "fast"), run(cfg, "reference")
    assert_identical(fast, reference)
    assert fast.test[:, 0].sum() > 0


def test_paper_profile_uses_rbf_features_on_the_fast_path(compose_config):
    cfg = compose_config("profile=paper", "learner.episodes=5")
    p = build(cfg)
    assert p.learner.cfg.features == "rbf" and p.learner.k_max > 1
    assert choose_engine(p, "auto") is not None


@pytest.mark.parametrize("overrides", [["q_init=zeros"], ["profile=paper"], ["learner.trace_update=eager"],
                                       ["profile=paper", "learner.trace_update=eager"]],
                         ids=["onehot", "rbf", "onehot_eager", "rbf_eager"])
def test_results_do_not_depend_on_the_chunk_size(compose_config, overrides):
    cfg = compose_config(*overrides, "learner.episodes=30")
    whole = run(cfg, "fast", chunk=100)
    for chunk in (1, 7):
        assert_identical(run(cfg, "fast", chunk=chunk), whole)
    assert_identical(run(cfg, "reference", chunk=7), whole)


def test_different_seeds_and_runs_give_different_results(compose_config):
    cfg = compose_config("transfer=cosh", "simulator.noise=0.1", "learner.episodes=30")
    base = run(cfg, "fast", seed=0)
    for other in (run(cfg, "fast", seed=1), run(cfg, "fast", seed=0, run_index=1)):
        assert not np.array_equal(base.train, other.train)
        assert not np.array_equal(base.W, other.W)
    assert_identical(run(cfg, "fast", seed=0), base)  # and the same seed repeats


def test_engine_names_are_checked(compose_config):
    p = build(compose_config("learner.episodes=5"))
    with pytest.raises(ConfigError, match="engine"):
        choose_engine(p, "turbo")


# -- a plugin written in plain Python ------------------------------------------------------

@dataclass
class PyCoShConfig(PluginConfig):
    name: str = "test_py_cosh"


class PyCoSh(Transfer):
    """CoSh in plain Python (no kernel spec), drawing the same random numbers as the built-in."""

    def select(self, q, src, eps, beta, first, rng):
        if not first and rng.random() < beta:
            return src
        if rng.random() < eps:
            return min(int(rng.random() * len(q)), len(q) - 1)
        return int(np.argmax(q))  # ties: the lowest index


@pytest.fixture
def py_cosh():
    registry.register("transfer", "test_py_cosh", PyCoShConfig)(PyCoSh)
    yield "test_py_cosh"
    registry.unregister("transfer", "test_py_cosh")


def test_a_python_only_plugin_runs_through_the_generic_path(compose_config, py_cosh):
    overrides = ["simulator.noise=0.1", "q_init=pessimistic", "learner.episodes=30"]
    cfg = compose_config(f"transfer={py_cosh}", *overrides)
    p = build(cfg)
    assert type(p.transfer) is PyCoSh
    assert choose_engine(p, "auto") is None  # no kernel: the generic path
    with pytest.raises(ConfigError, match="engine"):
        choose_engine(p, "fast")
    python_only = run(cfg, "reference")
    # the same algorithm as the built-in CoSh, so the numbers of its compiled path come out
    assert_identical(python_only, run(compose_config("transfer=cosh", *overrides), "fast"))


def test_overriding_select_of_a_built_in_leaves_the_fast_path(compose_config, py_cosh):
    from dribble_plugins.transfers import CoSh

    class AlwaysSource(CoSh):
        def select(self, q, src, eps, beta, first, rng):
            return src if src >= 0 else 0

    p = build(compose_config("transfer=cosh", "learner.episodes=5"))
    p.learner.transfer = AlwaysSource(p.transfer.cfg)
    assert p.learner.compiled(p.simulator) is None
