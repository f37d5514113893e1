"""How close counts as "reproduced" for the claims that check a value: declared in one place, so that the
definitions judge with them and the summary says them."""

RATIO_FACTOR = 1.5        # time-to-threshold ratios within a factor 1.5 of the paper's
ASYMPTOTE_SLACK = 300     # DL's asymptote within the paper's 1500 +- 300 episodes ("about 1500")
SPEEDUP_POINTS = 10.0     # a t_DP reduction within 10 percentage points of the paper's
