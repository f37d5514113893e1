# Weights & Biases, one run per replicate (METHOD__seedS__runR) in DIR/wandb (DIR: the job's folder, or `dir`),
# grouped by configuration (the jobs that differ only in seed or shard), job_type train (test: a given policy
# tested): the flattened config as its config, per-episode PHASE/{t_dp,pct_t_fs,reward_x,reward_y,reward_theta,
# fitness,eps|beta} against `episode`, the final-window means in its summary, the job's files as an artifact.
# Offline unless `mode`, or WANDB_MODE, says otherwise, or the user has logged in (WANDB_API_KEY, or
# `wandb login`'s netrc entry): then online. A redone job replaces its runs.
#   pip install 'dribble-rl[tracking]'; dribble -m seed=0,1,2 logger=wandb; wandb sync outputs/.../wandb/offline-run-*
name: wandb
dir: null
project: null
entity: null
mode: null
