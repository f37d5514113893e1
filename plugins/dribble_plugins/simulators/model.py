"""The kinematic dribbling model of MODEL.md, one step at a time.

Every function here is ``register_jitable``: called from Python it runs as plain, interpreted
Python (the reference path); called from a compiled kernel it is compiled inline (the fast path).
One source for both paths is what makes their tables bit-identical.

World state ``w`` (float64[10]): x, y, theta, vx, vy, vtheta, ball x, ball y, ball speed, ball
direction. Parameters ``p`` (float64[N_PARAMS]) are indexed by the ``P_*`` constants below, built
by ``KinematicSimulator.kernel_spec``. Units: mm, mm/s, degrees, seconds.
"""
from __future__ import annotations

import math

from numba.extending import register_jitable

# world state
X, Y, TH, VX, VY, VTH, BX, BY, BV, BD = range(10)
N_WORLD = 10
# geometry (true values): rho, gamma, phi, alpha, beta
RHO, GAMMA, PHI, ALPHA, BETA = range(5)

PARAMS = (
    "dt", "ball_friction", "dmax_x", "dmax_y", "dmax_th", "actuation_gain", "spread_x", "spread_y",
    "spread_th", "vmin_x", "vmin_y", "vmin_th", "vmax_x", "vmax_y", "vmax_th", "push_radius",
    "kick_gain", "kick_noise", "kick_dir_sd", "kick_sd_base", "kick_sd_noise", "kick_clip",
    "perception_noise", "ball_start", "target_x", "target_y", "goal_x", "field_half_width",
    "lost_gamma", "lost_phi", "time_limit", "noise", "rho_th", "gamma_th", "phi_th",
    "vx_reward_ref", "align_th", "rx_penalty", "ball_line_goal",
)
(P_DT, P_FR, P_DMAX, _, _, P_ACT, P_SPREAD, _, _, P_VMIN, _, _, P_VMAX, _, _, P_PUSH_R,
 P_KICK_GAIN, P_KICK_NOISE, P_KICK_DIR, P_KSD_BASE, P_KSD_NOISE, P_KCLIP, P_PERC, P_BALL0,
 P_TX, P_TY, P_GOAL_X, P_FIELD_Y, P_LOST_G, P_LOST_P, P_TMAX, P_NOISE, P_RHO_TH, P_GAMMA_TH,
 P_PHI_TH, P_VX_REF, P_ALIGN_TH, P_RX_PENALTY, P_BALL_LINE) = range(len(PARAMS))
N_PARAMS = len(PARAMS)

RUNNING, GOAL, BALL_LOST, LEFT_FIELD, TIME_LIMIT = range(5)
RX_SUM, RX_LSQ = 0.0, 1.0  # the vx penalty's two forms (``P_RX_PENALTY``, see ``reward_x``)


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
    tx = p[P_TX] - w[X]
    ty = p[P_TY] - w[Y]
    gamma = math.degrees(math.atan2(byr, bxr))
    alpha = math.degrees(math.atan2(-s * tx + c * ty, c * tx + s * ty))
    # beta: the angle at the target between the robot and the ball
    ax = w[X] - p[P_TX]
    ay = w[Y] - p[P_TY]
    ux = w[BX] - p[P_TX]
    uy = w[BY] - p[P_TY]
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
    noise = p[P_NOISE]
    n = rng.standard_normal()
    for i in range(3):
        v = w[VX + i] + clip(vreq[i] - w[VX + i], -p[P_DMAX + i], p[P_DMAX + i])
        s = noise * p[P_SPREAD + i]
        v = v * clip(1.0 + p[P_ACT] * n, 1.0 - s, 1.0 + s)
        w[VX + i] = clip(v, p[P_VMIN + i], p[P_VMAX + i])


@register_jitable
def world_step(w, vreq, p, rng, g):
    """Advance the world by one period dt for requested speeds ``vreq`` (MODEL.md steps 1-5)."""
    dt = p[P_DT]
    noise = p[P_NOISE]
    walk_engine(w, vreq, p, rng)  # 1.
    # 2. the ball rolls with its previous speed and direction, slowed by rolling friction
    bd = math.radians(w[BD])
    w[BX] += w[BV] * dt * math.cos(bd)
    w[BY] += w[BV] * dt * math.sin(bd)
    w[BV] = math.sqrt(max(0.0, w[BV] * w[BV] - 2.0 * p[P_FR] * w[BV] * dt))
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
    if g[RHO] < p[P_PUSH_R]:
        c = p[P_KCLIP]
        n1 = clip(rng.standard_normal() * (p[P_KSD_BASE] + p[P_KSD_NOISE] * noise), -c, c)
        n2 = clip(rng.standard_normal() * (p[P_KSD_NOISE] * noise), -c, c)
        d_old = w[BD]
        w[BD] = wrap(math.degrees(math.atan2(w[BY] - w[Y], w[BX] - w[X])) + p[P_KICK_DIR] * n1)
        speed = norm(vx, vy)
        heading = math.degrees(math.atan2(vy, vx)) + th_old
        kick = (p[P_KICK_GAIN] * speed + p[P_KICK_NOISE] * n2) * math.cos(math.radians(d_old - heading))
        w[BV] = max(0.0, kick * speed / 100.0)


@register_jitable
def observe(g, p, rng, obs):
    """MODEL.md step 6: one multiplicative perception error for the whole (rho, gamma, phi).

    Returns the factor 1 + u, which the original also applies to the ball's x position
    (the ball-line termination, ``termination``)."""
    a = p[P_PERC] * p[P_NOISE]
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
    w[BX] = p[P_BALL0]
    vreq = (w[VX], w[VY], w[VTH])
    world_step(w, vreq, p, rng, g)
    observe(g, p, rng, obs)


@register_jitable
def reward_x(rho, gamma, phi, vx, p):
    """r_x of MODEL.md, Rewards: vx / Vx' when the ball is controlled at speed, else -[(1 - vx / Vx') + P].

    P takes the thresholded terms v = (rho, |gamma|, |phi|), each kept only past its threshold
    th = (rho_th, gamma_th, phi_th), in one of two forms (``P_RX_PENALTY``):
    RX_LSQ, the original's MATLAB line ``sum(thres .* v .*1/th_max)``, which parses as the row-vector
    mrdivide (v * 1) / th, the least-squares scalar (v . th) / (th . th); RX_SUM, the paper's
    text, the per-term sum v0 / th0 + v1 / th1 + v2 / th2.
    """
    ref = p[P_VX_REF]
    t0, t1, t2 = p[P_RHO_TH], p[P_GAMMA_TH], p[P_PHI_TH]
    v0 = rho if rho > t0 else 0.0
    v1 = abs(gamma) if abs(gamma) > t1 else 0.0
    v2 = abs(phi) if abs(phi) > t2 else 0.0
    if v0 == 0.0 and v1 == 0.0 and v2 == 0.0 and vx >= ref:
        return vx / ref
    r = 1.0 - vx / ref
    if p[P_RX_PENALTY] == RX_LSQ:
        r += (v0 * t0 + v1 * t1 + v2 * t2) / (t0 * t0 + t1 * t1 + t2 * t2)
    else:  # term by term (adding a zero term is exact)
        r += v0 / t0
        r += v1 / t1
        r += v2 / t2
    return -r


@register_jitable
def reward_y(phi, p):
    th = p[P_ALIGN_TH]
    if abs(phi) <= th:
        return 1.0 + (1.0 - abs(phi) / th)
    return -1.0


@register_jitable
def reward_theta(gamma, phi, p):
    th = p[P_ALIGN_TH]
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
    return g[RHO] > p[P_RHO_TH] or abs(g[GAMMA]) > p[P_GAMMA_TH] or abs(g[PHI]) > p[P_PHI_TH]


@register_jitable
def termination(w, g, p, steps, seen):
    """Termination code after ``steps`` decisions: goal, ball lost, left field, time limit, or 0.

    ``seen`` is the perception factor of this step (``observe``): with ``P_BALL_LINE`` set, the
    observed ball x (true x times ``seen``) passing the goal line is a goal too, as in the
    original's reward function up to the CoSh runs (MODEL.md, Simulator, step 7)."""
    if w[X] > p[P_GOAL_X] or (p[P_BALL_LINE] > 0.0 and w[BX] * seen > p[P_GOAL_X]):
        return GOAL
    if abs(g[GAMMA]) > p[P_LOST_G] or abs(g[PHI]) > p[P_LOST_P]:
        return BALL_LOST
    if abs(w[Y]) > p[P_FIELD_Y] or abs(w[BY]) > p[P_FIELD_Y]:
        return LEFT_FIELD
    if steps * p[P_DT] > p[P_TMAX]:
        return TIME_LIMIT
    return RUNNING


@register_jitable
def decision(w, vreq, p, rng, g, obs, r, steps):
    """One decision period as an episode sees it: the world advances under ``vreq``, the agents
    observe and are rewarded; returns (termination code after ``steps`` decisions, fault state)."""
    world_step(w, vreq, p, rng, g)
    seen = observe(g, p, rng, obs)
    rewards(obs, vreq, p, r)
    return termination(w, g, p, steps, seen), is_fault(g, p)
