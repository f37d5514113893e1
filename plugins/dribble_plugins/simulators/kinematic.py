"""``simulator=kinematic``: the dribbling model that produced the paper's numbers (MODEL.md)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dribble.config import PluginConfig, field, length, nonneg, one_of, positive
from dribble.interfaces import TERMINATIONS, Simulator
from dribble.registry import register

from . import model


@dataclass
class WorldConfig(PluginConfig):
    """The field, the walk engine, perception, rewards and termination: what every simulator of the
    dribbling task shares (MODEL.md). A simulator's config adds how the ball moves."""

    noise: float = field(0.05, check=nonneg, doc="NOISE: 0.05 learning from scratch, 0.1 with transfer, 0.15 tests")
    dt: float = field(0.2, check=positive, doc="decision period Ts (s)")
    report_speedup: float = field(1.5, check=positive, doc="t_DP = steps * dt / report_speedup")
    dmax_fraction: list = field(factory=lambda: [1 / 3, 1 / 3, 1 / 2], check=length(3, nonneg),
                                doc="walk-engine rate limit per step, as a fraction of vmax (dmax = vmax * this)")
    actuation_gain: float = field(0.3, check=nonneg, doc="v *= clip(1 + gain * n, 1 - s, 1 + s)")
    actuation_spread: list = field(factory=lambda: [0.15, 0.05, 0.03], check=length(3, nonneg), doc="s = NOISE * spread")
    vmin: list = field(factory=lambda: [1.0, -40.0, -40.0], check=length(3), doc="walk-engine lower speed limits")
    vmax: list = field(factory=lambda: [100.0, 40.0, 40.0], check=length(3), doc="walk-engine upper speed limits")
    perception_noise: float = field(0.0025, check=nonneg, doc="u ~ U(-a NOISE, a NOISE)")
    ball_start: float = field(250.0, check=nonneg, doc="ball x at reset (mm)")
    target: list = field(factory=lambda: [8000.0, 0.0], check=length(2))
    goal_x: float = field(6000.0, doc="success when robot x > goal_x")
    field_half_width: float = field(3000.0, check=positive)
    lost_gamma: float = field(90.0, check=positive)
    lost_phi: float = field(150.0, check=positive)
    time_limit: float = field(1000.0, check=positive, doc="truncated when t > time_limit (s)")
    rho_th: float = field(250.0, check=positive, doc="fault / reward thresholds")
    gamma_th: float = field(15.0, check=positive)
    phi_th: float = field(15.0, check=positive)
    vx_reward_ref: float = field(90.0, check=positive, doc="Vx' = 0.9 vx_max")
    align_th: float = field(4.5, check=positive, doc="r_y, r_theta thresholds (0.3 * 15)")
    rx_penalty: str = field("lsq", check=one_of("lsq", "sum"),
                            doc="r_x's penalty: lsq, the original's (v.th)/(th.th); sum, the paper's per-term sum")
    ball_line_goal: bool = field(False, doc="also a goal when the observed ball x passes goal_x (the original "
                                            "up to its CoSh runs: NASh, CoSh, RL-FLC)")

    @property
    def dmax(self) -> list[float]:
        """The rate limit per step, vmax * dmax_fraction: (100/3, 40/3, 20) in the original profile."""
        return [hi * f for hi, f in zip(self.vmax, self.dmax_fraction)]

    def check(self, prefix: str) -> None:
        from dribble.config import ConfigError

        for i, (lo, hi) in enumerate(zip(self.vmin, self.vmax)):
            if not hi > lo:
                raise ConfigError(f"{prefix}.vmax", self.vmax, f"each vmax > vmin={self.vmin} (component {i})")


@dataclass
class KinematicConfig(WorldConfig):
    name: str = "kinematic"
    ball_friction: float = field(150.0, check=nonneg, doc="rolling friction Fr (mm/s^2)")
    push_radius: float = field(30.0, check=nonneg, doc="the robot pushes the ball when rho < push_radius")
    kick_gain: float = field(10.0, check=nonneg)
    kick_noise: float = field(78.24, check=nonneg)
    kick_dir_sd: float = field(20.0, check=nonneg, doc="degrees per unit of n1")
    kick_sd_base: float = field(0.1, check=nonneg)
    kick_sd_noise: float = field(0.8, check=nonneg)
    kick_clip: float = field(2.0, check=positive)


class WorldSimulator(Simulator):
    """What every simulator of the task's world holds: the :mod:`.model` parameters ``p``
    (NOISE among them), the world state, geometry and observation buffers, and the step count."""

    def __init__(self, cfg: WorldConfig, p: model.Params):
        super().__init__(cfg)
        self.dt = cfg.dt
        self.report_speedup = cfg.report_speedup
        self.p = p
        self.np_random = np.random.default_rng()
        self.world = np.zeros(model.N_WORLD)
        self.geo = np.zeros(5)
        self.obs = np.zeros(3)
        self.steps = 0

    @property
    def noise(self) -> float:
        return float(self.p.noise)

    def state_layout(self) -> dict[str, int]:
        """Where each quantity sits in ``self.world``: :data:`.model.STATE`."""
        return {name: i for i, name in enumerate(model.STATE)}

    def max_steps(self) -> int:
        """The first step count n with n * dt > time_limit, as :func:`.model.termination` compares it
        (5001 in both profiles: 5000 * 0.2 is not past 1000 s)."""
        dt, limit = self.p.dt, self.p.time_limit
        n = max(1, math.floor(limit / dt))
        while n * dt <= limit:
            n += 1
        while n > 1 and (n - 1) * dt > limit:
            n -= 1
        return n

    def field_geometry(self) -> dict[str, Any]:
        c = self.cfg
        return {"target": (float(c.target[0]), float(c.target[1])), "goal_x": float(c.goal_x),
                "field_half_width": float(c.field_half_width),
                "thresholds": (float(c.rho_th), float(c.gamma_th), float(c.phi_th)),
                "ball_radius": float(getattr(c, "ball_radius", 32.5))}


@register("simulator", "kinematic", KinematicConfig)
class KinematicSimulator(WorldSimulator):
    """Gymnasium-style ``reset(seed=...)`` / ``step(speeds)`` over :mod:`.model`."""

    def __init__(self, cfg: KinematicConfig):
        super().__init__(cfg, params(cfg))

    def kernel_spec(self) -> model.World:
        """The compiled kernels' world: this simulator's parameters and state buffers (not for a
        subclass with its own ``reset`` or ``step``: ``dribble.interfaces.has_kernel``)."""
        return model.World(self.p, self.world, self.geo)

    def reset(self, *, seed=None):
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self.steps = 0
        model.reset_world(self.world, self.p, self.np_random, self.geo, self.obs)
        return self.obs.copy(), {"truth": self.geo[:3].copy()}

    def step(self, speeds):
        vreq = np.asarray(speeds, dtype=float)
        self.steps += 1
        r = np.zeros(3)
        code, fault = model.decision(self.world, vreq, self.p, self.np_random, self.geo, self.obs, r, self.steps)
        info = {
            "fault": bool(fault),
            "termination": TERMINATIONS[code],
            "truth": self.geo[:3].copy(),
        }
        terminated, truncated = model.outcome(code)
        return self.obs.copy(), r, terminated, truncated, info


def params(cfg: KinematicConfig) -> model.Params:
    """The :mod:`.model` parameters of a config."""
    values = {
        "dt": cfg.dt, "ball_friction": cfg.ball_friction,
        "actuation_gain": cfg.actuation_gain, "push_radius": cfg.push_radius,
        "kick_gain": cfg.kick_gain, "kick_noise": cfg.kick_noise, "kick_dir_sd": cfg.kick_dir_sd,
        "kick_sd_base": cfg.kick_sd_base, "kick_sd_noise": cfg.kick_sd_noise, "kick_clip": cfg.kick_clip,
        "perception_noise": cfg.perception_noise, "ball_start": cfg.ball_start,
        "target_x": cfg.target[0], "target_y": cfg.target[1], "goal_x": cfg.goal_x,
        "field_half_width": cfg.field_half_width, "lost_gamma": cfg.lost_gamma, "lost_phi": cfg.lost_phi,
        "time_limit": cfg.time_limit, "noise": cfg.noise, "rho_th": cfg.rho_th, "gamma_th": cfg.gamma_th,
        "phi_th": cfg.phi_th, "vx_reward_ref": cfg.vx_reward_ref, "align_th": cfg.align_th,
        "rx_penalty": model.RX_LSQ if cfg.rx_penalty == "lsq" else model.RX_SUM,
        "ball_line_goal": float(cfg.ball_line_goal),
    }
    values["dmax"] = tuple(float(v) for v in cfg.dmax)
    values["spread"] = tuple(float(v) for v in cfg.actuation_spread)
    values["vmin"] = tuple(float(v) for v in cfg.vmin)
    values["vmax"] = tuple(float(v) for v in cfg.vmax)
    return model.Params(**{k: v if isinstance(v, tuple) else float(v) for k, v in values.items()})
