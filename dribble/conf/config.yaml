# dribble's main config. Any value can be overridden on the command line:
#   dribble q_init=optimistic learner.episodes=2000 simulator.noise=0.05
# Groups (each option is a registered plugin; `dribble-plugins` lists them with their fields):
#   simulator, learner, q_init, transfer, source, profile (original | paper), logger (none | csv | tensorboard |
#   mlflow | wandb), method (a method of the paper: dl_zeros, nash_optimistic, ...), experiment (a sweep of the
#   paper: exp1_dl, ..., table2, paper; tune_slow_source and tune_dl, Optuna searches: hydra/sweeper=optuna_study).
defaults:
  - dribble_schema
  - _self_
  - simulator: kinematic
  - learner: decentralized
  - q_init: zeros
  - transfer: none
  - source: best
  - profile: original
  - logger: none
  - method: null
  - experiment: null

# The top-level values (seed, runs, engine, chunk, label, store, resume, figures, evaluate, fitness, collect,
# report, objective), their defaults and their domains are declared once, in dribble/schema.py
# (DribbleConfig); `dribble --cfg job` prints them composed.

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: outputs/multirun/${experiment_name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  callbacks:
    collect:
      _target_: dribble.collect.CollectCallback
    progress:
      _target_: dribble.app.SweepProgress
    run_folder:
      _target_: dribble.app.RunFolderLock
  job:
    chdir: false
  help:
    app_name: dribble
    header: |-
      dribble: decentralized reinforcement learning of ball dribbling (Leottau et al., 2015) as Hydra
      experiments. A job trains `runs` runs of one configuration and writes episodes.parquet and
      learning_curve.png; `experiment=NAME` runs a whole experiment of the paper (exp1_dl, exp2_cosh,
      exp3_nash, exp4_sources, table2, paper, sim2sim, centralized).
    footer: |-
      `dribble-plugins` lists every plugin with its fields; README.md and docs/ explain the rest.
      --trust-config-code lets a config's hydra.callbacks, launcher, sweeper or logging name code
      other than dribble's, Hydra's and logging's own (refused otherwise).
      Use --hydra-help for Hydra's own options.
