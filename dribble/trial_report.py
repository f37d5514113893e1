"""A job's side of ``hydra/sweeper=optuna_study`` (:mod:`dribble.optuna_sweeper`): after each trained
run, the objective over the runs so far reported to the trial (step = runs done), and, while runs are
left to train, whether the study's pruner stops the job there.

A job is a trial when Hydra runs it under that sweeper: its trial is the one whose number is the job's
(the sweeper launches each trial as the job of that number), in the study the sweeper's config names.
Nothing here runs for any other job. Reporting is advisory: a storage that fails is logged and the job
goes on, unpruned.
"""
from __future__ import annotations

import logging
import math
from typing import Any

from omegaconf import DictConfig

from .study_storage import PRUNED_AFTER, SWEEPER, open_storage, pruner, storage_url, study_name

log = logging.getLogger("dribble")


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

        if not HydraConfig.initialized() or (cfg.get("objective") or {}).get("name") is None:
            return cls()
        hc = HydraConfig.get()
        sweeper = hc.sweeper
        if sweeper.get("_target_") != SWEEPER or hc.job.get("num") is None:
            return cls()
        import optuna

        storage = open_storage(storage_url(sweeper.get("storage"), hc.sweep.dir, hc.runtime.cwd))
        name = study_name(sweeper.get("study_name"), cfg.get("experiment_name"))
        study = optuna.load_study(study_name=name, storage=storage, pruner=pruner(sweeper.get("pruner")))
        trial_id = storage.get_trial_id_from_study_id_trial_number(storage.get_study_id_from_name(name), int(hc.job.num))
        return cls(optuna.trial.Trial(study, trial_id))

    def after_run(self, value: float | None, runs_done: int, runs_left: int) -> bool:
        """Report ``value`` (the objective over the runs so far) at step ``runs_done``; True: stop here
        (asked only while ``runs_left``: a pruner's word after the last run would save nothing)."""
        if self.trial is None or value is None or not math.isfinite(value):
            return False
        try:
            self.trial.report(float(value), runs_done)
            if runs_left and self.trial.should_prune():
                self.trial.set_user_attr(PRUNED_AFTER, runs_done)
                return True
        except Exception as e:  # the study's storage failed: the job itself is fine, and goes on
            log.warning("trial %s: reporting after run %d failed (%s: %s); the job goes on unpruned",
                        self.trial.number, runs_done, type(e).__name__, e)
        return False
