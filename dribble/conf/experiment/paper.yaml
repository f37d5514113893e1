# @package _global_
# The whole paper in one command: experiments (i)-(iv), the sources and RL-FLC, every job's best run
# tested (Table 2). Figures 2-5, Table 2 and the summary are drawn from the one collected table.
#   dribble experiment=paper                      # the original profile, 5 runs per method
#   dribble experiment=paper profile=paper hydra/launcher=joblib
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: >-
        dl_pessimistic,dl_zeros,dl_optimistic,
        cosh_pessimistic,cosh_zeros,cosh_optimistic,
        nash_pessimistic,nash_zeros,nash_optimistic,
        cosh_pessimistic_fast,cosh_pessimistic_slow,nash_optimistic_fast,nash_optimistic_slow,
        best_source,fast_source,slow_source,rl_flc
experiment_name: paper
evaluate:
  enabled: true
