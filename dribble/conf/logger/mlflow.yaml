# MLflow, no server: its local file store in the sweep's folder (a single job's folder, or `dir`):
# SWEEP_DIR/mlruns, written by dribble in MLflow's own layout and formats (mlflow is not imported by the
# jobs; they check it is installed). One MLflow run per job, nested under one run of the sweep: the
# flattened config as params, the per-episode measures averaged over the job's runs (train/MEASURE) and
# its test episodes (test/MEASURE) as metrics, the job's tables and figures as artifacts.
#   pip install 'dribble-rl[tracking]'; dribble -m logger=mlflow ...
#   pip install mlflow (the UI); MLFLOW_ALLOW_FILE_STORE=true mlflow ui --backend-store-uri SWEEP_DIR/mlruns
name: mlflow
dir: null
