"""``q_init=uniform_random``: every Q value drawn from U(low, high); and ``transfer=mix`` (:mod:`.mix`), compiled.

The tables are drawn from their own generator, seeded by ``seed`` and the table's shape, so every
run of a job starts from the same random table (runs differ by their episodes, not their start).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dribble.config import ConfigError, PluginConfig, field, finite, nonneg_int
from dribble.interfaces import QInit
from dribble.registry import register

from . import mix  # noqa: F401  (registers transfer=mix, with its kernel)


@dataclass
class UniformRandomConfig(PluginConfig):
    name: str = "uniform_random"
    low: float = field(-1.0, check=finite, doc="smallest initial Q value")
    high: float = field(1.0, check=finite, doc="largest initial Q value")
    seed: int = field(0, check=nonneg_int, doc="seed of the table's generator")

    def check(self, prefix: str) -> None:
        if not self.high > self.low:
            raise ConfigError(f"{prefix}.high", self.high, f"a number > {prefix}.low={self.low}")


@register("q_init", "uniform_random", UniformRandomConfig)
class UniformRandom(QInit):
    """Q values uniform in [low, high)."""

    def initial(self, shape):
        rng = np.random.default_rng([self.cfg.seed, *shape])
        return rng.uniform(self.cfg.low, self.cfg.high, size=shape)


# A method config of this package, selectable as method=dl_uniform_random with no YAML file in dribble:
# a ConfigStore entry in the method group, written when dribble imports the package (before it
# composes any config). The package's YAML folder conf/ is another way: hydra.searchpath=[pkg://dribble_uniform_random.conf].
def _store_method() -> None:
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(
        group="method", name="dl_uniform_random", package="_global_", provider="dribble_uniform_random",
        node={"defaults": [{"override /q_init": "uniform_random"}],
              "q_init": {"low": -0.5, "high": 0.5}, "label": "DL uniform random"})


_store_method()
