"""The kinematic model (MODEL.md, Simulator and Rewards) against cases worked out by hand.

Most cases drive ``dribble_plugins.simulators.model`` directly on a world state set up by hand,
with NOISE = 0 (and no kick-direction spread) so that every number is exact.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from dribble_plugins.simulators import model as m

DT = 0.2


def world(x=0.0, y=0.0, th=0.0, v=(1.0, 0.0, 0.0), ball=(5000.0, 0.0), ball_speed=0.0, ball_dir=0.0):
    w = np.zeros(m.N_WORLD)
    w[m.X], w[m.Y], w[m.TH] = x, y, th
    w[m.VX], w[m.VY], w[m.VTH] = v
    w[m.BX], w[m.BY] = ball
    w[m.BV], w[m.BD] = ball_speed, ball_dir
    return w


@pytest.fixture
def exact(make_simulator):
    """Parameters with NOISE = 0 and no kick-direction spread: every step is deterministic."""
    return make_simulator(noise=0.0, kick_sd_base=0.0).p


def step(w, vreq, p, rng=None):
    g = np.zeros(5)
    m.world_step(w, np.asarray(vreq, dtype=float), p, rng or np.random.default_rng(0), g)
    return g


def deg(y, x):
    return math.degrees(math.atan2(y, x))


def wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


# -- the push ------------------------------------------------------------------------------

def test_push_straight_at_the_ball_at_100_mm_s_kicks_it_at_1000_mm_s(exact):
    # the robot walks 100 * 0.2 = 20 mm to x = 20; the ball at x = 40 is then 20 mm < 30 mm away
    w = world(v=(100.0, 0.0, 0.0), ball=(40.0, 0.0))
    g = step(w, (100.0, 0.0, 0.0), exact)
    assert w[m.X] == 20.0 and g[m.RHO] == 20.0
    # Vb = (10 |v|) cos(d_old - heading) |v| / 100 = 10 * 100 * cos(0) * 100 / 100
    assert w[m.BV] == 1000.0
    assert w[m.BD] == 0.0  # along the line from the robot to the ball


def test_kicked_ball_rolls_about_3_3_m_before_it_stops(exact):
    w = world(v=(100.0, 0.0, 0.0), ball=(40.0, 0.0))
    step(w, (100.0, 0.0, 0.0), exact)
    w[m.X] = -10_000.0  # the robot out of reach: no second push
    start = w[m.BX]
    for _ in range(100):
        step(w, (1.0, 0.0, 0.0), exact)
        if w[m.BV] == 0.0:
            break
    assert w[m.BV] == 0.0
    # by hand: d = sum of Vb dt while Vb <- sqrt(max(0, Vb^2 - 2 Fr Vb dt)), Fr = 150, from 1000
    v, by_hand = 1000.0, 0.0
    while v > 0:
        by_hand += v * DT
        v = math.sqrt(max(0.0, v * v - 2 * 150.0 * v * DT))
    assert w[m.BX] - start == pytest.approx(by_hand, rel=1e-12)
    assert 3300.0 < w[m.BX] - start < 3400.0
    assert w[m.BY] == 0.0


def test_push_at_50_mm_s_rolls_the_ball_about_0_2_m(exact):
    w = world(v=(50.0, 0.0, 0.0), ball=(30.0, 0.0))  # robot to x = 10, rho = 20
    step(w, (50.0, 0.0, 0.0), exact)
    assert w[m.BV] == pytest.approx(10 * 50 * 50 / 100)  # 250 mm/s
    w[m.X] = -10_000.0
    start = w[m.BX]
    for _ in range(50):
        step(w, (1.0, 0.0, 0.0), exact)
    assert 180.0 < w[m.BX] - start < 240.0


def test_push_speed_uses_the_angle_between_walk_direction_and_old_ball_direction(exact):
    # v = (40, 30): |v| = 50, walking at atan2(30, 40) = 36.87 deg; the ball's old direction is 0
    w = world(v=(40.0, 30.0, 0.0), ball=(18.0, 6.0))  # robot moves to (8, 6): rho = 10
    g = step(w, (40.0, 30.0, 0.0), exact)
    assert g[m.RHO] == pytest.approx(10.0)
    assert w[m.BV] == pytest.approx(10 * 50 * 0.8 * 50 / 100)  # cos(36.87 deg) = 0.8
    assert w[m.BD] == pytest.approx(0.0, abs=1e-12)  # from the robot's new position to the ball


@pytest.mark.parametrize("old_dir, factor", [(60.0, 0.5), (-60.0, 0.5), (90.0, 0.0), (180.0, 0.0)])
def test_push_speed_factor_of_the_old_ball_direction(exact, old_dir, factor):
    w = world(v=(100.0, 0.0, 0.0), ball=(40.0, 0.0), ball_dir=old_dir)
    step(w, (100.0, 0.0, 0.0), exact)
    assert w[m.BV] == pytest.approx(1000.0 * factor, abs=1e-9)  # max(0, .): never negative
    assert w[m.BD] == 0.0


def test_push_direction_points_from_the_robot_to_the_ball(exact):
    w = world(v=(100.0, 0.0, 0.0), ball=(40.0, 10.0))  # robot at (20, 0), rho = sqrt(500) < 30
    step(w, (100.0, 0.0, 0.0), exact)
    assert w[m.BD] == pytest.approx(deg(10.0, 20.0))


def test_no_push_at_exactly_the_push_radius(exact):
    w = world(v=(100.0, 0.0, 0.0), ball=(50.0, 0.0))  # rho = 30 after the robot's move
    g = step(w, (100.0, 0.0, 0.0), exact)
    assert g[m.RHO] == 30.0 and w[m.BV] == 0.0


def test_push_noise_draws_direction_and_speed_errors(make_simulator, scripted_rng):
    p = make_simulator(noise=0.1).p
    # draws: actuation n = 0, then n1 = 3 (spread 0.1 + 0.8 * 0.1 = 0.18 -> 0.54), n2 = -5 (0.08 -> -0.4)
    rng = scripted_rng(normals=[0.0, 3.0, -5.0])
    w = world(v=(100.0, 0.0, 0.0), ball=(40.0, 0.0))
    step(w, (100.0, 0.0, 0.0), p, rng)
    assert w[m.BD] == pytest.approx(20.0 * 0.54)
    assert w[m.BV] == pytest.approx((10 * 100 + 78.24 * -0.4) * 100 / 100)


def test_push_noise_is_clipped_at_two(make_simulator, scripted_rng):
    p = make_simulator(noise=0.1).p
    rng = scripted_rng(normals=[0.0, 100.0, 100.0])  # both kick errors clip to +2
    w = world(v=(100.0, 0.0, 0.0), ball=(40.0, 0.0))
    step(w, (100.0, 0.0, 0.0), p, rng)
    assert w[m.BD] == pytest.approx(40.0)
    assert w[m.BV] == pytest.approx(10 * 100 + 78.24 * 2)


# -- geometry (step 4) ---------------------------------------------------------------------

def by_hand(x, y, th, bx, by, tx=8000.0, ty=0.0):
    """rho, gamma, phi, alpha, |beta| from the triangle robot R, ball B, target T.

    gamma and alpha: the ball's and the target's bearing from the robot's heading; phi: the
    direction from the ball to the target relative to the direction from the robot to the ball;
    |beta|: the angle at T.
    """
    rb, bt = deg(by - y, bx - x), deg(ty - by, tx - bx)
    tr, tb = deg(y - ty, x - tx), deg(by - ty, bx - tx)
    return (math.hypot(bx - x, by - y), wrap_deg(rb - th), wrap_deg(bt - rb), wrap_deg(deg(ty - y, tx - x) - th),
            abs(wrap_deg(tr - tb)))


@pytest.mark.parametrize("pose, ball", [
    ((0.0, 0.0, 0.0), (250.0, 0.0)),       # the start: all angles zero
    ((0.0, 0.0, 0.0), (100.0, 100.0)),     # ball 45 deg to the left
    ((0.0, 0.0, 0.0), (100.0, -100.0)),    # ball 45 deg to the right
    ((0.0, 0.0, 90.0), (0.0, 100.0)),      # facing +y, ball straight ahead
    ((1000.0, 500.0, 30.0), (1150.0, 420.0)),
    ((3000.0, -800.0, -120.0), (2900.0, -1000.0)),
    ((-500.0, 1500.0, 120.0), (-600.0, 1600.0)),   # facing away from the target
])
def test_geometry_of_known_poses(exact, pose, ball):
    w = world(*pose, ball=ball)
    g = np.zeros(5)
    m.geometry(w, exact, g)
    rho, gamma, phi, alpha, beta = by_hand(*pose, *ball)
    assert g[m.RHO] == pytest.approx(rho, rel=1e-12)
    assert g[m.GAMMA] == pytest.approx(gamma, abs=1e-9)
    assert g[m.PHI] == pytest.approx(phi, abs=1e-9)
    assert g[m.ALPHA] == pytest.approx(alpha, abs=1e-9)
    assert abs(g[m.BETA]) == pytest.approx(beta, abs=1e-9)
    # beta is negated when the ball's bearing is below the target's
    assert (g[m.BETA] < 0) == (g[m.GAMMA] < g[m.ALPHA]) or g[m.BETA] == 0.0


def test_geometry_worked_example(exact):
    # ball 45 deg to the left: the angle at the target is atan(100 / 7900)
    g = np.zeros(5)
    m.geometry(world(ball=(100.0, 100.0)), exact, g)
    beta = math.degrees(math.atan(100.0 / 7900.0))
    assert g[m.RHO] == pytest.approx(100.0 * math.sqrt(2.0))
    assert g[m.GAMMA] == pytest.approx(45.0)
    assert g[m.ALPHA] == 0.0
    assert g[m.BETA] == pytest.approx(beta)
    assert g[m.PHI] == pytest.approx(-45.0 - beta)


@pytest.mark.parametrize("a, wrapped", [(0.0, 0.0), (180.0, -180.0), (-180.0, -180.0), (190.0, -170.0),
                                        (-190.0, 170.0), (540.0, -180.0), (359.0, -1.0)])
def test_wrap_to_minus_180_180(a, wrapped):
    assert m.wrap(a) == pytest.approx(wrapped)


# -- the walk engine (step 1) --------------------------------------------------------------

def test_walk_engine_rate_limit_per_step(exact):
    w = world(v=(1.0, 0.0, 0.0))
    step(w, (100.0, 40.0, -40.0), exact)
    # dmax = vmax * (1/3, 1/3, 1/2) as the original computes it, not the rounded (33.3, 13.3, 20)
    assert w[m.VX] == 1.0 + 100.0 * (1 / 3)
    assert w[m.VY] == 40.0 * (1 / 3)
    assert w[m.VTH] == -20.0
    step(w, (100.0, 40.0, -40.0), exact)
    assert (w[m.VX], w[m.VY], w[m.VTH]) == pytest.approx((1.0 + 200 / 3, 80 / 3, -40.0), rel=1e-15)
    step(w, (100.0, 40.0, -40.0), exact)
    assert (w[m.VX], w[m.VY]) == (100.0, 40.0)  # 101 clipped to vmax 100; 40 reached


def test_walk_engine_limits_follow_vmax(make_simulator):
    sim = make_simulator(vmax=[150.0, 50.0, 45.0], vmin=[1.0, -50.0, -45.0])
    assert list(sim.p.dmax) == [150.0 * (1 / 3), 50.0 * (1 / 3), 22.5]


def test_walk_engine_small_changes_are_reached_in_one_step(exact):
    w = world(v=(50.0, 10.0, 5.0))
    step(w, (60.0, 0.0, 0.0), exact)
    assert (w[m.VX], w[m.VY], w[m.VTH]) == (60.0, 0.0, 0.0)


def test_walk_engine_clips_to_the_speed_limits(exact):
    w = world(v=(100.0, 40.0, 40.0))
    step(w, (500.0, 500.0, 500.0), exact)
    assert (w[m.VX], w[m.VY], w[m.VTH]) == (100.0, 40.0, 40.0)
    w = world(v=(10.0, -40.0, -40.0))
    step(w, (-500.0, -500.0, -500.0), exact)
    assert (w[m.VX], w[m.VY], w[m.VTH]) == (1.0, -40.0, -40.0)  # vx never below 1 mm/s


def test_robot_moves_in_its_body_frame(exact):
    w = world(th=90.0, v=(100.0, 30.0, 10.0))
    step(w, (100.0, 30.0, 10.0), exact)
    # heading +y: forward speed moves y, lateral speed moves -x
    assert w[m.X] == pytest.approx(-30.0 * DT)
    assert w[m.Y] == pytest.approx(100.0 * DT)
    assert w[m.TH] == pytest.approx(90.0 + 10.0 * DT)


def test_actuation_noise_one_scalar_clipped_per_component(make_simulator, scripted_rng):
    p = make_simulator(noise=1.0).p  # s = (0.15, 0.05, 0.03)
    w = world(v=(50.0, 10.0, 10.0))
    step(w, (50.0, 10.0, 10.0), p, scripted_rng(normals=[10.0]))  # 1 + 0.3 * 10 clips to 1 + s
    assert (w[m.VX], w[m.VY], w[m.VTH]) == pytest.approx((50.0 * 1.15, 10.0 * 1.05, 10.0 * 1.03))
    w = world(v=(50.0, 10.0, 10.0))
    step(w, (50.0, 10.0, 10.0), p, scripted_rng(normals=[0.1]))  # 1.03: inside x and y, clipped in theta
    assert (w[m.VX], w[m.VY], w[m.VTH]) == pytest.approx((50.0 * 1.03, 10.0 * 1.03, 10.0 * 1.03))


def test_ball_rolls_before_the_push_with_its_previous_speed(exact):
    w = world(v=(1.0, 0.0, 0.0), ball=(1000.0, 0.0), ball_speed=500.0, ball_dir=90.0)
    step(w, (1.0, 0.0, 0.0), exact)
    assert w[m.BX] == pytest.approx(1000.0)
    assert w[m.BY] == pytest.approx(500.0 * DT)
    assert w[m.BV] == pytest.approx(math.sqrt(500.0**2 - 2 * 150.0 * 500.0 * DT))


# -- perception (step 6) -------------------------------------------------------------------

def test_perception_one_multiplicative_error_for_the_whole_observation(make_simulator, scripted_rng):
    p = make_simulator(noise=1.0).p
    g = np.array([200.0, 10.0, -20.0, 0.0, 0.0])
    obs = np.zeros(3)
    m.observe(g, p, scripted_rng(uniforms=[1.0]), obs)  # u = +0.0025 NOISE
    assert obs == pytest.approx(np.array([200.0, 10.0, -20.0]) * 1.0025)
    m.observe(g, p, scripted_rng(uniforms=[0.0]), obs)
    assert obs == pytest.approx(np.array([200.0, 10.0, -20.0]) * 0.9975)


def test_perception_without_noise_is_the_truth(make_simulator):
    sim = make_simulator(noise=0.0)
    obs, info = sim.reset(seed=1)
    assert np.array_equal(obs, info["truth"])


# -- rewards -------------------------------------------------------------------------------

TH_DOT_TH = 250.0 ** 2 + 15.0 ** 2 + 15.0 ** 2  # 62950


@pytest.mark.parametrize("obs, vx, expected", [
    ((100.0, 5.0, 3.0), 95.0, 95.0 / 90.0),                                  # in zone, fast enough
    ((250.0, -15.0, 15.0), 90.0, 1.0),                                       # thresholds inclusive
    ((100.0, 0.0, 0.0), 45.0, -0.5),                                         # in zone but slow
    ((300.0, 20.0, -30.0), 45.0, -(0.5 + 300 / 250 + 20 / 15 + 30 / 15)),  # every term
    ((400.0, 0.0, 0.0), 100.0, -((1 - 100 / 90) + 400 / 250)),              # far, fast
    ((100.0, 16.0, 0.0), 90.0, -(16 / 15)),
])
def test_reward_x_per_term_sum(make_simulator, obs, vx, expected):
    p = make_simulator(noise=0.0, rx_penalty="sum").p  # the paper's text
    assert m.reward_x(*obs, vx, p) == pytest.approx(expected)


@pytest.mark.parametrize("obs, vx, expected", [
    ((100.0, 5.0, 3.0), 95.0, 95.0 / 90.0),                                  # in zone: no penalty either way
    ((250.0, -15.0, 15.0), 90.0, 1.0),
    ((100.0, 0.0, 0.0), 45.0, -0.5),
    # P = (v . th) / (th . th), v = (300, 20, 30): (75000 + 300 + 450) / 62950
    ((300.0, 20.0, -30.0), 45.0, -(0.5 + 75750 / TH_DOT_TH)),
    ((400.0, 0.0, 0.0), 100.0, -((1 - 100 / 90) + 400 * 250 / TH_DOT_TH)),  # about rho / 251.8
    ((100.0, 16.0, 0.0), 90.0, -(16 * 15 / TH_DOT_TH)),                      # an angle weighs |angle| / 4197
])
def test_reward_x_least_squares_penalty_of_the_original(exact, obs, vx, expected):
    assert m.reward_x(*obs, vx, exact) == pytest.approx(expected, rel=1e-15)


def test_reward_x_penalty_matches_the_originals_octave_value(make_simulator):
    # MATLAB/Octave: thres = [300 20 25] > [250 15 15]; sum(thres .* [300 20 25] .*1/[250 15 15]) = 1.2021
    vx = 90.0  # (1 - vx / 90) = 0 leaves the penalty alone
    lsq = -m.reward_x(300.0, 20.0, -25.0, vx, make_simulator(rx_penalty="lsq").p)
    total = -m.reward_x(300.0, 20.0, -25.0, vx, make_simulator(rx_penalty="sum").p)
    assert round(lsq, 4) == 1.2021
    assert total == pytest.approx(300 / 250 + 20 / 15 + 25 / 15) == pytest.approx(4.2)


def test_the_original_profile_computes_the_least_squares_penalty(make_simulator):
    assert make_simulator().p.rx_penalty == m.RX_LSQ


@pytest.mark.parametrize("phi, expected", [(0.0, 2.0), (2.25, 1.5), (-2.25, 1.5), (-4.5, 1.0), (5.0, -1.0)])
def test_reward_y(exact, phi, expected):
    assert m.reward_y(phi, exact) == pytest.approx(expected)


@pytest.mark.parametrize("gamma, phi, expected", [(0.0, 0.0, 3.0), (2.25, -2.25, 2.0), (4.5, 4.5, 1.0),
                                                  (5.0, 0.0, -1.0), (0.0, -5.0, -1.0)])
def test_reward_theta(exact, gamma, phi, expected):
    assert m.reward_theta(gamma, phi, exact) == pytest.approx(expected)


def test_step_rewards_use_the_observation_and_the_requested_vx(make_simulator):
    sim = make_simulator(noise=0.0)
    sim.reset(seed=0)
    obs, r, terminated, truncated, info = sim.step([100.0, 0.0, 0.0])
    assert sim.world[m.VX] == pytest.approx(1.0 + 100 / 3)  # the walk engine is still accelerating
    assert obs[0] < 250.0 and obs[1] == 0.0 and obs[2] == 0.0
    assert r == pytest.approx([100.0 / 90.0, 2.0, 3.0])  # r_x from the requested 100, not 34.3
    assert not terminated and not truncated and info["termination"] == "running"
    assert not info["fault"]


def test_fault_is_judged_on_ground_truth(make_simulator):
    sim = make_simulator(noise=0.0)
    sim.reset(seed=0)
    sim.world[m.BX] = 400.0  # rho > 250
    _, _, _, _, info = sim.step([50.0, 0.0, 0.0])
    assert info["fault"] and info["truth"][0] > 250.0


# -- reset and termination -----------------------------------------------------------------

def test_reset_starts_at_the_origin_and_advances_the_world_once(make_simulator):
    sim = make_simulator(noise=0.0)
    obs, _ = sim.reset(seed=0)
    # robot at (0, 0, 0) with v = (1, 0, 0) walks 0.2 mm; the ball waits at (250, 0)
    assert sim.world[m.X] == pytest.approx(0.2)
    assert (sim.world[m.BX], sim.world[m.BY], sim.world[m.BV]) == (250.0, 0.0, 0.0)
    assert obs == pytest.approx([249.8, 0.0, 0.0])
    assert sim.steps == 0


def start(sim, **state):
    sim.reset(seed=0)
    for k, v in state.items():
        sim.world[getattr(m, k)] = v
    return sim


@pytest.mark.parametrize("state, speeds, reason", [
    ({"X": 5990.0, "VX": 100.0, "BX": 6100.0}, (100.0, 0.0, 0.0), "goal"),
    ({"BX": -200.0}, (1.0, 0.0, 0.0), "ball_lost"),                                # |gamma| > 90
    ({"Y": 3100.0, "BY": 3100.0}, (1.0, 0.0, 0.0), "left_field"),                  # robot off
    ({"Y": 2900.0, "BX": 100.0, "BY": 3050.0}, (1.0, 0.0, 0.0), "left_field"),     # ball off
])
def test_termination_reasons_are_terminated_not_truncated(make_simulator, state, speeds, reason):
    sim = start(make_simulator(noise=0.0), **state)
    _, _, terminated, truncated, info = sim.step(speeds)
    assert info["termination"] == reason
    assert terminated and not truncated


def test_ball_lost_when_phi_exceeds_150(make_simulator):
    # the target behind the robot: the ball straight ahead (gamma = 0) but phi = -180
    sim = make_simulator(noise=0.0, target=[-8000.0, 0.0])
    sim.reset(seed=0)
    obs, _, terminated, truncated, info = sim.step((1.0, 0.0, 0.0))
    assert obs[1] == 0.0 and abs(obs[2]) == 180.0
    assert info["termination"] == "ball_lost" and terminated and not truncated


def test_time_limit_truncates(make_simulator):
    sim = make_simulator(noise=0.0)
    sim.reset(seed=0)
    sim.steps = 4999  # t = 5000 * 0.2 = 1000 s is not yet past the limit
    _, _, terminated, truncated, info = sim.step((1.0, 0.0, 0.0))
    assert info["termination"] == "running" and not terminated and not truncated
    _, _, terminated, truncated, info = sim.step((1.0, 0.0, 0.0))  # t = 1000.2 s > 1000 s
    assert info["termination"] == "time_limit"
    assert truncated and not terminated


def test_termination_precedence_goal_over_time_limit(make_simulator):
    sim = start(make_simulator(noise=0.0), X=5990.0, VX=100.0, BX=6100.0)
    sim.steps = 6000
    _, _, terminated, truncated, info = sim.step((100.0, 0.0, 0.0))
    assert info["termination"] == "goal" and terminated and not truncated


@pytest.mark.parametrize("ball_line_goal, seen, reason", [
    (False, 1.0, m.RUNNING), (True, 1.0, m.RUNNING), (True, 1.01, m.GOAL), (False, 1.01, m.RUNNING)])
def test_ball_line_goal_uses_the_observed_ball_x(make_simulator, ball_line_goal, seen, reason):
    # the robot is short of the line; the ball at 5990 mm is past it only as seen (5990 * 1.01)
    sim = make_simulator(noise=0.0, ball_line_goal=ball_line_goal)
    w = world(x=5700.0, ball=(5990.0, 0.0))
    g = np.zeros(5)
    m.geometry(w, sim.p, g)
    assert m.termination(w, g, sim.p, 1, seen) == reason


def test_ball_line_goal_ends_an_episode_when_the_ball_crosses_first(make_simulator):
    for flag, reason in ((True, "goal"), (False, "running")):
        sim = start(make_simulator(noise=0.0, ball_line_goal=flag), X=5600.0, VX=100.0, BX=6100.0)
        _, _, terminated, _, info = sim.step((100.0, 0.0, 0.0))
        assert info["termination"] == reason and terminated == flag


def test_termination_codes_match_the_interface_names():
    from dribble.interfaces import TERMINATIONS

    codes = (m.RUNNING, m.GOAL, m.BALL_LOST, m.LEFT_FIELD, m.TIME_LIMIT)
    assert [TERMINATIONS[c] for c in codes] == ["running", "goal", "ball_lost", "left_field", "time_limit"]


# -- Gymnasium-style seeding ---------------------------------------------------------------

def rollout(sim, seed, steps=40):
    obs, _ = sim.reset(seed=seed)
    out = [obs]
    for k in range(steps):
        obs, r, terminated, truncated, _ = sim.step((60.0 + k, 5.0, -3.0))
        out += [obs, r]
        if terminated or truncated:
            break
    return np.concatenate(out)


def test_reset_with_a_seed_reproduces_the_episode(make_simulator):
    sim = make_simulator(noise=0.15)
    a = rollout(sim, seed=7)
    rollout(sim, seed=8)
    b = rollout(sim, seed=7)
    assert np.array_equal(a, b)
    assert np.array_equal(a, rollout(make_simulator(noise=0.15, seed=99), seed=7))  # same in a new instance


def test_different_seeds_give_different_episodes(make_simulator):
    sim = make_simulator(noise=0.15)
    assert not np.array_equal(rollout(sim, seed=7), rollout(sim, seed=8))


def test_reset_without_a_seed_continues_the_stream(make_simulator):
    sim = make_simulator(noise=0.15)
    first = rollout(sim, seed=7)
    second = rollout(sim, seed=None)
    assert not np.array_equal(first, second)
    replay = make_simulator(noise=0.15)
    rollout(replay, seed=7)
    assert np.array_equal(second, rollout(replay, seed=None))


def test_noise_is_the_configs_and_cannot_be_set(make_simulator):
    sim = make_simulator(noise=0.15)
    assert sim.noise == 0.15 and sim.p.noise == 0.15
    with pytest.raises(AttributeError):
        sim.noise = 0.0
