"""The checks a job makes before any episode: its own values, and sizes that fit in memory.

Each refusal is one :class:`~dribble.config.ConfigError` line naming the key, the value and what
was expected; the plugins' own configs are checked where they are built (``runner.plugin_config``).
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from .config import ConfigError, summarize
from .identity import PLUGIN_KINDS
from .replicates import job_runs


def check_top_level(cfg: DictConfig) -> None:
    """The job's own values (everything but the plugins), checked before any plugin is built.

    Hydra's schema (``dribble.schema``) already fixed the types; this refuses keys added with ``+``
    that nothing reads (typos), missing plugin groups and values outside the domains the schema's
    fields declare, each as one :class:`ConfigError` line naming the key, the value and what was expected.
    """
    from . import registry
    from .config import check_declared, lookup, unknown_key
    from .replicates import check_shard
    from .schema import DribbleConfig, EvaluateConfig

    for key in cfg:
        expected = unknown_key(DribbleConfig, str(key))
        if expected is not None and key != "hydra":
            raise ConfigError(str(key), OmegaConf.select(cfg, str(key), throw_on_resolution_failure=False), expected)
    for kind in PLUGIN_KINDS:
        if not isinstance(cfg.get(kind), DictConfig):
            raise ConfigError(kind, cfg.get(kind), f"a {kind} (one of {', '.join(registry.names(kind))})")

    def value(key: str):
        try:
            v = OmegaConf.select(cfg, key)
            return OmegaConf.to_container(v, resolve=True) if OmegaConf.is_list(v) else v
        except Exception as e:  # an interpolation that does not resolve
            raise ConfigError(key, lookup(OmegaConf.to_container(cfg), key),
                              f"an interpolation that resolves ({summarize(e)})") from e

    check_declared(DribbleConfig, value)
    check_shard(value("runs"), value("shard"), value("shards"))
    # the one check across fields, enabled or not: the window lies within the test episodes
    expected = EvaluateConfig.check_window(value("evaluate.window"), value("evaluate.episodes"))
    if expected is not None:
        raise ConfigError("evaluate.window", value("evaluate.window"), expected)


def physical_memory() -> int:
    """Bytes of memory this process may use: the machine's RAM, or its cgroup's limit if lower."""
    have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit.isdigit():
            have = min(have, int(limit))
    except OSError:
        pass
    return have


def _size(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1000.0
    return ""


def _largest_size(node: Any, prefix: str) -> tuple[str, Any]:
    """The integer leaf with the largest value in a plugin's config: the size to blame for its tables."""
    best: tuple[str, Any] = (prefix, None)
    if dataclasses.is_dataclass(node):
        node = {f.name: getattr(node, f.name) for f in dataclasses.fields(node)}
    if isinstance(node, dict):
        for k, v in node.items():
            key, value = _largest_size(v, f"{prefix}.{k}")
            if value is not None and (best[1] is None or value > best[1]):
                best = (key, value)
    elif isinstance(node, int) and not isinstance(node, bool):
        best = (prefix, node)
    return best


# Bytes per episode row while a job builds its table (about 21 columns, the run's statistics and
# the concatenation's copy); an estimate, used only to refuse sizes that cannot fit.
ROW_BYTES = 400


def check_memory(cfg: DictConfig, p) -> None:
    """Refuse sizes whose tables or episode rows cannot fit in this machine's memory, before any episode."""
    episodes = int(getattr(p.learner.cfg, "episodes", 0)) if p.learner.trains() else 0
    tables = sum(np.asarray(v).nbytes for v in p.learner.policy().values())
    runs = len(job_runs(cfg))  # this job's shard of the configuration's runs
    test = int(cfg.evaluate.episodes) if cfg.evaluate.enabled else 0
    if test and cfg.evaluate.runs == "all" and episodes:
        test *= runs  # every trained run is tested
    rows = runs * episodes + test
    have = physical_memory()
    need = tables * (runs + 3) + rows * ROW_BYTES  # an upper bound: the job keeps the best run's tables
    if need <= have:
        return
    one_run = tables * 4 + (rows // runs) * ROW_BYTES  # what a job of a single run needs
    if one_run <= have:  # one run fits: there are too many of them
        key, value = "runs", int(cfg.runs)  # (shards=N spreads a configuration's runs over N jobs)
        what = f"{runs} runs of {rows // runs} episode rows and tables of {_size(tables)} each"
    elif rows * ROW_BYTES >= tables * (runs + 3):
        key, value = (("learner.episodes", episodes) if runs * episodes >= test
                      else ("evaluate.episodes", int(cfg.evaluate.episodes)))
        what = f"{rows} episode rows ({runs} runs)"
    else:
        key, value = _largest_size(p.learner.cfg, "learner")
        what = f"tables of {_size(tables)} per run ({runs} runs)"
    raise ConfigError(key, value, f"a size that fits in memory: {what} need about {_size(need)}, this machine "
                                  f"has {_size(have)}")


def build_checked(cfg: DictConfig):
    """The job's plugins (every plugin config checked before any work), and sizes checked against memory."""
    from .runner import build

    try:
        plugins = build(cfg)
    except MemoryError as e:
        key, value = _largest_size(OmegaConf.to_container(cfg.learner, resolve=True), "learner")
        raise ConfigError(key, value, f"a size whose tables fit in the {_size(physical_memory())} of memory this "
                                      f"machine has ({summarize(e)})") from None
    check_memory(cfg, plugins)  # before the compiled trainer copies the tables
    return plugins
