# @package _global_
# Experiment (iv), Figure 4: the best CoSh and the best NASh transferring from sources of different
# quality (best, fast, slow). The best-source runs are those of experiments (ii)-(iii), reused
# from the store when those ran first.
#   dribble experiment=exp4_sources
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: cosh_pessimistic,cosh_pessimistic_fast,cosh_pessimistic_slow,nash_optimistic,nash_optimistic_fast,nash_optimistic_slow
experiment_name: exp4_sources
