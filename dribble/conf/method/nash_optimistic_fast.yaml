# @package _global_
# NASh optimistic (the best NASh) transferring from the fast source (quick but loses the ball):
# experiment iv, Figure 4. NOISE 0.1 as for every transfer run.
defaults:
  - override /learner: decentralized
  - override /q_init: optimistic
  - override /transfer: nash
  - override /source: fast
simulator:
  noise: 0.1
