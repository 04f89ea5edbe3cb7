# Beyond paper 001: the prior weights wp, wv (paper: 0.1, 10), rope 160 cm.
defaults:
  - study_schema
  - _self_

name: rope_prior_sweep
kind: deformable
paper: "beyond 001 (wp, wv)"
experiment: rope_prior_sweep
task: rope
seeds: [0, 1, 2, 3, 4]
variants: ["method=ours,wp=0.01,wv=1.0", "method=ours,wp=0.01,wv=100.0", method=ours,
           "method=ours,wp=1.0,wv=1.0", "method=ours,wp=1.0,wv=100.0", method=teacher]
scenes: ["length_m=1.6"]
table: sweep
