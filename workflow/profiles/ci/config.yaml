# Tiny sizes for CI: one seed, short demonstrations (conf/budget/ci.yaml).
cores: 2
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
latency-wait: 5
# Snakemake's default job-rate limit (100/1s) makes its scheduler re-select jobs every second
# while jobs wait for a core, stat-ing every input of every ready job and calling the ILP
# solver: 28 % of a core through the reproduction. Locally a finished job wakes the scheduler
# anyway, so re-select once a minute.
max-jobs-per-timespan: 1000/60s
config:
  - 'overrides=["budget=ci"]'
default-resources:
  mem_mb: 2000
  runtime: 10
