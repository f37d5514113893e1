"""No config calls code unless the user says so: the parts of Hydra's own config that name a callable.

dribble builds only registered plugins, and refuses ``_target_`` in their configs (``dribble.config``).
Hydra's part of a config names callables too, and Hydra calls them: ``hydra.callbacks`` (each
``_target_`` is instantiated when the run starts), ``hydra.launcher`` and ``hydra.sweeper`` (their
``_target_``), and the logging configs (``logging.config.dictConfig`` calls a handler's or formatter's
``class`` and any ``()`` factory). A YAML under ``--config-dir`` could make them ``os.makedirs`` or
worse. So every config Hydra composes is checked before Hydra uses it (:func:`install`): callbacks of
dribble or of Hydra, a launcher or sweeper that is a Hydra plugin class, logging classes that are
logging's handlers and formatters and no ``()`` factory. ``dribble --trust-config-code`` lifts the
check, for configs the user trusts as code.
"""
from __future__ import annotations

import logging
from typing import Any

from omegaconf import DictConfig, OmegaConf

from .config import ConfigError

TRUST_FLAG = "--trust-config-code"
CALLBACK_PACKAGES = ("dribble.", "hydra.")  # callbacks a config may name: dribble's and Hydra's own
# what a launcher's or sweeper's own config may instantiate inside it (Optuna's sampler and pruner)
PLUGIN_PACKAGES = ("hydra.", "hydra_plugins.", "optuna.")
TRUST_HINT = f"(or run with {TRUST_FLAG} to let a config run other code)"


def _resolves_to(target: Any, base: type) -> bool:
    """Whether ``target`` names a subclass of ``base``; importing its module, never calling it."""
    from hydra.utils import get_class

    if not isinstance(target, str):
        return False
    try:
        return issubclass(get_class(target), base)
    except Exception:  # not importable, or not a class
        return False


def _plugin(cfg: DictConfig, key: str, base: type) -> None:
    """The launcher's (sweeper's) class a Hydra plugin, and what its config instantiates inside it of the
    plugins' own packages (:data:`PLUGIN_PACKAGES`)."""
    node = OmegaConf.select(cfg, key, default=None)
    if not isinstance(node, DictConfig):
        return
    target = node.get("_target_")
    if target is not None and not _resolves_to(target, base):
        raise ConfigError(f"{key}._target_", target, f"a Hydra {base.__name__.lower()} plugin class {TRUST_HINT}")
    _nested_targets(OmegaConf.to_container(node, resolve=False), key)


def _nested_targets(node: Any, key: str) -> None:
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        here = f"{key}.{k}" if isinstance(node, dict) else f"{key}[{k}]"
        if k == "_target_" and here.count(".") > 2 and not (isinstance(v, str) and v.startswith(PLUGIN_PACKAGES)):
            raise ConfigError(here, v, f"a class of Hydra's plugins or Optuna ({', '.join(p + '*' for p in PLUGIN_PACKAGES)}) "
                              + TRUST_HINT)
        _nested_targets(v, here)


def _logging(node: Any, key: str) -> None:
    """A dictConfig tree: no ``()`` factory; handlers' and formatters' ``class`` logging's own kinds."""
    if not isinstance(node, dict):
        return
    for k, v in node.items():
        here = f"{key}.{k}"
        if k == "()":
            raise ConfigError(here, v, f"no () factory in a logging config {TRUST_HINT}")
        if k == "class" and key.rsplit(".", 2)[-2:-1] in (["handlers"], ["formatters"]):
            base = logging.Handler if key.rsplit(".", 2)[-2] == "handlers" else logging.Formatter
            if not _resolves_to(v, base):
                raise ConfigError(here, v, f"a logging.{base.__name__} class {TRUST_HINT}")
        _logging(v, here)


def check(cfg: DictConfig) -> None:
    """Refuse a composed config whose Hydra part names a callable other than dribble's, Hydra's and
    logging's own (:data:`TRUST_FLAG` lifts it)."""
    from hydra.plugins.launcher import Launcher
    from hydra.plugins.sweeper import Sweeper

    hydra_cfg = cfg.get("hydra") if isinstance(cfg, DictConfig) else None
    if hydra_cfg is None:
        return
    for name, node in (OmegaConf.select(cfg, "hydra.callbacks", default=None) or {}).items():
        target = node.get("_target_") if isinstance(node, DictConfig) else None
        if not (isinstance(target, str) and target.startswith(CALLBACK_PACKAGES)):
            raise ConfigError(f"hydra.callbacks.{name}._target_", target,
                              f"a callback of dribble or Hydra (dribble.*, hydra.*) {TRUST_HINT}")
    _plugin(cfg, "hydra.launcher", Launcher)
    _plugin(cfg, "hydra.sweeper", Sweeper)
    for key in ("hydra.hydra_logging", "hydra.job_logging"):
        node = OmegaConf.select(cfg, key, default=None)
        if node is not None:
            _logging(OmegaConf.to_container(node, resolve=False), key)


def check_folder_names(cfg: DictConfig) -> None:
    """Refuse an ``experiment_name`` that is not one folder's name before Hydra makes the sweep's folder
    from it (``outputs/multirun/${experiment_name}/...``: ``../../x`` would write outside outputs/)."""
    from .schema import plain_name

    name = cfg.get("experiment_name") if isinstance(cfg, DictConfig) else None
    if name is not None and plain_name(name) is not None:
        raise ConfigError("experiment_name", name, plain_name(name))


def install(trusted: bool) -> None:
    """Check every config Hydra composes (the primary one and each job's), right after composing it and
    before Hydra configures logging, makes a folder, instantiates callbacks or builds a launcher or sweeper."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    original = getattr(ConfigLoaderImpl.load_configuration, "__wrapped__", ConfigLoaderImpl.load_configuration)

    def load_configuration(self, *args, **kwargs):
        cfg = original(self, *args, **kwargs)
        check_folder_names(cfg)
        if not trusted:
            check(cfg)
        return cfg

    load_configuration.__wrapped__ = original
    ConfigLoaderImpl.load_configuration = load_configuration
