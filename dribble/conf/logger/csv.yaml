# The job's tables (episodes.parquet, job.json) are its record; no tracker is written.
name: csv
dir: null
