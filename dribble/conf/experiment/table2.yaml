# @package _global_
# Table 2: the best of each method (DL zeros, CoSh pessimistic, NASh optimistic), the three sources
# and RL-FLC, each job's best run tested by the paper's protocol (100 episodes at NOISE 0.15,
# mean and SD over episodes 70..100). Figure 5 and the time to threshold come from the same sweep.
#   dribble experiment=table2
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: dl_zeros,cosh_pessimistic,nash_optimistic,best_source,fast_source,slow_source,rl_flc
experiment_name: table2
evaluate:
  enabled: true
