# @package _global_
# Cross-simulator evaluation: the Table 2 policies, learned on the kinematic simulator (and reused
# from the store when an earlier `experiment=table2` trained them), each tested by the paper's
# protocol on the kinematic and on the physics simulator. The collected table holds both, side by
# side (`simulator` is where the rows were measured, `trained_on` where the tables were learned).
#   dribble experiment=sim2sim
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: dl_zeros,cosh_pessimistic,nash_optimistic,best_source,fast_source,slow_source,rl_flc
      evaluate.simulator: kinematic,physics
experiment_name: sim2sim
evaluate:
  enabled: true
  runs: best  # the Table 2 policy of each method, its best run (every run would be five times the physics episodes)
