# MLflow through its own client (MlflowClient), into MLflow's recommended local backend: a SQLite file,
# SWEEP_DIR/mlflow.db with artifacts in SWEEP_DIR/mlartifacts (a single job's folder, or `dir`), or any
# `tracking_uri` (a server, another database). A sweep's jobs are logged by its collection, a single run
# by itself: one MLflow run per job, nested under one run of the sweep, with the flattened config as
# params, the per-episode measures averaged over the job's runs (train/MEASURE) and its test episodes
# (test/MEASURE) against the episode, and the job's files as artifacts. A redone job replaces its run.
#   pip install 'dribble-rl[tracking]'; dribble -m logger=mlflow q_init=zeros,optimistic
#   pip install mlflow (the UI); mlflow ui --backend-store-uri sqlite:///SWEEP_DIR/mlflow.db
name: mlflow
dir: null
tracking_uri: null
