# @package _global_
# RL-FLC (Leottau et al. 2014), the baseline of Table 2: vx learned by SARSA on rho alone, vy and
# vtheta from the fuzzy alignment controller. It learns from scratch, so at NOISE 0.05 like DL. Its test
# looks the vx table up at the full observed state, as the original's did (learner.test_lookup=full).
defaults:
  - override /learner: rl_flc
  - override /q_init: zeros
  - override /transfer: none
  - override /source: best
simulator:
  noise: 0.05
  ball_line_goal: true  # the RL-FLC test's code (8fa4262) also ends an episode when the seen ball passes the goal line
