# Hydra sweeps outside Snakemake on SLURM (hydra-submitit-launcher):
#   python -m lfd synth -m seed=0,1,2,3,4 hydra/launcher=lfd_slurm
# Site settings to edit: partition (and account via additional_parameters).
defaults:
  - submitit_slurm

partition: debug
timeout_min: 30
cpus_per_task: 1
mem_gb: 2
tasks_per_node: 1
nodes: 1
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
# additional_parameters: {account: my_account}
