# The ci budget on SLURM (used by tests/test_slurm.py against the sandbox cluster).
executor: slurm
jobs: 4
latency-wait: 10
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 3
config:
  - 'overrides=["budget=ci"]'
default-resources:
  slurm_partition: debug
  mem_mb: 1000
  runtime: 10
  cpus_per_task: 1
