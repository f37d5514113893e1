# The job's table also as text: episodes.csv in the job folder, one row per run, phase and episode.
name: csv
dir: null
