# @package _global_
# CoSh pessimistic (the best CoSh) transferring from the fast source (quick but loses the ball):
# experiment iv, Figure 4. NOISE 0.1 as for every transfer run.
defaults:
  - override /learner: decentralized
  - override /q_init: pessimistic
  - override /transfer: cosh
  - override /source: fast
simulator:
  noise: 0.1
