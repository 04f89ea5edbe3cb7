# Paper 001, Fig. 6: the rope wrapped round a pipe and pulled taut (130 cm rope).
defaults:
  - study_schema
  - _self_

name: rope_pipe
kind: deformable
paper: "001 Fig. 6"
experiment: rope_pipe
task: pipe
seeds: [0, 1, 2, 3, 4]
variants: [method=ours, method=force_default_gains, method=kinematic, method=gmr, method=teacher]
scenes: ["length_m=1.3", "length_m=1.6"]
table: pipe
