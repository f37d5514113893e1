"""Action selection with knowledge transfer (MODEL.md, Transfer; paper section 4.2).

Frequencies are compared with their exact probabilities within five standard errors of the
sampling; every generator is seeded, so each test draws the same numbers on every run.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from dribble.runner import plugin_config
from dribble_plugins import selection as sel
from dribble_plugins.learners.decentralized import DecentralizedConfig, DecentralizedLearner
from dribble_plugins.q_inits import ConstantQInit, ZerosConfig
from dribble_plugins.sources import BestSource, BestSourceConfig

N = 17  # actions per agent in the original profile
DRAWS = 40_000


def transfer(name: str, **fields):
    entry, cfg = plugin_config("transfer", {"name": name, **fields})
    return entry.cls(cfg)


def q_peaked_at(i: int, n: int = N) -> np.ndarray:
    q = np.linspace(0.0, 1.0, n)[::-1].copy()  # a distinct value per action
    q[i] = 5.0
    return q


def draw(t, q, src, eps, beta, first=False, seed=0, draws=DRAWS) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([t.select(q, src, eps, beta, first, rng) for _ in range(draws)])


def frequencies(actions: np.ndarray, n: int = N) -> np.ndarray:
    return np.bincount(actions, minlength=n) / len(actions)


def assert_frequencies(observed: np.ndarray, expected: np.ndarray, draws: int) -> None:
    """Each bin within 5 binomial standard errors (plus a floor for bins of tiny probability)."""
    se = np.sqrt(expected * (1.0 - expected) / draws)
    np.testing.assert_array_less(np.abs(observed - expected), 5.0 * se + 1e-4)


def normal_cdf(x: float) -> float:
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


def rounded_normal(centre: int, sd: float, n: int = N) -> np.ndarray:
    """P(clip(round(centre + sd Z)) = a): the bin [a - 1/2, a + 1/2) of N(centre, sd^2), edges gathering the tails."""
    edges = [-math.inf] + [a + 0.5 for a in range(n - 1)] + [math.inf]
    cdf = np.array([normal_cdf((e - centre) / sd) if math.isfinite(e) else float(e > 0) for e in edges])
    return np.diff(cdf)


def eps_greedy_probs(greedy: int, eps: float, n: int = N) -> np.ndarray:
    p = np.full(n, eps / n)
    p[greedy] += 1.0 - eps
    return p


# -- greedy and eps-greedy ------------------------------------------------------------------

@pytest.mark.parametrize("q, best", [
    ([0.0, 1.0, 1.0, 0.0], 1),
    ([2.0, 2.0, 2.0], 0),
    ([-5.0, -5.0, -1.0, -1.0, -3.0], 2),
    ([0.0] * N, 0),
])
def test_greedy_ties_go_to_the_lowest_index(q, best):
    assert sel.greedy(np.array(q), len(q)) == best


@pytest.mark.parametrize("name, fields", [("none", {}), ("cosh", {}), ("nash", {}),
                                          ("nash", {"own_branch": "eps_greedy"})])
def test_greedy_ties_on_the_own_branch(name, fields):
    q = np.zeros(N)
    q[[4, 9]] = 1.0
    # beta = 0 and eps = 0: the agent's own greedy choice, the lowest of the tied actions
    assert set(draw(transfer(name, **fields), q, 12, 0.0, 0.0, draws=200)) == {4}


def test_eps_greedy_frequencies():
    acts = draw(transfer("none"), q_peaked_at(5), 11, 0.3, 1.0)  # no transfer: beta and the source ignored
    assert_frequencies(frequencies(acts), eps_greedy_probs(5, 0.3), DRAWS)


# -- CoSh -----------------------------------------------------------------------------------

@pytest.mark.parametrize("eps", [0.0, 0.5, 1.0])
def test_cosh_with_beta_one_always_follows_the_source(eps):
    acts = draw(transfer("cosh"), q_peaked_at(2), 13, eps, 1.0, draws=2000)
    assert set(acts) == {13}


def test_cosh_with_beta_zero_never_follows_the_source():
    t, q = transfer("cosh"), q_peaked_at(2)
    assert set(draw(t, q, 13, 0.0, 0.0, draws=2000)) == {2}
    acts = draw(t, q, 13, 0.4, 0.0)  # the source's action only as often as eps-greedy picks it
    assert_frequencies(frequencies(acts), eps_greedy_probs(2, 0.4), DRAWS)


def test_cosh_mixes_source_and_eps_greedy_with_probability_beta():
    beta, eps = 0.6, 0.2
    acts = draw(transfer("cosh"), q_peaked_at(2), 13, eps, beta)
    expected = (1.0 - beta) * eps_greedy_probs(2, eps)
    expected[13] += beta
    assert_frequencies(frequencies(acts), expected, DRAWS)


@pytest.mark.parametrize("beta", [0.3, 0.6])
def test_cosh_gaussian_own_branch_spreads_the_greedy_action_by_beta(beta):
    # the original's CoSh before 9616eb8: the own branch is NASh's, clip(round(greedy + beta N(0, 1)))
    greedy_at, src = 3, 12
    acts = draw(transfer("cosh", own_branch="gaussian"), q_peaked_at(greedy_at), src, 0.9, beta, seed=3)
    expected = (1.0 - beta) * rounded_normal(greedy_at, beta)
    expected[src] += beta
    assert_frequencies(frequencies(acts), expected, DRAWS)


def test_cosh_own_branch_is_eps_greedy_by_default():
    assert transfer("cosh").cfg.own_branch == "eps_greedy"
    assert transfer("cosh").kernel_spec()[3] == sel.EPS_GREEDY


# -- NASh, source branch --------------------------------------------------------------------
# The own branch is eps-greedy with eps = 0 on a Q row peaked at index 0, so it always returns 0;
# the source (index 8) is far enough from both edges that its branch (almost) never reaches them.

def one_hot(i: int, n: int = N) -> np.ndarray:
    p = np.zeros(n)
    p[i] = 1.0
    return p


@pytest.mark.parametrize("spread, beta", [(2.0, 0.5), (2.0, 0.25), (2.0, 0.8), (4.0, 0.6), (1.0, 0.3)])
def test_nash_source_branch_spreads_spread_times_one_minus_beta_bins(spread, beta):
    t = transfer("nash", spread=spread, own_branch="eps_greedy")
    src, sd = 8, spread * (1.0 - beta)
    acts = draw(t, q_peaked_at(0), src, 0.0, beta, seed=int(100 * beta + spread))
    # with probability beta a rounded N(src, sd^2), else the own branch's action 0
    expected = beta * rounded_normal(src, sd) + (1.0 - beta) * one_hot(0)
    assert_frequencies(frequencies(acts), expected, DRAWS)
    # the spread itself, in bins: the SD of the source branch's draws against the rounded normal's
    from_source = acts[acts != 0] - src
    p, k = rounded_normal(src, sd), np.arange(N) - src
    m2, m4 = np.sum(p * k ** 2), np.sum(p * k ** 4)
    exact_sd = math.sqrt(m2)
    se_sd = math.sqrt((m4 - m2 ** 2) / len(from_source)) / (2.0 * exact_sd)  # delta method on the mean square
    observed_sd = float(np.sqrt(np.mean(from_source.astype(float) ** 2)))
    assert abs(observed_sd - exact_sd) < 5.0 * se_sd
    assert exact_sd > sd  # rounding only widens it (by about 1/12 bin^2 in variance)


@pytest.mark.parametrize("source_branch", ["perturb", "softmax"])
def test_nash_with_beta_one_is_cosh(source_branch):
    acts = draw(transfer("nash", source_branch=source_branch), q_peaked_at(2), 13, 0.5, 1.0, draws=2000)
    assert set(acts) == {13}  # spread * (1 - beta) = 0


def test_nash_perturbation_is_clipped_into_the_action_range():
    t = transfer("nash", own_branch="eps_greedy")
    acts = draw(t, q_peaked_at(16), 0, 0.0, 0.5)  # sd 1 around the first action
    assert acts.min() == 0 and acts.max() == 16
    # everything below index 1/2 lands on the first action: P = Phi(0.5)
    expected = 0.5 * rounded_normal(0, 1.0) + 0.5 * one_hot(16)
    assert expected[0] == pytest.approx(0.5 * normal_cdf(0.5))
    assert_frequencies(frequencies(acts), expected, DRAWS)


def test_nash_softmax_weights_follow_the_gaussian_around_the_source():
    """source_branch=softmax: P(a) proportional to N(a; src, sd^2) over the n actions, sd = spread (1 - beta)."""
    beta, sd = 0.25, 2.0 * (1.0 - 0.25)
    t = transfer("nash", source_branch="softmax", own_branch="eps_greedy")
    for src, greedy_at in ((8, 0), (1, 16)):  # centred, and near an edge (weights renormalized, not clipped)
        acts = draw(t, q_peaked_at(greedy_at), src, 0.0, beta, seed=src)
        w = np.exp(-0.5 * ((np.arange(N) - src) / sd) ** 2)
        expected = beta * w / w.sum() + (1.0 - beta) * one_hot(greedy_at)
        assert_frequencies(frequencies(acts), expected, DRAWS)


# -- NASh, own branch -----------------------------------------------------------------------

def test_nash_gaussian_own_branch_ignores_eps_at_beta_zero():
    # the original's own branch is clip(round(greedy + beta N(0, 1))): no eps-greedy draw at all
    assert set(draw(transfer("nash"), q_peaked_at(6), 12, 0.5, 0.0, draws=2000)) == {6}


@pytest.mark.parametrize("beta", [0.3, 0.45, 0.7])
def test_nash_gaussian_own_branch_spreads_the_greedy_action_by_beta(beta):
    greedy_at, src = 3, 12
    acts = draw(transfer("nash"), q_peaked_at(greedy_at), src, 0.9, beta, seed=7)  # eps plays no part
    expected = (1.0 - beta) * rounded_normal(greedy_at, beta) + beta * rounded_normal(src, 2.0 * (1.0 - beta))
    assert_frequencies(frequencies(acts), expected, DRAWS)


def test_nash_eps_greedy_own_branch():
    t = transfer("nash", own_branch="eps_greedy")
    acts = draw(t, q_peaked_at(6), 12, 0.3, 0.0)  # beta = 0: the own branch only
    assert_frequencies(frequencies(acts), eps_greedy_probs(6, 0.3), DRAWS)


# -- the first action of an episode ---------------------------------------------------------

TRANSFERS = [("none", {}), ("cosh", {}), ("cosh", {"own_branch": "gaussian"}), ("nash", {}),
             ("nash", {"source_branch": "softmax"}), ("nash", {"own_branch": "eps_greedy"})]


@pytest.mark.parametrize("name, fields", TRANSFERS)
def test_first_action_is_greedy_without_exploration(name, fields):
    # beta = 1 would hand every other step to the source
    assert set(draw(transfer(name, **fields), q_peaked_at(4), 14, 0.0, 1.0, first=True, draws=500)) == {4}


@pytest.mark.parametrize("name, fields", TRANSFERS)
def test_first_action_is_eps_greedy(name, fields):
    acts = draw(transfer(name, **fields), q_peaked_at(4), 14, 0.35, 1.0, first=True, seed=3)
    assert_frequencies(frequencies(acts), eps_greedy_probs(4, 0.35), DRAWS)


def test_learner_takes_the_source_only_after_the_first_step():
    """CoSh at beta = 1, eps = 0 with zero Q tables: greedy (lowest index) first, then the source's actions."""
    learner = DecentralizedLearner(DecentralizedConfig(), q_init=ConstantQInit(ZerosConfig()),
                                   transfer=transfer("cosh"), source=BestSource(BestSourceConfig()))
    learner.begin_run(np.random.default_rng(0))
    obs = np.array([50.0, 0.0, -10.0])  # best source: vx 60, vy 10, vtheta 3 -> bins 9.6, 10, 8.6
    learner.begin_episode(obs, 0.0, 1.0, False)
    assert list(learner.acts) == [0, 0, 0]
    learner.step(obs, np.zeros(3))
    assert list(learner.acts) == [10, 10, 9]
