# @package _global_
# Tiny sizes for CI and smoke tests: one seed; task-specific sizes are in
# budget_task/<task>_ci.yaml, picked automatically.
defaults:
  - /budget/budget_schema@budget
  - _self_

budget:
  name: ci
  description: tiny sizes for CI (seconds)
study:
  seeds: [0]
