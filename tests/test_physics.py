"""``simulator=physics``: the rigid-body world against the kinematic model it shares its robot with.

The robot's walk and motion, the observation, rewards and termination are the kinematic model's;
only the ball differs (a dynamic pymunk body pushed by a swinging foot). Episodes are kept short.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from dribble.config import ConfigError, validate
from dribble.interfaces import TERMINATIONS
from dribble.job import Job
from dribble.runner import build, choose_engine
from dribble_plugins import sources
from dribble_plugins.simulators import model
from dribble_plugins.simulators.kinematic import KinematicConfig, KinematicSimulator
from dribble_plugins.learners.decentralized import StepTrainer
from dribble_plugins.simulators.physics import PhysicsConfig, PhysicsSimulator, rolling_deceleration

SHORT = ("simulator=physics", "simulator.time_limit=4", "learner.episodes=3", "runs=1", "store=null", "figures=false")


def make(noise: float = 0.0, seed: int = 0, **config) -> PhysicsSimulator:
    sim = PhysicsSimulator(PhysicsConfig(noise=noise, **config))
    sim.reset(seed=seed)
    return sim


def episode(sim: PhysicsSimulator, seed, source=sources.BestSource(sources.BestSourceConfig())):
    """Every observation, reward and ground-truth geometry of one episode driven by a source."""
    obs, _ = sim.reset(seed=seed)
    trace = [obs]
    while True:
        obs, r, terminated, truncated, info = sim.step(source.speeds(obs))
        trace += [obs, r, info["truth"], sim.world.copy()]
        if terminated or truncated:
            return np.concatenate(trace), info["termination"]


# -- the same robot as the kinematic model ----------------------------------------------------

def test_shared_fields_have_the_kinematic_defaults():
    kinematic = {f.name: f for f in dataclasses.fields(KinematicConfig)}
    shared = [f for f in dataclasses.fields(PhysicsConfig) if f.name in kinematic and f.name != "name"]
    assert len(shared) >= 20
    for f in shared:
        k = kinematic[f.name]
        value = f.default_factory() if f.default is dataclasses.MISSING else f.default
        expected = k.default_factory() if k.default is dataclasses.MISSING else k.default
        assert value == expected, f.name


def test_robot_walks_exactly_as_on_the_kinematic_simulator():
    """With the ball out of reach, pose, observation and rewards match the kinematic simulator step for step."""
    phys = PhysicsSimulator(PhysicsConfig(noise=0.15, ball_start=3000.0))
    kin = KinematicSimulator(KinematicConfig(noise=0.15, ball_start=3000.0))
    o1, _ = phys.reset(seed=5)
    o2, _ = kin.reset(seed=5)
    speeds = np.random.default_rng(6).uniform([0, -40, -40], [100, 40, 40], size=(40, 3))
    for s in speeds:
        o1, r1, *_ = phys.step(s)
        o2, r2, *_ = kin.step(s)
        np.testing.assert_allclose(phys.world[:model.VTH + 1], kin.world[:model.VTH + 1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(o1, o2, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(r1, r2, rtol=1e-12, atol=1e-9)


# -- determinism -----------------------------------------------------------------------------

def test_same_seed_gives_the_same_episode():
    sim = make(noise=0.15)
    first, how = episode(sim, seed=7)
    episode(sim, seed=8)  # an episode in between leaves nothing behind
    again, _ = episode(sim, seed=7)
    fresh, _ = episode(make(noise=0.15, seed=123), seed=7)
    assert how == "goal"
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, fresh)
    other, _ = episode(sim, seed=8)
    assert len(other) != len(first) or not np.array_equal(other, first)


def test_skipping_quiet_steps_changes_nothing():
    """The fast source leaves the ball at rest far ahead; stepping pymunk through those periods gives the same."""
    fast = sources.FastSource(sources.FastSourceConfig())
    sim = make(noise=0.15)
    quick, _ = episode(sim, 3, fast)
    sim.skip_quiet_steps = False
    full, _ = episode(sim, 3, fast)
    np.testing.assert_array_equal(quick, full)


# -- contact ---------------------------------------------------------------------------------

def push(heading_deg: float, vx: float = 60.0, steps: int = 8, **config):
    """Robot walking at vx toward a ball at rest just ahead of it; the ball's velocity afterwards."""
    sim = make(**config)
    t = math.radians(heading_deg)
    ahead = 80.0
    sim.place(robot=(0.0, 0.0, heading_deg), speeds=(vx, 0.0, 0.0), ball=(ahead * math.cos(t), ahead * math.sin(t)))
    for _ in range(steps):
        sim.step(np.array([vx, 0.0, 0.0]))
    return sim, np.array(sim.ball.velocity)


@pytest.mark.parametrize("heading", [0.0, 30.0, -120.0])
def test_a_push_sends_the_ball_along_the_robot_heading(heading):
    sim, v = push(heading)
    t = math.radians(heading)
    along = v[0] * math.cos(t) + v[1] * math.sin(t)
    across = -v[0] * math.sin(t) + v[1] * math.cos(t)
    # the swinging foot is faster than the torso and the contact restitutes: the ball outruns the robot
    assert along > 60.0
    # the foot's lateral offset deflects the push by at most asin(foot_side / (ball + foot radius))
    assert abs(math.degrees(math.atan2(across, along))) < 15.0
    assert sim.ball.mass * along > 0.0  # momentum went into the ball in the walking direction
    # pymunk moved the torso to where the closed-form pose of MODEL.md step 3 says
    np.testing.assert_allclose(sim.torso.position, sim.world[model.X:model.Y + 1], atol=1e-6)


def test_a_faster_walk_pushes_the_ball_harder():
    speeds = [np.linalg.norm(push(0.0, vx=vx)[1]) for vx in (30.0, 60.0, 95.0)]
    assert speeds[0] < speeds[1] < speeds[2]


def test_the_ball_mass_cancels_against_a_kinematic_robot():
    _, light = push(0.0)
    _, heavy = push(0.0, ball_mass=550.0)
    np.testing.assert_allclose(light, heavy, rtol=1e-6)


def test_a_free_ball_rolls_out_as_its_deceleration_law_says():
    """A ball released at V0 far from the robot stops after the distance integral of V / a(V)."""
    cfg = PhysicsConfig()
    sim = make(substeps=20)
    v0 = 200.0
    sim.place(ball=(2000.0, 0.0), ball_velocity=(v0, 0.0))
    for _ in range(400):
        sim.step(np.array([1.0, 0.0, 0.0]))
        if sim.world[model.BV] == 0.0:
            break
    assert sim.world[model.BV] == 0.0 and sim.ball.velocity.y == 0.0
    v = np.linspace(0.0, v0, 200001)
    a = rolling_deceleration(v, cfg.roll_decel_slow, cfg.roll_decel_fast, cfg.roll_crossover, cfg.roll_exponent)
    expected = np.trapezoid(v / a, v)
    assert sim.world[model.BX] - 2000.0 == pytest.approx(expected, rel=0.03)


def test_rolling_deceleration_falls_from_slow_to_fast():
    a = [rolling_deceleration(v, 2000.0, 2.0, 25.0, 2.5) for v in (0.0, 25.0, 100.0, 1e5)]
    assert a[0] == 2000.0 and a[1] == pytest.approx(1001.0) and a[2] < a[1] and a[3] == pytest.approx(2.0)


# -- termination -----------------------------------------------------------------------------

@pytest.mark.parametrize("reason, robot, ball", [
    ("goal", (5995.0, 0.0, 0.0), (6100.0, 0.0)),
    ("ball_lost", (1000.0, 0.0, 0.0), (800.0, 0.0)),         # ball behind: |gamma| > 90
    ("left_field", (1000.0, 2995.0, 90.0), (1000.0, 3150.0)),
])
def test_termination_reasons_match_the_kinematic_model(reason, robot, ball):
    sim = make()
    sim.place(robot=robot, speeds=(60.0, 0.0, 0.0), ball=ball)
    obs, r, terminated, truncated, info = sim.step(np.array([60.0, 0.0, 0.0]))
    assert (info["termination"], terminated, truncated) == (reason, True, False)
    code = model.termination(sim.world, sim.geo, sim.p, sim.steps, 1.0)
    assert TERMINATIONS[code] == reason


def test_time_limit_truncates():
    sim = make(time_limit=1.0)
    for k in range(1, 7):
        obs, r, terminated, truncated, info = sim.step(np.array([20.0, 0.0, 0.0]))
        assert not terminated
        assert truncated == (k == 6) and info["termination"] == ("time_limit" if k == 6 else "running")


def test_config_domains_are_checked():
    with pytest.raises(ConfigError, match="simulator.substeps"):
        validate(PhysicsConfig(substeps=0), "simulator")
    with pytest.raises(ConfigError, match="simulator.foot_side"):
        validate(PhysicsConfig(foot_side=60.0), "simulator")


# -- every learner runs on it ------------------------------------------------------------------

@pytest.mark.parametrize("overrides", [
    ("learner=decentralized", "transfer=none"),
    ("learner=decentralized", "transfer=cosh", "simulator.noise=0.1"),
    ("learner=decentralized", "transfer=nash", "simulator.noise=0.1"),
    ("learner=rl_flc",),
    ("learner=source_only", "evaluate.enabled=true", "evaluate.episodes=3", "evaluate.window=[1,3]"),
], ids=["dl", "cosh", "nash", "rl_flc", "source_only"])
def test_jobs_run_on_the_physics_simulator(compose_config, tmp_path, overrides):
    cfg = compose_config(*SHORT, *overrides)
    job = Job(cfg, tmp_path)
    assert isinstance(job.plugins.simulator, PhysicsSimulator)
    # no whole-episode kernel for pymunk: compiled agents step the Python world
    assert isinstance(job.fast, StepTrainer)
    record = job.run()
    df = pd.read_parquet(tmp_path / "episodes.parquet")
    assert record["status"] == "ok" and len(df) == 3
    assert (df.simulator == "physics").all()
    assert (df.steps <= 21).all() and (df.steps > 0).all()  # time_limit = 4 s: at most 21 decisions
    assert set(df.termination.astype(str)) <= set(TERMINATIONS[1:])


def test_engines_on_the_physics_simulator(compose_config):
    """engine=fast compiles the agents only; engine=reference runs everything in Python."""
    assert isinstance(choose_engine(build(compose_config(*SHORT)), "fast"), StepTrainer)
    assert choose_engine(build(compose_config(*SHORT)), "reference") is None


def test_a_test_on_physics_keeps_the_jobs_task_values(compose_config, tmp_path):
    # the job's shared task values (the ball-line goal, r_x's penalty, the walk limits) carry over to
    # evaluate.simulator; what only the physics world has keeps its defaults
    cfg = compose_config("method=nash_optimistic", "simulator.rx_penalty=sum", "evaluate.enabled=true",
                         "evaluate.simulator=physics", "learner.episodes=2", "store=null")
    sim = Job(cfg, tmp_path).evaluation.simulator
    assert isinstance(sim, PhysicsSimulator)
    assert sim.cfg.ball_line_goal is True and sim.cfg.rx_penalty == "sum"
    assert sim.cfg.noise == cfg.evaluate.noise == 0.15 != cfg.simulator.noise  # built at the test protocol's NOISE
    assert sim.cfg.substeps == PhysicsConfig().substeps
