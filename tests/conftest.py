"""Shared fixtures: composing the app's config, building simulators, scripted random streams."""
from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

import dribble.schema
from dribble import registry
from dribble.schema import store_schema
from dribble_plugins.simulators.kinematic import KinematicConfig, KinematicSimulator


@pytest.fixture(scope="session")
def compose_config():
    """``compose_config("q_init=optimistic", ...)``: the app's config as ``dribble ...`` would compose it."""
    registry.load_plugins()  # every plugin's config schema into Hydra's ConfigStore
    store_schema()

    def _compose(*overrides: str, hydra: bool = False):
        with initialize_config_dir(str(dribble.schema.CONF_DIR), version_base="1.3"):
            return compose("config", overrides=list(overrides), return_hydra_config=hydra)

    return _compose


@pytest.fixture
def make_simulator():
    """``make_simulator(noise=0, **config)``: a kinematic simulator with a seeded stream."""

    def _make(noise: float = 0.0, seed: int = 0, **config) -> KinematicSimulator:
        sim = KinematicSimulator(KinematicConfig(noise=noise, **config))
        sim.np_random = np.random.default_rng(seed)
        return sim

    return _make


class ScriptedRng:
    """Stands in for ``np.random.Generator`` on the reference path: returns the draws it is given.

    The model functions are plain Python there, so a scripted stream makes a noisy step exact.
    """

    def __init__(self, normals=(), uniforms=()):
        self.normals, self.uniforms = list(normals), list(uniforms)

    def standard_normal(self) -> float:
        return self.normals.pop(0)

    def random(self) -> float:
        return self.uniforms.pop(0)


@pytest.fixture
def scripted_rng():
    return ScriptedRng
