"""Adapters to the RL ecosystem (the optional extra ``dribble-rl[adapters]``: gymnasium, pettingzoo).

- :mod:`dribble.adapters.gym`: ``DribbleEnv``, a Gymnasium environment with one joint action, reward
  r_x + r_y + r_theta, registered as ``dribble/Dribble-v0`` (``gymnasium.make`` gives it its simulator's
  time limit as ``spec.max_episode_steps``). ``action_mode``: ``multidiscrete`` (three grid indices,
  default), ``discrete`` (one joint index, ``Discrete(17^3)``, for DQN-style agents), ``speeds`` (a
  ``Box`` of speeds) or ``normalized`` (a ``Box`` in [-1, 1] mapped to each speed range).
- :mod:`dribble.adapters.pettingzoo`: ``DribbleParallelEnv``, a PettingZoo parallel environment with
  the paper's three agents ``x``, ``y``, ``theta``, each with its own action grid and reward;
  ``action_mode`` ``discrete`` (default), ``speeds`` or ``normalized``, per agent.
  :mod:`dribble.adapters.dribble_v0` makes it as PettingZoo's environments are made
  (``dribble_v0.parallel_env()``, ``dribble_v0.env()``).

Both wrap any registered simulator (``kinematic``, ``physics``, or a plugin's), built and checked
from its config exactly as a job builds it; observations are the simulator's (rho, gamma, phi) as
float32, in the bounds the learners observe (:func:`observation_space`). ``render_mode="rgb_array"``
draws each state as ``dribble-replay``'s animation does (:class:`Renderer`). This module needs neither
package; each adapter imports its own.
"""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..interfaces import Simulator

# |gamma|, |phi| <= 180 deg, times the perception error (1 + u), |u| <= 0.0025 NOISE (MODEL.md step 6):
# 1% covers NOISE up to 4.
ANGLE_BOUND = 180.0 * 1.01


def make_simulator(name: str = "kinematic", config: Mapping[str, Any] | None = None) -> Simulator:
    """A registered simulator from its name and field overrides, checked as a job's config is."""
    from ..runner import plugin_config

    entry, cfg = plugin_config("simulator", {**dict(config or {}), "name": name})
    return entry.cls(cfg)


def action_grids(actions: Mapping[str, Any] | None = None, learner: str = "decentralized") -> list[np.ndarray]:
    """The three speed grids (vx, vy, vtheta) a registered learner's agents choose among, as its config
    makes them (``Learner.action_grids``; 17 points each for the built-in learners by default).

    ``actions`` overrides fields of the learner's ``actions`` config, as on the command line:
    ``{"vx": {"n": 21, "max": 150.0}}``.
    """
    from ..config import ConfigError
    from ..runner import plugin_config

    entry, cfg = plugin_config("learner", {"name": learner, **({"actions": dict(actions)} if actions else {})})
    grids = entry.cls.action_grids(cfg)
    if grids is None:
        raise ConfigError("learner", learner, "a learner whose actions are speed grids (Learner.action_grids)")
    return grids


# rho: the learners' state grid ends at 600 mm in both profiles (MODEL.md, state features: rho 0:50:600;
# StateGrids.rho): past it their features see the grid's last cell, so the observation is clipped there,
# as they observe it. Unclipped, rho reaches several metres (a kicked ball rolls up to about 3.5 m).
RHO_BOUND = 600.0
OBS_LOW = np.array([0.0, -ANGLE_BOUND, -ANGLE_BOUND])
OBS_HIGH = np.array([RHO_BOUND, ANGLE_BOUND, ANGLE_BOUND])


def observation_space():
    """(rho, gamma, phi) as float32: rho in [0, RHO_BOUND] (mm), angles within ANGLE_BOUND (deg)."""
    from gymnasium import spaces

    return spaces.Box(low=OBS_LOW.astype(np.float32), high=OBS_HIGH.astype(np.float32), dtype=np.float32)


def observation(obs) -> np.ndarray:
    """The simulator's observation in :func:`observation_space`: float32, rho clipped to RHO_BOUND (and
    the angles to ANGLE_BOUND, which they pass only at NOISE above 4)."""
    return np.clip(np.asarray(obs, dtype=np.float64), OBS_LOW, OBS_HIGH).astype(np.float32)


def from_normalized(action, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Speeds for an action in [-1, 1] (clipped there): -1 is ``low``, 1 is ``high``, linearly between."""
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    return low + (a + 1.0) * 0.5 * (high - low)


def check_mode(mode: str, modes: tuple[str, ...]) -> None:
    if mode not in modes:
        raise ValueError(f"action_mode={mode!r}: expected one of {', '.join(modes)}")


def render_fps(sim: Simulator) -> float:
    """Frames (steps) per second of reported time, t_DP = steps * dt / report_speedup (7.5 for both
    profiles): a video of an episode lasts its t_DP."""
    return float(sim.report_speedup) / float(sim.dt)


class Renderer:
    """``render_mode="rgb_array"``: each state of an episode drawn as ``dribble-replay``'s animation
    draws it (:class:`dribble.replay.EpisodeFigure`: the field, the paths so far, the robot, the ball and
    the target, with a close-up that follows the robot), as an H x W x 3 uint8 array (880 x 344).

    The simulator must keep its world state and say where the robot and the ball sit in it, as a
    replay needs (``dribble.replay.drawn_state``). One figure draws every frame of the environment.
    """

    dpi = 80  # the GIF's: 880 x 344 pixels

    def __init__(self, sim: Simulator, label: str):
        from ..replay import Recorder

        self.sim, self.label = sim, label
        self.recorder = Recorder(sim)  # refuses a simulator it cannot draw
        self.figure = None

    def reset(self, obs) -> None:
        self.recorder(self.sim, None, obs, None, None)

    def step(self, speeds, obs, info) -> None:
        self.recorder(self.sim, speeds, obs, None, info)

    def render(self) -> np.ndarray:
        from ..replay import EpisodeFigure

        if not self.recorder.robot:
            raise RuntimeError("render() before reset(): there is no state to draw yet")
        traj = self.recorder.trajectory()
        if self.figure is None:
            radius = float(self.sim.field_geometry().get("ball_radius", 32.5))
            self.figure = EpisodeFigure(traj, self.label, radius, dpi=self.dpi, follow=True)
        return self.figure.frame(traj)
