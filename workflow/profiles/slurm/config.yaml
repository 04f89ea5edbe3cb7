# Run the workflow on a SLURM cluster (snakemake-executor-plugin-slurm):
#   snakemake --workflow-profile workflow/profiles/slurm
# Site settings to edit: slurm_partition (and slurm_account where your site
# requires one) in default-resources. Every job parses the Snakefile again on
# its node, so the repository (conf/ included) must be on a shared filesystem.
executor: slurm
jobs: 20
latency-wait: 30
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
# sites without slurmdbd (sacct) need squeue for job status
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 5
default-resources:
  slurm_partition: debug
  # slurm_account: my_account
  mem_mb: 2000
  runtime: 30
  cpus_per_task: 1
set-resources:
  fit_policy:
    mem_mb: 3000
    runtime: 60
  align_sculpt:
    mem_mb: 4000
