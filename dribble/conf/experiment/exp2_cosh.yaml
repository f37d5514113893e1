# @package _global_
# Experiment (ii), Figure 3 (left): Control Sharing from the best source, three Q initializations.
#   dribble experiment=exp2_cosh
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: cosh_pessimistic,cosh_zeros,cosh_optimistic
experiment_name: exp2_cosh
