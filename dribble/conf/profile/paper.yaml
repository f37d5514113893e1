# @package _global_
# The paper's text (Table 1 and section 5): every value MODEL.md lists as differing from the
# original. Any single value can still be overridden on the command line.
profile_name: paper
runs: 10
learner:
  features: rbf
  state:
    rho: {min: 0.0, max: 600.0, n: 13}
    gamma: {min: -50.0, max: 50.0, n: 11}
    phi: {min: -50.0, max: 50.0, n: 11}
  actions:
    vx: {min: 0.0, max: 150.0, n: 21}
    vy: {min: -50.0, max: 50.0, n: 21}
    vtheta: {min: -45.0, max: 45.0, n: 21}
  gamma: 0.995
  eps_kappa: 15.0
  eps_offset: 0
  reset_traces: true          # textbook SARSA(lambda): traces cleared each episode
  bootstrap_terminal: false   # textbook: no bootstrap from a terminal state
simulator:
  vmin: [1.0, -50.0, -45.0]   # walk-engine limits scaled to the paper's action ranges (dmax = vmax * dmax_fraction)
  vmax: [150.0, 50.0, 45.0]
  vx_reward_ref: 135.0        # Vx' = 0.9 vx_max
  rx_penalty: sum             # the text's per-term penalty (the original computes a least-squares one)
