"""``hydra/sweeper=optuna_study``: a search through Optuna's own API (ask and tell), resumable, pruned.

Hydra's Optuna sweeper (hydra-optuna-sweeper 1.3) requires Optuna < 3; this sweeper runs on a
maintained Optuna (4 and 5). Each trial is one dribble job, numbered by the trial (its folder is the
trial's number); the sweeper asks ``n_jobs`` trials at a time, launches them through the configured
launcher (basic, joblib, submitit, ...) and tells the study each job's objective (``objective.name``).

- **Storage**: the study lives in ``storage`` (a database URL; default ``sqlite:///SWEEP_DIR/optuna.db``).
  The same command again, into the same sweep folder, continues the same study up to ``n_trials``
  finished trials (one sweeper at a time runs a study); a trial a killed sweep left running is told
  from its job's record if the job finished, else failed as interrupted (not counted), its folder moved
  aside to ``N.interrupted``, and its parameters asked again first.
- **Pruning**: a job of a learning configuration reports its objective over the runs trained so far
  after each run (:class:`dribble.trial_report.TrialReport`, step = runs done); when the ``pruner`` says
  so while runs are left, it trains no more and ends as a pruned trial (its table holds the runs it
  trained; its folder is not a complete job for ``resume``).
- **Search space**: ``params`` (or sweeps on the command line) in Hydra's override grammar:
  ``interval(a, b)`` (a float; ``int(interval(a, b))`` an integer; ``tag(log, interval(a, b))`` on a log
  scale), ``range(a, b[, step])`` and ``choice(x, y, ...)``.

At the end the sweep folder holds ``optimization_results.yaml`` (the best trial) and ``optuna.db``; the
collection writes ``study.csv`` and ``study.md``.
"""
from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, Override, RangeSweep
from hydra.core.plugins import Plugins
from hydra.core.utils import JobStatus
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf

from .config import ConfigError
from .study_storage import INTERRUPTED, PRUNED_AFTER, built, masked, open_storage, pruner, storage_url, study_name

log = logging.getLogger("dribble")

DIRECTIONS = ("minimize", "maximize")


def distribution(key: str, override: Override):
    """The Optuna distribution of one swept key (Hydra's interval, range or choice)."""
    import optuna.distributions as d

    sweep = override.value()
    tags = getattr(sweep, "tags", None) or set()
    if isinstance(sweep, IntervalSweep):
        lo, hi = sweep.start, sweep.end
        if isinstance(lo, int) and isinstance(hi, int):
            return d.IntDistribution(lo, hi, log="log" in tags)
        return d.FloatDistribution(float(lo), float(hi), log="log" in tags)
    if isinstance(sweep, RangeSweep):
        start, stop, step = sweep.start, sweep.stop, sweep.step
        if all(isinstance(v, int) for v in (start, stop, step)) and step > 0 and stop > start:
            return d.IntDistribution(start, start + (stop - 1 - start) // step * step, step=step)
        raise ConfigError(f"hydra.sweeper.params.{key}", override.input_line, "range(a, b[, step]) of integers, a < b")
    if isinstance(sweep, ChoiceSweep):
        choices = [v for v in sweep.list]
        if not choices:
            raise ConfigError(f"hydra.sweeper.params.{key}", override.input_line, "choice(...) of at least one value")
        return d.CategoricalDistribution(choices)
    raise ConfigError(f"hydra.sweeper.params.{key}", override.input_line,
                      "interval(a, b), int(interval(a, b)), tag(log, interval(a, b)), range(a, b[, step]) or choice(...)")


def search_space(params: dict[str, Any], arguments: list[str]) -> tuple[dict[str, Any], list[str]]:
    """The distributions of ``params`` and of the sweeps among the command line's ``arguments`` (which
    win), and the command line's other overrides, passed to every trial as they are."""
    parser = OverridesParser.create()
    space, fixed = {}, []
    for key, value in (params or {}).items():
        (override,) = parser.parse_overrides([f"{key}={value}"])
        if not override.is_sweep_override():
            raise ConfigError(f"hydra.sweeper.params.{key}", value, "a sweep: interval(...), range(...) or choice(...)")
        space[override.get_key_element()] = distribution(key, override)
    for override in parser.parse_overrides(arguments):
        if override.is_sweep_override():
            space[override.get_key_element()] = distribution(override.get_key_element(), override)
        else:
            fixed.append(override.input_line)
    return space, fixed


def override_value(value: Any) -> str:
    """A sampled value as an override's value (floats at full precision, so a trial's config is its params)."""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"
    return str(value)


class StudySweeper(Sweeper):
    """Trials asked of an Optuna study, launched as dribble jobs, told back (module docstring)."""

    def __init__(self, study_name: str | None = None, storage: str | None = None, direction: str = "minimize",
                 n_trials: int = 20, n_jobs: int = 1, sampler: Any = None, pruner: Any = None,
                 params: Any = None) -> None:
        if direction not in DIRECTIONS:
            raise ConfigError("hydra.sweeper.direction", direction, " or ".join(DIRECTIONS))
        for key, value in (("n_trials", n_trials), ("n_jobs", n_jobs)):
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ConfigError(f"hydra.sweeper.{key}", value, "a positive integer")
        self.study_name, self.storage, self.direction = study_name, storage, direction
        self.n_trials, self.n_jobs = n_trials, n_jobs
        self.sampler_cfg, self.pruner_cfg = sampler, pruner
        self.params = OmegaConf.to_container(params, resolve=True) if OmegaConf.is_config(params) else (params or {})
        self.config: DictConfig | None = None
        self.launcher = None
        self.db = None  # the study's storage (optuna.storages.BaseStorage), at self.url
        self.url = ""

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config = config
        self.launcher = Plugins.instance().instantiate_launcher(hydra_context=hydra_context,
                                                                task_function=task_function, config=config)

    def study(self):
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)  # the sweeper logs each trial's line itself
        sweep_dir = Path(self.config.hydra.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        self.url = storage_url(self.storage, sweep_dir, Path.cwd())
        self.db = open_storage(self.url)
        return optuna.create_study(
            study_name=study_name(self.study_name, self.config.get("experiment_name")),
            storage=self.db, direction=self.direction, load_if_exists=True,
            sampler=built(self.sampler_cfg), pruner=pruner(self.pruner_cfg))

    def sweep(self, arguments: list[str]) -> None:
        from optuna.trial import TrialState

        space, fixed = search_space(self.params, arguments)
        if not space:
            raise ConfigError("hydra.sweeper.params", self.params, "at least one swept key (interval, range or choice)")
        objective = OmegaConf.select(self.config, "objective.name", default=None)
        if objective is None:
            raise ConfigError("objective.name", objective, "what each trial scores (table2_row or fitness)")
        sweep_dir = Path(self.config.hydra.sweep.dir)
        study = self.study()
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")
        self.recover(study, sweep_dir)
        finished = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL)
        done = sum(1 for t in study.get_trials(deepcopy=False, states=finished) if not t.user_attrs.get(INTERRUPTED))
        if done:
            log.info(f"study {study.study_name}: {done} of {self.n_trials} trials finished before; going on")
        if study.get_trials(deepcopy=False):  # interrupted ones too: their values must not be drawn again
            self.reseed(study, len(study.get_trials(deepcopy=False)))
        while done < self.n_trials:
            trials = [study.ask(space) for _ in range(min(self.n_jobs, self.n_trials - done))]
            batch = [tuple(fixed + [f"{k}={override_value(v)}" for k, v in t.params.items()]) for t in trials]
            numbers = [t.number for t in trials]
            if numbers != list(range(numbers[0], numbers[0] + len(numbers))):  # another process asks too
                raise RuntimeError(f"study {study.study_name}: trials {numbers} are not consecutive; one sweeper "
                                   "at a time may run a study (its job folders are its trial numbers)")
            returns = self.launcher.launch(batch, initial_job_idx=numbers[0])
            for trial, ret in zip(trials, returns):
                self.tell(study, trial, ret)
            done += len(trials)
        self.write_results(study, sweep_dir)

    def recover(self, study, sweep_dir: Path) -> None:
        """The trials a killed sweep left running (one sweeper at a time runs a study): one whose job
        finished is told from its record; the others are failed, marked interrupted (they do not count
        among the trials finished), their folders moved aside (``N.interrupted``), and their parameters
        asked again first."""
        from optuna.trial import TrialState

        from .results import read_json

        for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            folder = sweep_dir / str(t.number)
            try:
                record = read_json(folder / "job.json")
            except (OSError, ValueError):
                record = None
            value = record.get("objective") if isinstance(record, dict) and record.get("status") == "ok" else None
            if isinstance(value, (int, float)) and math.isfinite(value):
                pruned = record.get(PRUNED_AFTER) is not None
                study.tell(t.number, None if pruned else float(value),
                           state=TrialState.PRUNED if pruned else TrialState.COMPLETE)
                log.info(f"trial {t.number}: its job had finished before the sweep was stopped; told from its record")
                continue
            self.db.set_trial_user_attr(self.trial_id(study, t.number), INTERRUPTED, True)
            study.tell(t.number, state=TrialState.FAIL, skip_if_finished=True)
            study.enqueue_trial(t.params, skip_if_exists=False)
            if folder.exists():
                aside, k = folder.with_name(f"{t.number}.interrupted"), 1
                while aside.exists():
                    aside, k = folder.with_name(f"{t.number}.interrupted.{k}"), k + 1
                folder.rename(aside)
            log.info(f"trial {t.number}: interrupted by a stopped sweep; its parameters are asked again")

    def trial_id(self, study, number: int) -> int:
        return self.db.get_trial_id_from_study_id_trial_number(self.db.get_study_id_from_name(study.study_name), number)

    def reseed(self, study, trials: int) -> None:
        """A resumed study's sampler seeded with its seed + the trials it holds: a sampler made again
        with the first seed would draw the first trials' values again (TPE's random start, for one)."""
        node = self.config.hydra.sweeper.get("sampler")
        if OmegaConf.is_config(node) and node.get("seed") is not None:
            from hydra.utils import instantiate

            study.sampler = instantiate(node, seed=int(node.seed) + trials)

    def stored(self, study, trial):
        """The trial as the storage holds it now (what its job wrote; the sweeper's ``trial`` caches)."""
        return self.db.get_trial(self.trial_id(study, trial.number))

    def tell(self, study, trial, ret) -> None:
        from optuna.trial import TrialState

        value = ret.return_value if ret.status == JobStatus.COMPLETED else None
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            study.tell(trial, state=TrialState.FAIL)
            log.info(f"trial {trial.number}: failed")
        elif (pruned := self.stored(study, trial).user_attrs.get(PRUNED_AFTER)) is not None:  # on the pruner's word
            study.tell(trial, state=TrialState.PRUNED)
            log.info(f"trial {trial.number}: pruned after {pruned} runs at {float(value):.4f}")
        else:
            study.tell(trial, float(value))
            log.info(f"trial {trial.number}: {float(value):.4f}")

    def write_results(self, study, sweep_dir: Path) -> None:
        from optuna.trial import TrialState

        from .results import atomic_write_text

        complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        states = {s.name.lower(): len(study.get_trials(deepcopy=False, states=(s,)))
                  for s in (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL)}
        out: dict[str, Any] = {"name": study.study_name, "storage": masked(self.url),
                               "direction": self.direction, "trials": states}
        if complete:
            best = study.best_trial
            out.update(best_trial=best.number, best_value=best.value, best_params=best.params)
        atomic_write_text(sweep_dir / "optimization_results.yaml", OmegaConf.to_yaml(OmegaConf.create(out)))
