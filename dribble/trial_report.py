"""A job's side of ``hydra/sweeper=optuna_study`` (:mod:`dribble.optuna_sweeper`): after each trained
run, the objective over the runs so far reported to the trial (step = runs done), and whether the
study's pruner stops the job there.

A job is a trial when Hydra runs it under that sweeper: its trial is the one whose number is the job's
(the sweeper launches each trial as the job of that number), in the study the sweeper's config names.
Nothing here runs for any other job.
"""
from __future__ import annotations

import math
from typing import Any

from omegaconf import DictConfig

PRUNED_AFTER = "pruned_after_runs"  # the trial's user attribute: the job stopped after this many runs


class TrialReport:
    """The job's trial, or none (every method then does nothing)."""

    def __init__(self, trial: Any = None):
        self.trial = trial

    @property
    def active(self) -> bool:
        return self.trial is not None

    @classmethod
    def for_job(cls, cfg: DictConfig) -> "TrialReport":
        from hydra.core.hydra_config import HydraConfig

        from .optuna_sweeper import SWEEPER, storage_url

        if not HydraConfig.initialized() or (cfg.get("objective") or {}).get("name") is None:
            return cls()
        hc = HydraConfig.get()
        sweeper = hc.sweeper
        if sweeper.get("_target_") != SWEEPER or hc.job.get("num") is None:
            return cls()
        import optuna
        from hydra.utils import instantiate

        storage = optuna.storages.get_storage(storage_url(sweeper.get("storage"), hc.sweep.dir))
        name = sweeper.get("study_name") or str(cfg.get("experiment_name") or "dribble")
        pruner = instantiate(sweeper.pruner) if sweeper.get("pruner") else optuna.pruners.NopPruner()
        study = optuna.load_study(study_name=name, storage=storage, pruner=pruner)
        trial_id = storage.get_trial_id_from_study_id_trial_number(storage.get_study_id_from_name(name), int(hc.job.num))
        return cls(optuna.trial.Trial(study, trial_id))

    def after_run(self, value: float | None, runs_done: int) -> bool:
        """Report ``value`` (the objective over the runs so far) at step ``runs_done``; True: stop here."""
        if self.trial is None or value is None or not math.isfinite(value):
            return False
        self.trial.report(float(value), runs_done)
        if self.trial.should_prune():
            self.trial.set_user_attr(PRUNED_AFTER, runs_done)
            return True
        return False
