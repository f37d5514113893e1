"""``DribbleEnv``: a dribbling simulator as one Gymnasium environment (one agent, joint action).

    import gymnasium as gym
    import dribble.adapters.gym  # registers "dribble/Dribble-v0"
    env = gym.make("dribble/Dribble-v0", simulator="kinematic", simulator_config={"noise": 0.1})
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

- Observation: a float32 ``Box``, rho mm in [0, 600] and gamma, phi deg in [-181.8, 181.8], as the
  learners observe it: rho clipped to the end of their state grid (MODEL.md, rho 0:50:600), past which
  their features tell no difference; the angles within +-180 deg times the perception error.
- Action (``action_mode``), all on the speed grids of a learner's ``actions`` config (``learner``,
  ``decentralized`` by default: 17 x 17 x 17 in the original profile) or their ranges:

  ``multidiscrete`` (default): ``MultiDiscrete([n_vx, n_vy, n_vtheta])``, one index per grid, the
  action set of the decentralized agents and of the centralized learner, so results compare with
  the paper's.
  ``discrete``: ``Discrete(n_vx * n_vy * n_vtheta)`` (4913), one joint index ``(i_vx * n_vy + i_vy) *
  n_vtheta + i_vtheta``, the centralized learner's numbering: for DQN-style agents, which need one
  discrete action.
  ``speeds``: a ``Box`` of the requested speeds (vx, vy mm/s, vtheta deg/s) within the grids' ranges.
  ``normalized``: a float32 ``Box`` in [-1, 1]^3, mapped linearly to each speed range (-1 the grid's
  first speed, 1 its last): for continuous-action methods, which expect a normalized space.
- Reward: r_x + r_y + r_theta (the centralized learner's reward); ``info["rewards"]`` has the three.
- ``terminated``: goal, ball lost or left the field; ``truncated``: the simulator's time limit.
  ``info`` also has ``fault`` (ground truth, for %t_FS), ``termination`` and ``speeds``.
- ``gymnasium.make`` wraps the environment in ``TimeLimit`` at its simulator's own limit
  (``Simulator.max_steps``: 5001 steps of 0.2 s, the first past 1000 s), so ``env.spec.max_episode_steps``
  is that limit for any ``simulator_config``; the simulator truncates at the same step.
- ``render_mode="rgb_array"``: ``render()`` draws the state after the last step as ``dribble-replay``'s
  animation does (field, paths, robot, ball, target and a close-up; an 880 x 344 x 3 uint8 array), at
  ``metadata["render_fps"]`` = report_speedup / dt (7.5) frames per second, so that
  ``gymnasium.wrappers.RecordVideo`` records a video as long as the episode's t_DP.
- Seeding: ``reset(seed=...)`` seeds the environment's ``np_random``, which the simulator draws
  from; a reset without a seed continues the stream.
"""
from __future__ import annotations

from typing import Any, Mapping

import gymnasium
import numpy as np
from gymnasium import spaces

from . import (Renderer, action_grids, check_mode, from_normalized, make_simulator, observation, observation_space,
               render_fps)

ENV_ID = "dribble/Dribble-v0"
ACTION_MODES = ("multidiscrete", "discrete", "speeds", "normalized")
RENDER_MODES = ("rgb_array",)


class DribbleEnv(gymnasium.Env):
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 7.5}  # each env sets its simulator's render_fps

    def __init__(self, simulator: str = "kinematic", simulator_config: Mapping[str, Any] | None = None,
                 actions: Mapping[str, Any] | None = None, action_mode: str = "multidiscrete",
                 render_mode: str | None = None, learner: str = "decentralized"):
        check_mode(action_mode, ACTION_MODES)
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode={render_mode!r}: expected None or one of {', '.join(RENDER_MODES)}")
        self.sim = make_simulator(simulator, simulator_config)
        self.max_episode_steps = self.sim.max_steps()
        self.metadata = {**self.metadata, "render_fps": render_fps(self.sim)}
        self.grids = action_grids(actions, learner)
        self.sizes = [len(g) for g in self.grids]
        self.low = np.array([g[0] for g in self.grids])
        self.high = np.array([g[-1] for g in self.grids])
        self.action_mode = action_mode
        self.observation_space = observation_space()
        if action_mode == "multidiscrete":
            self.action_space = spaces.MultiDiscrete(self.sizes)
        elif action_mode == "discrete":
            self.action_space = spaces.Discrete(int(np.prod(self.sizes)))
        elif action_mode == "speeds":
            self.action_space = spaces.Box(low=self.low, high=self.high, dtype=np.float64)
        else:
            self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(3,), dtype=np.float32)
        self.render_mode = render_mode
        self.renderer = Renderer(self.sim, f"{simulator} simulator, NOISE {self.sim.noise:g}") if render_mode else None

    def indices(self, joint: int) -> tuple[int, int, int]:
        """The three grid indices (i_vx, i_vy, i_vtheta) of a joint index of ``action_mode="discrete"``."""
        _, n_vy, n_th = self.sizes
        joint = int(joint)
        return joint // (n_vy * n_th), (joint // n_th) % n_vy, joint % n_th

    def speeds(self, action) -> np.ndarray:
        """Requested (vx, vy, vtheta) for an action of ``action_space``."""
        if self.action_mode == "multidiscrete":
            return np.array([g[int(a)] for g, a in zip(self.grids, action)])
        if self.action_mode == "discrete":
            return np.array([g[i] for g, i in zip(self.grids, self.indices(action))])
        if self.action_mode == "speeds":
            return np.clip(np.asarray(action, dtype=np.float64), self.low, self.high)
        return from_normalized(action, self.low, self.high)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.sim.np_random = self.np_random  # one stream: unseeded resets continue it
        obs, info = self.sim.reset()
        if self.renderer:
            self.renderer.reset(obs)
        return observation(obs), dict(info)

    def step(self, action):
        speeds = self.speeds(action)
        obs, rewards, terminated, truncated, info = self.sim.step(speeds)
        rewards = np.asarray(rewards, dtype=np.float64)
        info = {**info, "rewards": rewards, "speeds": speeds}
        if self.renderer:
            self.renderer.step(speeds, obs, info)
        return observation(obs), float(rewards[0] + rewards[1] + rewards[2]), bool(terminated), bool(truncated), info

    def render(self):
        """The state after the last step (``render_mode="rgb_array"``), else None."""
        return self.renderer.render() if self.renderer else None


def time_limited(**kwargs) -> gymnasium.Env:
    """``DribbleEnv(**kwargs)`` in ``TimeLimit`` at its simulator's own limit (none when the simulator
    has none): the registered id's entry point. The limit depends on the simulator and its config, so
    the registration itself names none (``gymnasium.spec(ENV_ID).max_episode_steps`` is None); a
    ``max_episode_steps`` given to ``gymnasium.make`` adds its own ``TimeLimit`` over this one."""
    env = DribbleEnv(**kwargs)
    if env.max_episode_steps is None:
        return env
    return gymnasium.wrappers.TimeLimit(env, env.max_episode_steps)


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="dribble.adapters.gym:time_limited")
