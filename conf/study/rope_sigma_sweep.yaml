# Beyond paper 001: the temporal window sigma of the covariance (paper: 1 s), rope 160 cm.
defaults:
  - study_schema
  - _self_

name: rope_sigma_sweep
kind: deformable
paper: "beyond 001 (sigma)"
experiment: rope_sigma_sweep
task: rope
seeds: [0, 1, 2, 3, 4]
variants: ["method=ours,sigma=0.1", "method=ours,sigma=0.3", method=ours, "method=ours,sigma=3.0", method=teacher]
scenes: ["length_m=1.6"]
table: sweep
