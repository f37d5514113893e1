# TensorBoard event files (tensorboardX, no torch) in JOB_DIR/tensorboard (or `dir`): per-episode
# scalars PHASE/run_R/{t_dp,pct_t_fs,reward_x,reward_y,reward_theta,fitness,eps|beta}, the config as hparams.
#   pip install 'dribble-rl[tracking]'; dribble logger=tensorboard; tensorboard --logdir outputs/
name: tensorboard
dir: null
