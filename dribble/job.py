"""One Hydra job: train ``runs`` runs of one configuration (or its ``shard`` of them:
:mod:`dribble.replicates`), test them (every run, or the best one), write the results.

A job folder holds ``episodes.parquet`` (one row per run, phase and episode: :mod:`dribble.columns`),
``policies/`` (one ``.npz`` per run), ``learning_curve.png`` and ``job.json``, written last, which
marks the job complete (or failed, with its error: :mod:`dribble.job_folder`). Trained runs are also
kept in the content-addressed store (:mod:`dribble.store`), so other jobs and later commands
(Table 2, replays) reuse them.
"""
from __future__ import annotations

import logging
import resource
import time
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from .evaluation import Evaluation
from .identity import method_identity, method_label
from .job_checks import build_checked, check_top_level
from .job_folder import clear_results
from .job_table import CURVE_COLUMNS, JobTable, draw_learning_curve, final_values, identity_columns, summarize
from .measures import best_run, best_run_score
from .objective import check_objective, objective
from .replicates import job_runs
from .results import file_digest, load_evaluate_policy, write_json
from .runner import choose_engine, engine_line
from .schedules import epsilon
from .store import fingerprint, job_key
from .training import Training
from .trial_report import TrialReport

log = logging.getLogger("dribble")


class Job:
    """A job's story: checks, its runs trained (or the store's) and tested, its table, figure and record."""

    def __init__(self, cfg: DictConfig, job_dir: Path, job_num: int | None = None):
        self.cfg, self.dir, self.job_num = cfg, Path(job_dir), job_num
        check_top_level(cfg)
        self.plugins = build_checked(cfg)
        self.fast = choose_engine(self.plugins, cfg.engine)
        log.info(engine_line(self.plugins, cfg.engine, self.fast))
        self.method = method_label(cfg, self.plugins)
        # evaluate.policy: tables to test instead of training (arrays, header)
        self.given = load_evaluate_policy(cfg, self.plugins.learner) if cfg.evaluate.get("policy") else None
        trained_on = self.given[1].get("trained_on", cfg.simulator.name) if self.given else cfg.simulator.name
        self.table = JobTable(identity_columns(cfg, self.method, trained_on), cfg.fitness.t_dp_max)
        self.evaluation = Evaluation(cfg, self.plugins, self.method) if cfg.evaluate.enabled else None
        self.training = Training(cfg, self.plugins, self.fast, self.method, self.dir)
        check_objective(cfg, self.plugins)
        # a trial of hydra/sweeper=optuna_study that trains: reported to after each run, maybe pruned
        learns = self.given is None and self.plugins.learner.trains()
        self.trial = TrialReport.for_job(cfg) if learns else TrialReport()
        self.pruned_after: int | None = None
        from .loggers import TimedLogger

        self.logger = TimedLogger(cfg, self.dir, self.dir.parent if job_num is not None else None, self.method,
                                  job_key(cfg) if (cfg.get("logger") or {}).get("dir") else "")

    def run(self) -> dict[str, Any]:
        t0 = time.perf_counter()
        clear_results(self.dir)  # nothing of an earlier, killed or different run may mix with this one
        scores, best, tested = self.train_and_test()
        episodes, key = self.table.rows(), job_key(self.cfg)
        self.table.parts.clear()
        self.table.save(self.dir / "episodes.parquet", episodes, self.cfg, key, self.job_num)
        record = {"status": "ok", "method": self.method, "method_identity": method_identity(self.cfg, self.plugins),
                  "key": key, "job": self.job_num, "fingerprint": fingerprint(self.cfg), "best_run": best,
                  "tested_runs": tested, "scores": scores,
                  **({"pruned_after_runs": self.pruned_after} if self.pruned_after is not None else {}),
                  **summarize(episodes, self.cfg, self.plugins, self.method, scores, best)}
        written = ["episodes.parquet", *(f"policies/run_{r}.{ext}" for r in scores for ext in ("npz", "yaml"))]
        curve = episodes[CURVE_COLUMNS] if self.cfg.figures and len(episodes) else None
        final = final_values(episodes, self.plugins.learner.cfg.episodes)
        del episodes  # the figure reads a few columns: the full rows are not held while it is drawn
        written += draw_learning_curve(curve, self.dir, self.cfg, self.method)
        record.update(files={f: file_digest(self.dir / f) for f in written}, seconds=time.perf_counter() - t0,
                      peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
        self.logger.finish({**record, "final": final}, [self.dir / f for f in written])
        record["logger_seconds"] = self.logger.seconds  # what tracking cost
        write_json(self.dir / "job.json", record)
        return record

    def train_and_test(self) -> tuple[dict[int, float], int, list[int]]:
        """Every run trained and tested as ``evaluate.runs`` says, into the table: every training part first,
        in run order, then the tests in run order. Returns the runs' scores, the best run and the tested runs."""
        test_all = self.evaluation is not None and self.cfg.evaluate.runs == "all"  # else the best run alone
        tests, scores, policy = [], {}, (self.given[0] if self.given is not None else None)
        for run in job_runs(self.cfg) if self.given is None and self.plugins.learner.trains() else ():
            scores[run] = self.train_part(run)
            if test_all or best_run(scores) == run:  # only the best run's tables so far are kept (or this run's)
                policy = {k: np.array(v) for k, v in self.plugins.learner.policy().items()}
            if test_all:  # tested now, while the learner holds this run's tables: one run's tables at a time
                tests.append(self.test_part(run, policy))
            if self.trial.active and self.report_trial(scores, tests, test_all):
                self.pruned_after = len(scores)
                break
        best = best_run(scores) if scores else 0  # a given policy, or a learner that does not train: run 0
        if self.evaluation is not None and not tests:
            tests.append(self.test_part(best, policy))
        self.table.parts += tests
        return scores, best, [run for _, run, *_ in tests]

    def report_trial(self, scores: dict[int, float], tests: list, test_all: bool) -> bool:
        """The objective over the runs so far, reported to the job's trial; True: the pruner stops the job.
        (An objective of the test protocol is known so far only when every run is tested.)"""
        if self.evaluation is not None and not test_all and self.cfg.objective.name == "table2_row":
            return False
        value = objective(self.cfg, self.plugins, self.table.rows(self.table.parts + tests), best_run(scores))
        return self.trial.after_run(value, len(scores), len(job_runs(self.cfg)) - len(scores))

    def train_part(self, run: int) -> float:
        """Run ``run`` trained into the table and logged; its score by the paper's best-run rule."""
        lc = self.plugins.learner.cfg
        self.table.add(self.training.run(run), run, "train", self.plugins.simulator)
        df = self.table.rows(self.table.parts[-1:])
        self.logger.log_run(df, {"eps": epsilon(lc.episodes, lc.eps_kappa, lc.eps_offset)})
        return best_run_score(df, lc.episodes)

    def test_part(self, run: int, policy: dict[str, np.ndarray] | None) -> tuple:
        """The test protocol on run ``run``'s tables (its own test streams), logged; its raw part."""
        part = (self.evaluation.run(run, policy), run, "test", self.evaluation.simulator)
        self.logger.log_run(self.table.rows([part]), self.evaluation.schedule())
        return part
