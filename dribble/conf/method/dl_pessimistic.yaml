# @package _global_
# DL pessimistic: decentralized SARSA(lambda) learning from scratch, Qi = -5 (experiment i, Figure 2).
# Learning from scratch runs at NOISE 0.05 (MODEL.md, Simulator).
defaults:
  - override /learner: decentralized
  - override /q_init: pessimistic
  - override /transfer: none
  - override /source: best
simulator:
  noise: 0.05
