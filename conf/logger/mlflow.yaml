# MLflow, no server: a sqlite tracking store and its artifacts in the sweep's folder (a single job's
# folder, or `dir`); one MLflow run per job, nested under one run of the sweep: the flattened config as
# params, per-episode metrics PHASE/run_R/MEASURE, the job's tables and figures as artifacts.
#   pip install 'dribble[tracking]'; dribble -m logger=mlflow ...; mlflow ui --backend-store-uri sqlite:///SWEEP/mlflow.db
name: mlflow
dir: null
