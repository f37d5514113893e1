# @package _global_
# Experiment (iii), Figure 3 (right): Nearby Action Sharing from the best source, three Q initializations.
#   dribble experiment=exp3_nash
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: nash_pessimistic,nash_zeros,nash_optimistic
experiment_name: exp3_nash
