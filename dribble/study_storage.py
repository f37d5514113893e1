"""Where a study of ``hydra/sweeper=optuna_study`` lives, as the sweeper and its jobs both find it: the
sweeper's class name, the storage URL (made absolute against the command's folder, so a job that runs
in another folder, ``hydra.job.chdir=true``, opens the same database), and the trial attributes a job
leaves for the sweeper."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any

# the class Hydra instantiates (a sweeper must be in the hydra_plugins namespace): optuna_sweeper.StudySweeper
SWEEPER = "hydra_plugins.dribble_optuna_sweeper.optuna_study_sweeper.OptunaStudySweeper"
PRUNED_AFTER = "pruned_after_runs"  # a trial's user attribute: its job stopped after this many runs
INTERRUPTED = "interrupted"  # a trial's user attribute: a killed sweep left it running; failed, asked again
SQLITE_TIMEOUT = 60.0  # seconds a writer waits for another (two workers reporting at once) before failing


def storage_url(storage: str | None, sweep_dir: str | Path, cwd: str | Path) -> str:
    """The study's database URL: ``storage``, or a SQLite file in the sweep folder; a relative SQLite
    path (and a relative sweep folder) taken from ``cwd``, the folder the command was run in."""
    if storage:
        if storage.startswith("sqlite:///") and not Path(storage[len("sqlite:///"):]).is_absolute():
            return f"sqlite:///{(Path(cwd) / storage[len('sqlite:///'):]).resolve()}"
        return storage
    return f"sqlite:///{(Path(cwd) / sweep_dir).resolve() / 'optuna.db'}"


def open_storage(url: str):
    """Optuna's storage of ``url``; a SQLite one waits for a busy database instead of failing at once."""
    import optuna

    if url.startswith("sqlite:"):
        return optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": {"timeout": SQLITE_TIMEOUT}})
    return optuna.storages.get_storage(url)


def masked(url: str) -> str:
    """``url`` without its password (scheme://user:***@host/...), to be written into a results file."""
    return re.sub(r"^([^:/]+://[^:/@]+):[^@]*@", r"\1:***@", url)


def study_name(configured: str | None, experiment_name: str | None) -> str:
    return configured or str(experiment_name or "dribble")


def built(node: Any) -> Any:
    """A sampler or pruner from its config; Hydra builds the sweeper's nested ``_target_`` nodes itself, so
    the sweeper may be handed the object already (returned as it is)."""
    from omegaconf import OmegaConf

    if node is None or not (OmegaConf.is_config(node) or isinstance(node, dict)):
        return node
    from hydra.utils import instantiate

    return instantiate(node)


def pruner(node: Any):
    """The study's pruner, as the sweeper and each job build it from ``hydra.sweeper.pruner`` (null: none)."""
    import optuna

    return built(node) or optuna.pruners.NopPruner()
