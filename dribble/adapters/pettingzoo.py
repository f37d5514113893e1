"""``DribbleParallelEnv``: the paper's decentralized formulation as a PettingZoo parallel environment.

    from dribble.adapters import dribble_v0  # PettingZoo's way: dribble_v0.parallel_env(), dribble_v0.env()
    env = dribble_v0.parallel_env(simulator="kinematic", simulator_config={"noise": 0.05})
    observations, infos = env.reset(seed=0)
    while env.agents:
        actions = {a: env.action_space(a).sample() for a in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)

- Agents ``x``, ``y``, ``theta`` (one per speed component, MODEL.md, Learning), acting at once on
  one state: each observes the shared (rho, gamma, phi), float32 in the bounds of ``DribbleEnv``'s, and
  acts on its own speed (``action_mode``): ``discrete`` (default), an index of its speed grid
  (``Discrete(17)`` each in the original profile); ``speeds``, a one-element ``Box`` of its speed
  within the grid's range; ``normalized``, a one-element float32 ``Box`` in [-1, 1] mapped linearly
  to that range.
- Rewards: each agent its own, r_x, r_y, r_theta (MODEL.md, Rewards).
- All three terminate (goal, ball lost, left the field) or are truncated (time limit) together;
  after that ``agents`` is empty until the next ``reset``. ``infos`` carry ``fault`` and ``termination``.
- Seeding: ``reset(seed=...)`` seeds the simulator's stream; a reset without a seed continues it.
- ``render_mode="rgb_array"``: ``render()`` draws the state as ``DribbleEnv``'s does (``dribble-replay``'s
  animation), at ``metadata["render_fps"]`` frames per second.
"""
from __future__ import annotations

import functools
from typing import Any, Mapping

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ..interfaces import AGENTS
from . import (Renderer, action_grids, check_mode, from_normalized, make_simulator, observation, observation_space,
               render_fps)

ACTION_MODES = ("discrete", "speeds", "normalized")
RENDER_MODES = ("rgb_array",)


class DribbleParallelEnv(ParallelEnv):
    metadata = {"name": "dribble_v0", "render_modes": list(RENDER_MODES), "render_fps": 7.5,
                "is_parallelizable": True}

    def __init__(self, simulator: str = "kinematic", simulator_config: Mapping[str, Any] | None = None,
                 actions: Mapping[str, Any] | None = None, action_mode: str = "discrete",
                 render_mode: str | None = None, learner: str = "decentralized"):
        check_mode(action_mode, ACTION_MODES)
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode={render_mode!r}: expected None or one of {', '.join(RENDER_MODES)}")
        self.sim = make_simulator(simulator, simulator_config)
        self.metadata = {**self.metadata, "render_fps": render_fps(self.sim)}
        self.grids = dict(zip(AGENTS, action_grids(actions, learner)))
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self.render_mode = render_mode
        self.renderer = Renderer(self.sim, f"{simulator} simulator, NOISE {self.sim.noise:g}") if render_mode else None
        self._observation_space = observation_space()
        self.action_mode = action_mode
        if action_mode == "discrete":
            self._action_spaces = {a: spaces.Discrete(len(g)) for a, g in self.grids.items()}
        elif action_mode == "speeds":
            self._action_spaces = {a: spaces.Box(low=g[0], high=g[-1], shape=(1,), dtype=np.float64)
                                   for a, g in self.grids.items()}
        else:
            self._action_spaces = {a: spaces.Box(low=-1.0, high=1.0, shape=(1,), dtype=np.float32) for a in self.grids}

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str):
        return self._observation_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str):
        return self._action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.sim.np_random = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        obs, info = self.sim.reset()
        if self.renderer:
            self.renderer.reset(obs)
        return {a: observation(obs) for a in self.agents}, {a: dict(info) for a in self.agents}

    def speed(self, agent: str, action) -> float:
        """The requested speed of ``agent`` for an action of its ``action_space``."""
        g = self.grids[agent]
        if self.action_mode == "discrete":
            return float(g[int(action)])
        if self.action_mode == "speeds":
            return float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], g[0], g[-1]))
        return float(from_normalized(np.asarray(action).reshape(-1)[0], g[0], g[-1]))

    def step(self, actions: Mapping[str, Any]):
        speeds = np.array([self.speed(a, actions[a]) for a in self.possible_agents])
        obs, rewards, terminated, truncated, info = self.sim.step(speeds)
        if self.renderer:
            self.renderer.step(speeds, obs, info)
        agents = self.agents
        observations = {a: observation(obs) for a in agents}
        reward = {a: float(rewards[i]) for i, a in enumerate(self.possible_agents) if a in agents}
        terminations = {a: bool(terminated) for a in agents}
        truncations = {a: bool(truncated) for a in agents}
        infos = {a: dict(info) for a in agents}
        if terminated or truncated:
            self.agents = []
        return observations, reward, terminations, truncations, infos

    def render(self):
        """The state after the last step (``render_mode="rgb_array"``), else None."""
        return self.renderer.render() if self.renderer else None

    def close(self):
        pass
