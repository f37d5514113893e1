# @package _global_
# DL zeros' learning rate and trace decay searched through Optuna (hydra/sweeper=optuna_study: TPE, seed 0,
# a median pruner): each trial learns `runs` runs, scored by the mean over runs of each run's final-window
# F (objective.name=fitness, lower is better). After each run a trial reports its score so far; one below
# the median of the finished trials at the same run is stopped there (pruned; its table keeps its runs).
# The sweep folder gets optuna.db (the study: the same command into the same hydra.sweep.dir continues it),
# optimization_results.yaml,
# study.csv, study.md and the collected tables and figures.
#   pip install 'dribble-rl[optuna]'; dribble experiment=tune_dl
#   dribble experiment=tune_dl hydra/launcher=joblib hydra.launcher.n_jobs=2   # two trials at a time
#   dribble experiment=tune_dl hydra.sweep.dir=outputs/tune_dl hydra.sweeper.n_trials=40   # again: 20 more
defaults:
  - override /method: dl_zeros
  - override /hydra/sweeper: optuna_study
hydra:
  mode: MULTIRUN
  sweeper:
    study_name: tune_dl
    n_trials: 20
    n_jobs: 2
    params:
      learner.alpha: interval(0.05, 0.9)
      learner.lam: interval(0.5, 0.99)
experiment_name: tune_dl
objective:
  name: fitness
figures: false
