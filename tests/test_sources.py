"""Knowledge sources (MODEL.md, Knowledge sources; RL-FLC baseline) and Table 2's source rows."""
from __future__ import annotations

import math

import numpy as np
import pytest

from dribble import registry
from dribble.interfaces import TERMINATIONS, Source
from dribble.job import Job
from dribble.measures import STEPS, TERM
from dribble.runner import build, choose_engine, run_episodes
from dribble_plugins import sources
from dribble_plugins.learners.decentralized import SourceOnlyConfig, SourceOnlyLearner
from dribble_plugins.q_inits import ConstantQInit, ZerosConfig
from dribble_plugins.transfers import NoTransfer, NoTransferConfig


def make_source(name: str, **overrides) -> Source:
    entry = registry.get("source", name)
    return entry.cls(entry.config_cls(**overrides))


def cosd(deg: float) -> float:
    return math.cos(math.radians(deg))


# -- each source's formula -----------------------------------------------------------------

@pytest.mark.parametrize("obs", [(300.0, 20.0, -10.0), (120.0, -35.0, 25.0), (0.0, 0.0, 0.0), (800.0, 170.0, -90.0)])
@pytest.mark.parametrize("name, expected", [
    ("best", lambda rho, g, p: (1.2 * rho * cosd(g), -p, g - 0.3 * p)),
    ("fast", lambda rho, g, p: (3.6 * rho, -10.0 * p, g - 0.4 * p)),
    ("slow", lambda rho, g, p: (1.0 * rho * cosd(g), -p, g - 0.3 * p)),
])
def test_source_speeds_follow_the_formula(name, expected, obs):
    got = make_source(name).speeds(np.array(obs))
    np.testing.assert_allclose(got, expected(*obs), rtol=1e-12, atol=1e-12)


def test_best_source_at_a_known_state():
    # rho 300, gamma 20, phi -10: vx = 1.2 * 300 * cos 20 = 338.289..., vy = 10, vtheta = 20 + 3 = 23
    got = make_source("best").speeds(np.array([300.0, 20.0, -10.0]))
    np.testing.assert_allclose(got, [338.2893, 10.0, 23.0], atol=1e-4)


def test_cos_gamma_switch_and_gains_reach_the_kernel_spec():
    src = make_source("slow", k_rho=0.5, vx_cos_gamma=False, k_phi_y=-2.0, k_gamma=0.5, k_phi_theta=-0.1)
    np.testing.assert_array_equal(src.kernel_spec(), [0.5, 0.0, -2.0, 0.5, -0.1])
    np.testing.assert_allclose(src.speeds(np.array([200.0, 60.0, 10.0])), [100.0, -20.0, 29.0])


def test_slow_source_is_slower_than_best_with_the_same_alignment():
    slow, best = make_source("slow").cfg, make_source("best").cfg
    assert slow.k_rho < best.k_rho
    assert (slow.vx_cos_gamma, slow.k_phi_y, slow.k_gamma, slow.k_phi_theta) == \
        (best.vx_cos_gamma, best.k_phi_y, best.k_gamma, best.k_phi_theta)


# -- clipping to the action range and the nearest action index ------------------------------

class FixedSpeeds(Source):
    """A source suggesting the same speeds everywhere."""

    def __init__(self, speeds):
        super().__init__(None)
        self.v = np.array(speeds, dtype=float)

    def speeds(self, obs):
        return self.v.copy()


def source_only_learner(source: Source) -> SourceOnlyLearner:
    learner = SourceOnlyLearner(SourceOnlyConfig(), q_init=ConstantQInit(ZerosConfig()),
                                transfer=NoTransfer(NoTransferConfig()), source=source)
    learner.begin_run(np.random.default_rng(0))
    return learner


# original profile grids: vx 0:6.25:100, vy -40:5:40, vtheta -40:5:40 (17 actions each);
# index = round((clip(v) - vmin) / step), halves rounding up as MATLAB's round does for v >= vmin
@pytest.mark.parametrize("speeds, indices", [
    ((20.0, 12.4, 23.0), (3, 10, 13)),       # 3.2 -> 3, 10.48 -> 10, 12.6 -> 13
    ((3.125, -37.5, 2.4), (1, 1, 8)),         # exact halves 0.5 and 0.5 go up; 8.48 -> 8
    ((338.0, 100.0, 1e6), (16, 16, 16)),      # above the range: the last action
    ((-5.0, -100.0, -41.0), (0, 0, 0)),       # below the range: the first action
    ((100.0, -40.0, 40.0), (16, 0, 16)),      # the edges themselves
    ((49.0, 0.0, -2.6), (8, 8, 7)),           # 7.84 -> 8; 7.48 -> 7
])
def test_source_speeds_map_to_the_nearest_action(speeds, indices):
    learner = source_only_learner(FixedSpeeds(speeds))
    out = learner.begin_episode(np.array([300.0, 0.0, 0.0]), 0.0, 1.0, False)
    assert list(learner.acts) == list(indices)
    grids = (np.linspace(0.0, 100.0, 17), np.linspace(-40.0, 40.0, 17), np.linspace(-40.0, 40.0, 17))
    np.testing.assert_allclose(out, [g[i] for g, i in zip(grids, indices)])
    out2 = learner.step(np.array([300.0, 0.0, 0.0]), np.zeros(3))
    np.testing.assert_allclose(out2, out)


# -- RL-FLC's alignment controller ----------------------------------------------------------
# S(x; m, d) = 1 / (1 + exp(d (x - m))); vy = -S(rho; 650, 0.0085) phi;
# K = S(rho; 50, -0.062) if rho < 200 else S(rho; 500, 0.02); vtheta = gamma - 0.3 K phi.

@pytest.mark.parametrize("obs, vy, vtheta", [
    # rho 100: S(100; 650, .0085) = 1/(1+e^-4.675) = 0.990761; K = S(100; 50, -.062) = 1/(1+e^-3.1) = 0.956893
    ((100.0, 10.0, 20.0), -19.81521, 4.258644),
    # rho 400: S(400; 650, .0085) = 1/(1+e^-2.125) = 0.893309; K = S(400; 500, .02) = 1/(1+e^-2) = 0.880797
    ((400.0, -5.0, -8.0), 7.146475, -2.886087),
    # rho 1000: S(1000; 650, .0085) = 1/(1+e^2.975) = 0.0485682; K = 1/(1+e^10) = 4.53979e-5
    ((1000.0, 30.0, 40.0), -1.942726, 29.999455),
    # rho 0: S(0; 650, .0085) = 1/(1+e^-5.525) = 0.996030; K = S(0; 50, -.062) = 1/(1+e^3.1) = 0.0431073
    ((0.0, 0.0, 10.0), -9.960300, -0.1293218),
])
def test_alignment_controller_at_known_inputs(obs, vy, vtheta):
    out = np.full(3, 7.0)
    sources.alignment_speeds(np.array(obs), out)
    assert out[0] == 7.0  # vx is the learned agent's, left alone
    assert out[1] == pytest.approx(vy, rel=1e-5)
    assert out[2] == pytest.approx(vtheta, rel=1e-5)


def test_alignment_gain_switches_sigmoid_at_200_mm():
    # just below 200: K = S(199; 50, -.062) = 1/(1+e^-9.238) = 0.999903; from 200: S(200; 500, .02) = 1/(1+e^-6) = 0.997527
    below, at = np.zeros(3), np.zeros(3)
    sources.alignment_speeds(np.array([199.0, 0.0, 10.0]), below)
    sources.alignment_speeds(np.array([200.0, 0.0, 10.0]), at)
    assert below[2] == pytest.approx(-0.3 * 0.999903 * 10.0, rel=1e-5)
    assert at[2] == pytest.approx(-0.3 * 0.997527 * 10.0, rel=1e-5)


def test_sigmoid_shape():
    assert sources.sigmoid(650.0, 650.0, 0.0085) == 0.5
    assert sources.sigmoid(0.0, 650.0, 0.0085) > 0.99  # d > 0: near 1 below the midpoint
    assert sources.sigmoid(0.0, 50.0, -0.062) < 0.05  # d < 0: rises through the midpoint


# -- source-only evaluation: Table 2's source rows ------------------------------------------

SOURCE_ONLY = ("learner=source_only", "store=null", "figures=false", "runs=1", "evaluate.enabled=true")


def test_source_only_reaches_the_goal_on_both_paths(compose_config):
    """A handful of test episodes at NOISE 0.15: every one ends at the goal, the same on both paths."""
    stats = {}
    for engine in ("fast", "reference"):
        cfg = compose_config(*SOURCE_ONLY, "source=best", f"engine={engine}", "simulator.noise=0.15")
        p = build(cfg)
        p.simulator.np_random = np.random.default_rng(11)
        agents = np.random.default_rng(12)
        p.learner.begin_run(agents)
        fast = choose_engine(p, engine)
        if fast is not None:
            fast.begin_run()
        stats[engine] = run_episodes(p, fast, np.zeros(3), np.ones(3), False, agents, chunk=100)
    np.testing.assert_array_equal(stats["fast"], stats["reference"])
    assert [TERMINATIONS[int(c)] for c in stats["fast"][:, TERM]] == ["goal"] * 3
    assert (stats["fast"][:, STEPS] * 0.2 / 1.5 < 80.0).all()  # t_DP of the best source: about 60 s


def table2_row(compose_config, tmp_path, source):
    """Mean t_DP and %t_FS over test episodes 70..100 (the Table 2 protocol, MODEL.md Measures)."""
    cfg = compose_config(*SOURCE_ONLY, f"source={source}")
    job = Job(cfg, tmp_path)
    df = job.table.rows([(job.evaluation.run(0, None), 0, "test", job.evaluation.simulator)])
    lo, hi = cfg.evaluate.window
    w = df[(df.episode >= lo) & (df.episode <= hi)]
    assert (w.termination == "goal").all()
    return w.t_dp.mean(), w.pct_t_fs.mean()


def test_fast_source_reproduces_table2(compose_config, tmp_path):
    t_dp, pct = table2_row(compose_config, tmp_path, "fast")
    assert t_dp == pytest.approx(41.55, rel=0.05)
    assert abs(pct - 90.08) < 5.0


def test_slow_source_reproduces_table2(compose_config, tmp_path):
    t_dp, pct = table2_row(compose_config, tmp_path, "slow")
    assert t_dp == pytest.approx(93.38, rel=0.05)
    assert pct < 2.0


def test_sources_rank_as_the_paper_says(compose_config, tmp_path):
    """Fast is the quickest and loses the ball most; slow is the slowest with (almost) no faults."""
    rows = {s: table2_row(compose_config, tmp_path / s, s) for s in ("fast", "best", "slow")}
    assert rows["fast"][0] < rows["best"][0] < rows["slow"][0]
    assert rows["fast"][1] > rows["best"][1]
    assert rows["slow"][1] < 2.0
