# TensorBoard event files (tensorboardX, no torch), one run folder per replicate in JOB_DIR/tensorboard (or
# `dir`): METHOD__seedS__runR, per-episode scalars PHASE/{t_dp,pct_t_fs,reward_x,reward_y,reward_theta,fitness,
# eps|beta} against the episode, the config and the run's final-window means as hparams. A redone job replaces them.
#   pip install 'dribble-rl[tracking]'; dribble -m seed=0,1,2 logger=tensorboard; tensorboard --logdir outputs/
name: tensorboard
dir: null
