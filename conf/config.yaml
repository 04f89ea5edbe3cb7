# Primary Hydra config of lfd: the ONE source of truth for every parameter.
# Snakemake composes this same tree (Snakefile -> workflow/rules/common.smk),
# so `python -m lfd <stage> key=value` and `snakemake` run the same points.
defaults:
  - lfd_schema
  - task: sculpt
  - sim: sculpt
  - align: dtw
  - method: lr
  - study: sculpt_table1
  - tracking: local
  - budget: full
  # task-specific sizes of a budget (e.g. budget_task/sculpt_ci.yaml), if any
  - optional budget_task: ${task}_${budget}
  - optional budget_study: ${study}_${budget}
  - optional budget_method: ${method}_${budget}
  - _self_

seed: 0                 # demo seed of this cell (a study lists its seeds in study.seeds)
# everything the workflow writes lands here: results/ for the full budget, results/ci/ for
# budget=ci (conf/budget/*.yaml), so the budgets never share a file
results_dir: ${budget.results_dir}

# Studies the default Snakemake target reproduces (`snakemake` = all of them).
studies: [sculpt_table1, sculpt_interp, sculpt_extrap, sculpt_both, sculpt_sweep, sculpt_media,
          rope_tighten, rope_pipe, towel_flatten, whiteboard_erase,
          rope_length_sweep, towel_width_sweep, rope_sigma_sweep, rope_prior_sweep,
          rope_gain_prior, whiteboard_gain_prior]

# Test scene of a deformable-object cell: overrides of task.params as
# "param=value[,param=value]" (e.g. scene='length_m=1.6'); "default" is the
# task's default size. study.scenes lists a study's scenes.
scene: default

# Files each stage reads and writes (Snakemake reads the same templates).
# Sculpting in a medium other than the default clay (sim/medium=...) adds a
# medium=<name> part (lfd.config.medium_dir, cell_medium); other paths are unchanged.
paths:
  demos_dir: ${results_dir}/demos/${task.name}/${medium_dir:${task.name},${oc.select:sim.medium.name,clay}}seed=${seed}
  aligned: ${results_dir}/aligned/${task.name}/${medium_dir:${task.name},${oc.select:sim.medium.name,clay}}seed=${seed}/aligned.npz
  cell_dir: ${results_dir}/${study.name}/${cell_medium:${oc.select:sim.medium.name,clay},${study.media}}${method.variant},seed=${seed}
  policy_dir: ${results_dir}/policies/${task.name}/${medium_dir:${task.name},${oc.select:sim.medium.name,clay}}${method.variant},seed=${seed}
  study_dir: ${results_dir}/${study.name}
  tracking_init: ${results_dir}/mlflow/init.json
  # deformable tasks: demos warped into one test scene (per stage), and one cell
  warped_dir: ${results_dir}/warped/${task.name}/${scene_label:${scene}},seed=${seed}
  scene_cell_dir: ${results_dir}/${study.name}/${scene_label:${scene}},${method.variant},seed=${seed}
  # a cell two or more studies share (computed once; each study copies it): its identity digest
  shared_cell_dir: ${results_dir}/cells/${task.name}/${scene_label:${scene}},${method.variant},seed=${seed},id=${oc.select:cell_id,none}

hydra:
  job:
    chdir: false
    name: lfd
  run:
    dir: ${results_dir}/.hydra/${hydra.job.name}/${now:%Y-%m-%d_%H-%M-%S-%f}
  sweep:
    dir: ${results_dir}/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  output_subdir: null
