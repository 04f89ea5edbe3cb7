# @package _global_
# Tiny sizes for CI and smoke tests: one seed; task-specific sizes are in
# budget_task/<task>_ci.yaml, picked automatically.
defaults:
  - /budget/budget_schema@budget
  - _self_

budget:
  name: ci
  description: tiny sizes for CI (seconds)
  # its own results root: full-budget demos in results/ are never taken for ci ones
  results_dir: results/ci
  # every sculpting study and the fastest deformable one (the whiteboard); the
  # rope's Table I on this budget is a slow test (tests/test_workflow.py):
  # budget.studies=[rope_tighten]
  studies: [sculpt_table1, sculpt_interp, sculpt_extrap, sculpt_both, sculpt_sweep, sculpt_media, whiteboard_erase]
study:
  seeds: [0]
