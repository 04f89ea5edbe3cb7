# The full reproduction (the embedded defaults).
defaults:
  - budget_schema
  - _self_

name: full
description: full reproduction
results_dir: results
