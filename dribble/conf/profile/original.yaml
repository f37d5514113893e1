# @package _global_
# The model that produced the paper's Table 2 (MODEL.md, "original" column). These are the
# plugins' own defaults; the file names the profile and its number of runs.
profile_name: original
runs: 5
