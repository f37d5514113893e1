# dribble's main config. Any value can be overridden on the command line:
#   dribble q_init=optimistic learner.episodes=2000 simulator.noise=0.05
# Groups (each option is a registered plugin; `dribble-plugins` lists them with their fields):
#   simulator, learner, q_init, transfer, source, profile (original | paper), logger (csv | tensorboard |
#   mlflow), method (a method of the paper: dl_zeros, nash_optimistic, ...), experiment (a sweep of the
#   paper: exp1_dl, ..., table2, paper; tune_slow_source, an Optuna search).
defaults:
  - dribble_schema
  - _self_
  - simulator: kinematic
  - learner: decentralized
  - q_init: zeros
  - transfer: none
  - source: best
  - profile: original
  - logger: csv
  - method: null
  - experiment: null

seed: 0                 # runs r = 0..runs-1 draw from SeedSequence([seed, r])
runs: 5                 # runs per configuration (the profile sets the paper's 5 or 10)
engine: auto            # auto: compiled when every plugin has a kernel; fast; reference
chunk: 100              # episodes per compiled call; progress is reported between chunks
label: null             # method name in tables and figures; null derives it ("DL zeros", "NASh optimistic")
experiment_name: default
store: ${hydra:runtime.cwd}/outputs/store   # trained runs, reused by later jobs (null: off)
resume: true            # skip jobs (and stored runs) that are complete
figures: true

evaluate:               # the paper's test protocol for the best run (Table 2)
  enabled: false
  episodes: 100
  noise: 0.15
  beta_kappa: 23.965858 # beta decays with E = 8 over the test episodes
  beta_offset: 1
  window: [70, 100]     # Table 2: mean and SD over these test episodes
  simulator: null       # test on another simulator (e.g. physics: policies learned on kinematic)
  table2_row: test      # this method's row of the per-row Table 2: test (this protocol) or learning (the best
                        # run's final training window, as the paper's CoSh row was made); table2.md shows both
  policy: null          # a policy file to test instead of training (a job's policies/run_R.npz, or one
                        # written by dribble-import from the authors' .mat tables): no training, the
                        # test protocol runs on it as run 0; it must be of the job's learner and layout

report:
  band: ci              # the figures' band: ci (95 % bootstrap CI of the mean over runs) or sd (one SD over runs)

objective:              # what a job returns to a sweeper (hydra/sweeper=optuna); lower is better
  name: null            # null | table2_row (distance of the test row from `row`) | fitness (final-window F)
  row: Slow source      # the Table 2 row of table2_row

fitness:
  t_dp_max: 100.0       # t_DP,max of the paper's eq. (1), seconds
  thresholds: [0.12, 0.20, 0.40]   # the paper's; MODEL.md's calibrated one; ours (README, Results)
  smooth: 50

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
      Use --hydra-help for Hydra's own options.
