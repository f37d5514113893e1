"""The kinematic dribbling model of MODEL.md, one step at a time.

Every function here is ``register_jitable``: called from Python it runs as plain, interpreted
Python (the reference path); called from a compiled kernel it is compiled inline (the fast path).
One source for both paths is what makes their tables bit-identical.

World state ``w`` (float64[10]): x, y, theta, vx, vy, vtheta, ball x, ball y, ball speed, ball
direction. Parameters ``p`` are the named record :class:`Params`, built by
``kinematic.params``. Units: mm, mm/s, degrees, seconds.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba.extending import overload, register_jitable

from dribble import protocol

# world state
STATE = ("x", "y", "theta", "vx", "vy", "vtheta", "ball_x", "ball_y", "ball_speed", "ball_direction")
X, Y, TH, VX, VY, VTH, BX, BY, BV, BD = range(len(STATE))
N_WORLD = len(STATE)
# geometry (true values): rho, gamma, phi, alpha, beta
RHO, GAMMA, PHI, ALPHA, BETA = range(5)

class Params(NamedTuple):
    """The model's parameters, built by ``kinematic.params`` from a simulator's config (MODEL.md).

    Per-component values (x, y, theta) are 3-tuples. ``rx_penalty`` is ``RX_LSQ`` or ``RX_SUM``;
    ``ball_line_goal`` is 1.0 or 0.0."""

    dt: float
    ball_friction: float
    dmax: tuple  # walk-engine rate limit per step
    actuation_gain: float
    spread: tuple  # actuation spread s = NOISE * spread
    vmin: tuple
    vmax: tuple
    push_radius: float
    kick_gain: float
    kick_noise: float
    kick_dir_sd: float
    kick_sd_base: float
    kick_sd_noise: float
    kick_clip: float
    perception_noise: float
    ball_start: float
    target_x: float
    target_y: float
    goal_x: float
    field_half_width: float
    lost_gamma: float
    lost_phi: float
    time_limit: float
    noise: float
    rho_th: float
    gamma_th: float
    phi_th: float
    vx_reward_ref: float
    align_th: float
    rx_penalty: float
    ball_line_goal: float


RUNNING, GOAL, BALL_LOST, LEFT_FIELD, TIME_LIMIT = range(5)  # dribble.interfaces.TERMINATIONS
RX_SUM, RX_LSQ = 0.0, 1.0  # the vx penalty's two forms (``p.rx_penalty``, see ``reward_x``)


@register_jitable
def wrap(a):
    """Wrap an angle in degrees to [-180, 180)."""
    r = (a + 180.0) % 360.0 - 180.0
    return -180.0 if r >= 180.0 else r  # (a + 180) % 360 can round up to 360


@register_jitable
def clip(v, lo, hi):
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


@register_jitable
def norm(x, y):
    """sqrt(x^2 + y^2), written out: numba's math.hypot rounds differently from the C library's."""
    return math.sqrt(x * x + y * y)


@register_jitable
def geometry(w, p, g):
    """rho, gamma, phi, alpha, beta of MODEL.md step 4, in the robot frame, into ``g``."""
    c = math.cos(math.radians(w[TH]))
    s = math.sin(math.radians(w[TH]))
    dx = w[BX] - w[X]
    dy = w[BY] - w[Y]
    bxr = c * dx + s * dy
    byr = -s * dx + c * dy
    tx = p.target_x - w[X]
    ty = p.target_y - w[Y]
    gamma = math.degrees(math.atan2(byr, bxr))
    alpha = math.degrees(math.atan2(-s * tx + c * ty, c * tx + s * ty))
    # beta: the angle at the target between the robot and the ball
    ax = w[X] - p.target_x
    ay = w[Y] - p.target_y
    ux = w[BX] - p.target_x
    uy = w[BY] - p.target_y
    den = norm(ax, ay) * norm(ux, uy)
    cosb = 1.0 if den == 0.0 else clip((ax * ux + ay * uy) / den, -1.0, 1.0)
    beta = math.degrees(math.acos(cosb))
    if gamma < alpha:
        beta = -beta
    g[RHO] = norm(bxr, byr)
    g[GAMMA] = wrap(gamma)
    g[PHI] = wrap(alpha - beta - gamma)
    g[ALPHA] = wrap(alpha)
    g[BETA] = beta


@register_jitable
def walk_engine(w, vreq, p, rng):
    """MODEL.md step 1: rate limit, one actuation-noise scalar for all components, speed limits."""
    noise = p.noise
    n = rng.standard_normal()
    for i in range(3):
        v = w[VX + i] + clip(vreq[i] - w[VX + i], -p.dmax[i], p.dmax[i])
        s = noise * p.spread[i]
        v = v * clip(1.0 + p.actuation_gain * n, 1.0 - s, 1.0 + s)
        w[VX + i] = clip(v, p.vmin[i], p.vmax[i])


@register_jitable
def world_step(w, vreq, p, rng, g):
    """Advance the world by one period dt for requested speeds ``vreq`` (MODEL.md steps 1-5)."""
    dt = p.dt
    noise = p.noise
    walk_engine(w, vreq, p, rng)  # 1.
    # 2. the ball rolls with its previous speed and direction, slowed by rolling friction
    bd = math.radians(w[BD])
    w[BX] += w[BV] * dt * math.cos(bd)
    w[BY] += w[BV] * dt * math.sin(bd)
    w[BV] = math.sqrt(max(0.0, w[BV] * w[BV] - 2.0 * p.ball_friction * w[BV] * dt))
    # 3. the robot moves in its body frame
    th_old = w[TH]
    t = math.radians(th_old)
    vx = w[VX]
    vy = w[VY]
    w[X] += (vx * math.cos(t) - vy * math.sin(t)) * dt
    w[Y] += (vx * math.sin(t) + vy * math.cos(t)) * dt
    w[TH] = wrap(th_old + w[VTH] * dt)
    # 4. geometry in the new robot frame
    geometry(w, p, g)
    # 5. push: an in-walk kick whose speed grows like 0.1 |v|^2
    if g[RHO] < p.push_radius:
        c = p.kick_clip
        n1 = clip(rng.standard_normal() * (p.kick_sd_base + p.kick_sd_noise * noise), -c, c)
        n2 = clip(rng.standard_normal() * (p.kick_sd_noise * noise), -c, c)
        d_old = w[BD]
        w[BD] = wrap(math.degrees(math.atan2(w[BY] - w[Y], w[BX] - w[X])) + p.kick_dir_sd * n1)
        speed = norm(vx, vy)
        heading = math.degrees(math.atan2(vy, vx)) + th_old
        kick = (p.kick_gain * speed + p.kick_noise * n2) * math.cos(math.radians(d_old - heading))
        w[BV] = max(0.0, kick * speed / 100.0)


@register_jitable
def observe(g, p, rng, obs):
    """MODEL.md step 6: one multiplicative perception error for the whole (rho, gamma, phi).

    Returns the factor 1 + u, which the original also applies to the ball's x position
    (the ball-line termination, ``termination``)."""
    a = p.perception_noise * p.noise
    u = -a + 2.0 * a * rng.random()
    obs[0] = g[RHO] * (1.0 + u)
    obs[1] = g[GAMMA] * (1.0 + u)
    obs[2] = g[PHI] * (1.0 + u)
    return 1.0 + u


@register_jitable
def reset_world(w, p, rng, g, obs):
    """Start pose, ball at rest in front, v = (1, 0, 0); the world is advanced once."""
    for i in range(N_WORLD):
        w[i] = 0.0
    w[VX] = 1.0
    w[BX] = p.ball_start
    vreq = (w[VX], w[VY], w[VTH])
    world_step(w, vreq, p, rng, g)
    observe(g, p, rng, obs)


@register_jitable
def reward_x(rho, gamma, phi, vx, p):
    """r_x of MODEL.md, Rewards: vx / Vx' when the ball is controlled at speed, else -[(1 - vx / Vx') + P].

    P takes the thresholded terms v = (rho, |gamma|, |phi|), each kept only past its threshold
    th = (rho_th, gamma_th, phi_th), in one of two forms (``p.rx_penalty``):
    RX_LSQ, the original's MATLAB line ``sum(thres .* v .*1/th_max)``, which parses as the row-vector
    mrdivide (v * 1) / th, the least-squares scalar (v . th) / (th . th); RX_SUM, the paper's
    text, the per-term sum v0 / th0 + v1 / th1 + v2 / th2.
    """
    ref = p.vx_reward_ref
    t0, t1, t2 = p.rho_th, p.gamma_th, p.phi_th
    v0 = rho if rho > t0 else 0.0
    v1 = abs(gamma) if abs(gamma) > t1 else 0.0
    v2 = abs(phi) if abs(phi) > t2 else 0.0
    if v0 == 0.0 and v1 == 0.0 and v2 == 0.0 and vx >= ref:
        return vx / ref
    r = 1.0 - vx / ref
    if p.rx_penalty == RX_LSQ:
        r += (v0 * t0 + v1 * t1 + v2 * t2) / (t0 * t0 + t1 * t1 + t2 * t2)
    else:  # term by term (adding a zero term is exact)
        r += v0 / t0
        r += v1 / t1
        r += v2 / t2
    return -r


@register_jitable
def reward_y(phi, p):
    th = p.align_th
    if abs(phi) <= th:
        return 1.0 + (1.0 - abs(phi) / th)
    return -1.0


@register_jitable
def reward_theta(gamma, phi, p):
    th = p.align_th
    if abs(gamma) <= th and abs(phi) <= th:
        return 1.0 + (1.0 - abs(gamma) / th) + (1.0 - abs(phi) / th)
    return -1.0


@register_jitable
def rewards(obs, vreq, p, r):
    """Per-agent rewards from the observation and the requested vx."""
    r[0] = reward_x(obs[0], obs[1], obs[2], vreq[0], p)
    r[1] = reward_y(obs[2], p)
    r[2] = reward_theta(obs[1], obs[2], p)


@register_jitable
def is_fault(g, p):
    """Fault state on ground truth: the ball is not under control."""
    return g[RHO] > p.rho_th or abs(g[GAMMA]) > p.gamma_th or abs(g[PHI]) > p.phi_th


@register_jitable
def termination(w, g, p, steps, seen):
    """Termination code after ``steps`` decisions: goal, ball lost, left field, time limit, or 0.

    ``seen`` is the perception factor of this step (``observe``): with ``p.ball_line_goal`` set, the
    observed ball x (true x times ``seen``) passing the goal line is a goal too, as in the
    original's reward function up to the CoSh runs (MODEL.md, Simulator, step 7)."""
    if w[X] > p.goal_x or (p.ball_line_goal > 0.0 and w[BX] * seen > p.goal_x):
        return GOAL
    if abs(g[GAMMA]) > p.lost_gamma or abs(g[PHI]) > p.lost_phi:
        return BALL_LOST
    if abs(w[Y]) > p.field_half_width or abs(w[BY]) > p.field_half_width:
        return LEFT_FIELD
    if steps * p.dt > p.time_limit:
        return TIME_LIMIT
    return RUNNING


@register_jitable
def outcome(code):
    """(terminated, truncated) of a termination code: the time limit truncates, the others terminate."""
    return code != RUNNING and code != TIME_LIMIT, code == TIME_LIMIT


@register_jitable
def decision(w, vreq, p, rng, g, obs, r, steps):
    """One decision period as an episode sees it: the world advances under ``vreq``, the agents
    observe and are rewarded; returns (termination code after ``steps`` decisions, fault state)."""
    world_step(w, vreq, p, rng, g)
    seen = observe(g, p, rng, obs)
    rewards(obs, vreq, p, r)
    return termination(w, g, p, steps, seen), is_fault(g, p)


# -- the model as the episode protocol's world (dribble.protocol) ------------------------------

class World(NamedTuple):
    """The kinematic world of one simulator: parameters, state ``w`` (:data:`STATE`) and geometry ``g``."""

    p: Params
    w: np.ndarray
    g: np.ndarray


# The hooks run without numba's reference counting (``_nrt=False``, as the learners' hooks): they
# allocate nothing and only borrow the caller's arrays, so counting references to them on every
# call would be pure cost. They are the overloads' implementations themselves.

@register_jitable(_nrt=False)
def episode_reset(world, rng, obs):
    reset_world(world.w, world.p, rng, world.g, obs)


@register_jitable(_nrt=False)
def episode_step(world, rng, speeds, steps, obs, r):
    code, fault = decision(world.w, speeds, world.p, rng, world.g, obs, r, steps)
    terminated, truncated = outcome(code)
    return code, fault, terminated, truncated


@overload(protocol.world_reset, jit_options={"_nrt": False})
def _world_reset(world, rng, obs):
    if protocol.is_record(world, World):
        return episode_reset


@overload(protocol.world_step, jit_options={"_nrt": False})
def _world_step(world, rng, speeds, steps, obs, r):
    if protocol.is_record(world, World):
        return episode_step
