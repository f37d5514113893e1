# @package _global_
# The alternative the paper argues against (section 3, "Why a D-RL scheme?"): one SARSA(lambda)
# agent over the joint action (17^3 = 4913 actions, reward r_x + r_y + r_theta) against the three
# decentralized agents, both learning from scratch with Qi = 0 at NOISE 0.05.
#   dribble experiment=centralized
#   dribble experiment=centralized runs=2 learner.episodes=500     # a shorter look
defaults:
  - override /q_init: zeros
  - override /transfer: none
  - override /source: best
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      learner: centralized,decentralized
experiment_name: centralized
simulator:
  noise: 0.05
