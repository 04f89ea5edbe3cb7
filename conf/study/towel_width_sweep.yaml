# Beyond paper 001: straightening towels 60-100 cm wide (height 42 cm; demos on 68 x 42 cm).
defaults:
  - study_schema
  - _self_

name: towel_width_sweep
kind: deformable
paper: "beyond 001 (towels)"
experiment: towel_width_sweep
task: towel
seeds: [0, 1, 2, 3, 4]
variants: [method=ours, method=force_default_gains, method=kinematic, method=teacher]
scenes: ["width_m=0.6,height_m=0.42", "width_m=0.8,height_m=0.42", "width_m=1.0,height_m=0.42"]
stages: [straighten]
voxel_m: 0.02
table: sweep
