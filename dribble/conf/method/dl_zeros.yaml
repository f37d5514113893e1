# @package _global_
# DL zeros: decentralized SARSA(lambda) learning from scratch, Qi = 0 (experiment i, Figure 2).
# Learning from scratch runs at NOISE 0.05 (MODEL.md, Simulator).
defaults:
  - override /learner: decentralized
  - override /q_init: zeros
  - override /transfer: none
  - override /source: best
simulator:
  noise: 0.05
