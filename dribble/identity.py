"""What a job is: its plugins' names and configs, the method they make and how it is named.

Keyed on the plugins, never on display text: a ``label=`` override renames a method, it does not
change what the report compares it as (``family``) or which of the paper's rows it is.
"""
from __future__ import annotations

import functools
from typing import Any

from omegaconf import DictConfig, OmegaConf

from .registry import KINDS as PLUGIN_KINDS


def plugin_container(cfg: DictConfig) -> dict:
    """The five plugins' configs, resolved: what a trained run's numbers depend on besides seed and run."""
    return {k: OmegaConf.to_container(cfg[k], resolve=True) for k in PLUGIN_KINDS}


def method_label(cfg: DictConfig, plugins=None) -> str:
    """The method's name as the paper writes it ("DL zeros", "NASh optimistic", "Best source"): the
    ``label`` override, else what the job's plugins say of themselves (``Learner.method_label``)."""
    if cfg.get("label"):
        return str(cfg.label)
    if plugins is None:
        from .runner import build

        plugins = build(cfg)
    return plugins.learner.method_label()


def method_identity(cfg: DictConfig, plugins) -> dict[str, Any]:
    """What a report keys a job on, never its display text: the plugins' names and the profile
    (``identity``), and what the plugins say of themselves (``label``, ``family``, ``plugins``)."""
    identity = {k: str(cfg[k].name) for k in ("learner", "transfer", "q_init", "source")}
    identity["profile"] = str(cfg.get("profile_name", ""))
    return {"identity": identity, **plugins.learner.describe_method(),
            "simulator": plugins.simulator.describe()}


@functools.lru_cache(maxsize=None)
def family_of(learner: str, transfer: str, q_init: str, source: str) -> str:
    """The family the plugins of these names say their method is in (``Learner.method_family``), built
    with their default configs: for a table that comes without its jobs' records (``job.json``)."""
    from . import registry
    from .runner import plugin_config

    built = {kind: registry.get(kind, name).cls(plugin_config(kind, {"name": name})[1])
             for kind, name in (("q_init", q_init), ("transfer", transfer), ("source", source))}
    entry, cfg = plugin_config("learner", {"name": learner})
    return entry.cls(cfg, **built).method_family()
