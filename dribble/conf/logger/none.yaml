# No tracker: the job's tables (episodes.parquet, job.json) are its record.
name: none
dir: null
