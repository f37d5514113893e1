"""``learner=centralized``: one SARSA(lambda) agent over the joint action.

:mod:`.spec` (the kernel's named record), :mod:`.kernel` (the agent's side of the episode
protocol, compiled) and :mod:`.learner` (the plugin, its reference path and its trainer).
"""
from .learner import CentralizedConfig, CentralizedLearner, CompiledCentralized, trace_capacity  # noqa: F401
