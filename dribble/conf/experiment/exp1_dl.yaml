# @package _global_
# Experiment (i), Figure 2: decentralized learners from scratch with the three Q initializations.
#   dribble experiment=exp1_dl
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      method: dl_pessimistic,dl_zeros,dl_optimistic
experiment_name: exp1_dl
