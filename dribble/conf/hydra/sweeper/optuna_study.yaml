# hydra/sweeper=optuna_study: a search through Optuna's own API, resumable and pruned (dribble.optuna_sweeper).
#   pip install 'dribble-rl[optuna]'
#   dribble -m hydra/sweeper=optuna_study objective.name=fitness 'learner.alpha=interval(0.1, 0.9)'
# Each trial is a job (its folder: the trial's number) returning objective.name's score; the same command
# again, into the same hydra.sweep.dir, continues the study in `storage` up to n_trials finished trials.
_target_: hydra_plugins.dribble_optuna_sweeper.optuna_study_sweeper.OptunaStudySweeper
study_name: null     # null: experiment_name
storage: null        # a database URL; null: sqlite:///SWEEP_DIR/optuna.db (the study survives the sweep)
direction: minimize  # dribble's objectives are lower-is-better
n_trials: 20         # finished trials (complete, pruned or failed) the study holds when the sweep ends
n_jobs: 2            # trials asked and launched at once (one launcher batch)
sampler:
  _target_: optuna.samplers.TPESampler
  seed: 0
# a learning job reports its objective over the runs so far after each run (step = runs done) and stops
# when the pruner says so; null: never pruned
pruner:
  _target_: optuna.pruners.MedianPruner
  n_startup_trials: 4  # no pruning until 4 trials are complete
  n_warmup_steps: 2    # nor a trial after its first run (step 1): after its second at the earliest
# the search space, in Hydra's override grammar: interval(a, b), int(interval(a, b)), tag(log, interval(a, b)),
# range(a, b[, step]), choice(x, y); sweeps on the command line join it
params: {}
