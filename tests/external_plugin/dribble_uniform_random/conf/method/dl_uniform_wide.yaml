# @package _global_
# A method shipped as YAML in the package: dribble 'hydra.searchpath=[pkg://dribble_uniform_random.conf]' method=dl_uniform_wide
defaults:
  - override /q_init: uniform_random
q_init:
  low: -3.0
  high: 3.0
label: DL uniform wide
