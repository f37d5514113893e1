# @package _global_
# CoSh pessimistic: decentralized learning accelerated by CoSh transfer from the best source, Qi = -5
# (experiment ii, Figure 3). Transfer runs learn at NOISE 0.1 (MODEL.md, Simulator). Its Table 2 row
# is the learning run's final window, as the paper's was made (the committed file of 9616eb8).
defaults:
  - override /learner: decentralized
  - override /q_init: pessimistic
  - override /transfer: cosh
  - override /source: best
simulator:
  noise: 0.1
  ball_line_goal: true  # the CoSh runs' code (9616eb8) also ends an episode when the seen ball passes the goal line
evaluate:
  table2_row: learning
