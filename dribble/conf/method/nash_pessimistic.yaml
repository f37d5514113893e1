# @package _global_
# NASh pessimistic: decentralized learning accelerated by NASh transfer from the best source, Qi = -5
# (experiment iii, Figure 3). Transfer runs learn at NOISE 0.1 (MODEL.md, Simulator).
defaults:
  - override /learner: decentralized
  - override /q_init: pessimistic
  - override /transfer: nash
  - override /source: best
simulator:
  noise: 0.1
  ball_line_goal: true  # the NASh runs' code (58ce140) also ends an episode when the seen ball passes the goal line
