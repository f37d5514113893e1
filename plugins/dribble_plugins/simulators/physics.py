"""``simulator=physics``: the dribbling field as a top-down rigid-body world (pymunk / Chipmunk2D).

The robot is driven exactly as in the kinematic model (MODEL.md, Simulator, steps 1 and 3: the
same walk engine, rate limits, actuation noise and body-frame motion), but the ball is a dynamic
body that only moves when something touches it. There is no scripted in-walk kick (step 5):

- the robot is a kinematic torso (a box behind the feet) plus one swinging foot, a kinematic
  circle at the front whose side alternates with the gait phase (left, right, left, ... one walk
  step per decision period) and which swings forward relative to the torso at ``swing_gain``
  times the walking speed, as a swing foot does;
- the ball is a dynamic circle; the foot contact has restitution and Coulomb friction;
- rolling resistance on the ground is a speed-dependent deceleration applied every substep:
  a(V) = a_fast + (a_slow - a_fast) / (1 + (V / V_c)^k). A slow ball dies quickly; a fast one
  runs on, as the kinematic model's kick grows like |v|^2 (docs/physics.md, Calibration).

Observation, rewards, fault state and termination are the kinematic model's own functions
(:mod:`.model`) on the same world-state layout, so every measure means the same on both.
Units: mm, mm/s, degrees, seconds; pymunk works in mm and radians. The space is rebuilt at every
reset, so an episode depends only on the random stream, not on the episodes before it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from dribble.config import ConfigError, field, nonneg, positive
from dribble.interfaces import TERMINATIONS
from dribble.registry import register

from . import kinematic, model


def _substeps(v) -> str | None:
    ok = isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 100
    return None if ok else "an integer in [1, 100]"


@dataclass
class PhysicsConfig(kinematic.WorldConfig):
    name: str = "physics"
    # -- the rigid-body world (calibrated values: docs/physics.md) -----------------------------
    substeps: int = field(5, check=_substeps, doc="pymunk steps per decision period")
    solver_iterations: int = field(10, check=_substeps, doc="Chipmunk contact-solver iterations per substep")
    ball_radius: float = field(32.5, check=positive, doc="mm (the 65 mm street-hockey ball)")
    ball_mass: float = field(55.0, check=positive, doc="g; cancels out against a kinematic robot (docs/physics.md)")
    roll_decel_slow: float = field(2000.0, check=nonneg, doc="a_slow: rolling deceleration of a slow ball (mm/s^2)")
    roll_decel_fast: float = field(2.0, check=nonneg, doc="a_fast: rolling deceleration of a fast ball (mm/s^2)")
    roll_crossover: float = field(25.0, check=positive, doc="V_c: ball speed where a(V) is half-way (mm/s)")
    roll_exponent: float = field(2.5, check=positive, doc="k: how sharply a(V) falls from a_slow to a_fast around V_c")
    foot_restitution: float = field(0.5, check=nonneg, doc="foot-ball coefficient of restitution")
    foot_friction: float = field(0.5, check=nonneg, doc="foot-ball Coulomb friction coefficient")
    foot_radius: float = field(15.0, check=positive, doc="mm")
    foot_forward: float = field(-20.0, doc="foot centre ahead of the robot's reference point at mid-swing (mm)")
    foot_side: float = field(10.0, check=nonneg, doc="lateral foot offset, alternating sides each walk step (mm)")
    swing_gain: float = field(1.0, check=nonneg, doc="swing-foot speed relative to the torso / walking speed")
    torso_length: float = field(120.0, check=positive, doc="the torso box behind the feet (mm)")
    torso_width: float = field(120.0, check=positive)

    def check(self, prefix: str) -> None:
        super().check(prefix)
        if self.foot_side >= self.ball_radius + self.foot_radius:
            raise ConfigError(f"{prefix}.foot_side", self.foot_side,
                              f"a value < ball_radius + foot_radius = {self.ball_radius + self.foot_radius}")


def params(cfg: PhysicsConfig) -> np.ndarray:
    """The :mod:`.model` parameter vector for the shared fields (kick and roll entries unused here)."""
    shared = {f for f in kinematic.KinematicConfig.__dataclass_fields__ if f != "name"}
    return kinematic.params(kinematic.KinematicConfig(**{k: getattr(cfg, k) for k in shared if hasattr(cfg, k)}))


def rolling_deceleration(speed: float, slow: float, fast: float, crossover: float, exponent: float) -> float:
    """a(V) = a_fast + (a_slow - a_fast) / (1 + (V / V_c)^k), mm/s^2."""
    return fast + (slow - fast) / (1.0 + (speed / crossover) ** exponent)


@register("simulator", "physics", PhysicsConfig)
class PhysicsSimulator(kinematic.WorldSimulator):
    """Gymnasium-style ``reset(seed=...)`` / ``step(speeds)`` over a pymunk space."""

    skip_quiet_steps = True  # a ball at rest out of reach cannot move: no substeps then (exact)

    def __init__(self, cfg: PhysicsConfig):
        super().__init__(cfg, params(cfg))
        self.rewards_out = np.zeros(3)
        self.vreq = np.zeros(3)
        self.h = cfg.dt / cfg.substeps
        # a robot shape never reaches further than this from the reference point (mm)
        self.reach = (math.hypot(cfg.torso_length + 2.0 * cfg.foot_radius, cfg.torso_width / 2.0)
                      + abs(cfg.foot_forward) + cfg.foot_side + cfg.foot_radius
                      + cfg.swing_gain * max(abs(v) for v in cfg.vmax + cfg.vmin) * cfg.dt)
        self._build()

    # -- the world ---------------------------------------------------------------------------
    def _build(self) -> None:
        """A fresh space: no contact cache or spatial index carried over from an earlier episode."""
        c = self.cfg
        space = pymunk.Space()
        if hasattr(pymunk, "SolverMode"):  # pymunk >= 7.4: its accelerated solvers order contacts per CPU
            space.solver_mode = pymunk.SolverMode.BASELINE
        space.iterations = c.solver_iterations
        space.gravity = (0.0, 0.0)  # top-down: gravity acts through the rolling resistance only
        self.torso = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        back, front = -2.0 * c.foot_radius - c.torso_length, -2.0 * c.foot_radius
        half = c.torso_width / 2.0
        torso = pymunk.Poly(self.torso, [(back, -half), (front, -half), (front, half), (back, half)])
        self.foot = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        foot = pymunk.Circle(self.foot, c.foot_radius)
        self.ball = pymunk.Body(c.ball_mass, math.inf)  # no spin about the vertical axis
        ball = pymunk.Circle(self.ball, c.ball_radius)
        # Chipmunk multiplies the two shapes' coefficients: the ball's are 1, so the foot's rule
        for shape, e, mu in ((torso, c.foot_restitution, c.foot_friction), (foot, c.foot_restitution, c.foot_friction),
                             (ball, 1.0, 1.0)):
            shape.elasticity, shape.friction = e, mu
        space.add(self.torso, torso, self.foot, foot, self.ball, ball)
        self.space = space

    def _place_robot(self) -> None:
        """Torso and foot poses and velocities for this decision period (velocities stay constant)."""
        c, w = self.cfg, self.world
        t = math.radians(w[model.TH])
        cos_t, sin_t = math.cos(t), math.sin(t)
        vx, vy, omega = w[model.VX], w[model.VY], math.radians(w[model.VTH])
        wvx, wvy = vx * cos_t - vy * sin_t, vx * sin_t + vy * cos_t  # MODEL.md step 3: heading of the step start
        self.torso.position = (w[model.X], w[model.Y])
        self.torso.angle = t
        self.torso.velocity = (wvx, wvy)
        self.torso.angular_velocity = omega
        # the swing foot: this step's side, starting half a swing behind its mid-swing point
        side = c.foot_side if self.steps % 2 == 0 else -c.foot_side
        g = c.swing_gain
        ox = c.foot_forward - 0.5 * g * vx * self.dt
        oy = side - 0.5 * g * vy * self.dt
        fx, fy = ox * cos_t - oy * sin_t, ox * sin_t + oy * cos_t
        self.foot.position = (w[model.X] + fx, w[model.Y] + fy)
        self.foot.angle = t
        self.foot.velocity = (wvx + g * wvx - omega * fy, wvy + g * wvy + omega * fx)
        self.foot.angular_velocity = omega

    def _advance(self) -> None:
        """One decision period: the walk engine has set v; robot and ball move for dt."""
        c, w = self.cfg, self.world
        ball = self.ball
        # a ball at rest out of the robot's reach stays where it is: skip the substeps
        moving = w[model.BV] > 0.0
        travel = self.dt * (abs(w[model.VX]) + abs(w[model.VY]) + abs(math.radians(w[model.VTH])) * self.reach)
        near = self.geo[model.RHO] < self.reach + c.ball_radius + 2.0 * travel
        if moving or near or self.steps == 0 or not self.skip_quiet_steps:
            self._place_robot()
            h = self.h
            slow, fast, vc, k = c.roll_decel_slow, c.roll_decel_fast, c.roll_crossover, c.roll_exponent
            step = self.space.step
            for _ in range(c.substeps):
                bvx, bvy = ball.velocity
                speed = math.sqrt(bvx * bvx + bvy * bvy)
                if speed > 0.0:
                    loss = rolling_deceleration(speed, slow, fast, vc, k) * h
                    f = (speed - loss) / speed if speed > loss else 0.0
                    ball.velocity = (bvx * f, bvy * f)
                step(h)
            bx, by = ball.position
            bvx, bvy = ball.velocity
            w[model.BX], w[model.BY] = bx, by
            w[model.BV] = math.sqrt(bvx * bvx + bvy * bvy)
            w[model.BD] = math.degrees(math.atan2(bvy, bvx))
        # MODEL.md step 3, in closed form: the torso body moved by the same amount
        t = math.radians(w[model.TH])
        vx, vy = w[model.VX], w[model.VY]
        w[model.X] += (vx * math.cos(t) - vy * math.sin(t)) * self.dt
        w[model.Y] += (vx * math.sin(t) + vy * math.cos(t)) * self.dt
        w[model.TH] = model.wrap(w[model.TH] + w[model.VTH] * self.dt)
        model.geometry(w, self.p, self.geo)

    def place(self, robot=None, ball=None, ball_velocity=(0.0, 0.0), speeds=None) -> None:
        """Set a scene after ``reset``: robot pose (x, y, theta deg), its walk speeds, ball position and velocity."""
        w = self.world
        if robot is not None:
            w[model.X], w[model.Y], w[model.TH] = robot
        if speeds is not None:
            w[model.VX], w[model.VY], w[model.VTH] = speeds
        if ball is not None:
            w[model.BX], w[model.BY] = ball
            self.ball.position = tuple(ball)
        self.ball.velocity = tuple(ball_velocity)
        w[model.BV] = math.hypot(*ball_velocity)
        w[model.BD] = math.degrees(math.atan2(ball_velocity[1], ball_velocity[0]))
        model.geometry(w, self.p, self.geo)

    # -- the Simulator interface ---------------------------------------------------------------
    def reset(self, *, seed=None):
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        w = self.world
        w[:] = 0.0
        w[model.VX] = 1.0
        w[model.BX] = self.p.ball_start
        self._build()
        self.ball.position = (w[model.BX], w[model.BY])
        self.steps = 0
        # as the kinematic model: v = (1, 0, 0) and the world advanced once before the first decision
        model.geometry(w, self.p, self.geo)
        self.vreq[:] = w[model.VX:model.VTH + 1]
        model.walk_engine(w, self.vreq, self.p, self.np_random)
        self._advance()
        model.observe(self.geo, self.p, self.np_random, self.obs)
        return self.obs.copy(), {"truth": self.geo[:3].copy()}

    def step(self, speeds):
        vreq = self.vreq
        vreq[0], vreq[1], vreq[2] = speeds[0], speeds[1], speeds[2]
        self.steps += 1
        model.walk_engine(self.world, vreq, self.p, self.np_random)
        self._advance()
        seen = model.observe(self.geo, self.p, self.np_random, self.obs)
        r = self.rewards_out
        model.rewards(self.obs, vreq, self.p, r)
        code = model.termination(self.world, self.geo, self.p, self.steps, seen)
        info = {
            "fault": bool(model.is_fault(self.geo, self.p)),
            "termination": TERMINATIONS[code],
            "truth": self.geo[:3].copy(),
        }
        terminated, truncated = model.outcome(code)
        return self.obs.copy(), r.copy(), terminated, truncated, info
