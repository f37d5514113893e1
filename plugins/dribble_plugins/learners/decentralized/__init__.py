"""``learner=decentralized``, ``rl_flc`` and ``source_only``: three agents sharing one state.

:mod:`.spec` (the kernel's named record), :mod:`.kernel` (the agents' side of the episode
protocol, compiled) and :mod:`.learner` (the plugins, their reference path and their trainers);
dependencies run one way: learner -> kernel -> spec, model.
"""
from ..config import ActionGrids, StateGrids  # noqa: F401
from .learner import (CompiledTrainer, DecentralizedConfig, DecentralizedLearner, RLFLCConfig,  # noqa: F401
                      RLFLCLearner, SourceOnlyConfig, SourceOnlyLearner, StepTrainer)
from .spec import ALIGN, RL, SOURCE  # noqa: F401
