# @package _global_
# NASh optimistic (the best NASh) transferring from the slow source (keeps the ball but slow):
# experiment iv, Figure 4. NOISE 0.1 as for every transfer run.
defaults:
  - override /learner: decentralized
  - override /q_init: optimistic
  - override /transfer: nash
  - override /source: slow
simulator:
  noise: 0.1
