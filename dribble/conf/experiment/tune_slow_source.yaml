# @package _global_
# The slow source's unpublished gains searched against Table 2's slow row through Optuna (TPE, seed 0;
# hydra/sweeper=optuna_study, dribble.optuna_sweeper): each trial is the slow source's test protocol (100
# episodes at NOISE 0.15, window 70..100), scored by its distance from the row,
# |t_DP - 93.38| / 93.38 + |%t_FS - 0.56| / 100.
# The sweep folder gets optuna.db (the study: the same command into the same hydra.sweep.dir continues it),
# optimization_results.yaml
# (the best trial), study.csv and study.md (every trial with its gains and score, the best one's row beside
# Table 2's) and the collected tables.
#   pip install 'dribble-rl[optuna]'; dribble experiment=tune_slow_source
#   dribble experiment=tune_slow_source hydra.sweeper.n_trials=60    # a longer search
defaults:
  - override /method: slow_source
  - override /hydra/sweeper: optuna_study
hydra:
  mode: MULTIRUN
  sweeper:
    study_name: tune_slow_source
    n_trials: 30
    n_jobs: 1
    pruner: null  # a source trains nothing: a trial is one test, nothing to stop early
    params:
      source.k_rho: interval(0.6, 1.4)
      source.k_phi_theta: interval(-0.6, 0.0)
experiment_name: tune_slow_source
evaluate:
  enabled: true
objective:
  name: table2_row
  row: Slow source
figures: false
