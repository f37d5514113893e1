# @package _global_
# Best source: the best linear controller drives all three speeds, nothing is learned
# (Table 2). Its numbers come from the test protocol (evaluate.enabled=true); NOISE 0.1 as for sources.
defaults:
  - override /learner: source_only
  - override /q_init: zeros
  - override /transfer: none
  - override /source: best
simulator:
  noise: 0.1
