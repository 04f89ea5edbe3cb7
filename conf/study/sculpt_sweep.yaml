# Beyond the paper: every method on a grid of new plans.
defaults:
  - study_schema
  - _self_

name: sculpt_sweep
kind: generalize
paper: "beyond 000"
experiment: sculpt_sweep
seeds: [0, 1, 2, 3, 4]
variants: [method=lr, method=lwr, method=lwpr, "method=gwdl,order=1", "method=gwdl,order=2", "method=gwdl,order=3"]
scales_n: [0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4]
scales_p: [0.9, 1.0, 1.1, 1.2]
table: sweep
