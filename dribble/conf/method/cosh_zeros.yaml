# @package _global_
# CoSh zeros: decentralized learning accelerated by CoSh transfer from the best source, Qi = 0
# (experiment ii, Figure 3). Transfer runs learn at NOISE 0.1 (MODEL.md, Simulator).
defaults:
  - override /learner: decentralized
  - override /q_init: zeros
  - override /transfer: cosh
  - override /source: best
simulator:
  noise: 0.1
  ball_line_goal: true  # the CoSh runs' code (9616eb8) also ends an episode when the seen ball passes the goal line
