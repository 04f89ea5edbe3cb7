# Paper 001, Sec. VII: straighten (stage 1) and fold (stage 2) towels of
# 68 x 42, 76 x 45 and 90 x 42 cm; demos on 68 x 42 cm. Stage 2 starts from a flat
# towel of the test size (seeded), so its fold error does not inherit stage 1's result.
defaults:
  - study_schema
  - _self_

name: towel_flatten
kind: deformable
paper: "001 Sec. VII (towels)"
experiment: towel_flatten
task: towel
seeds: [0, 1, 2, 3, 4]
variants: [method=ours, method=force_default_gains, method=kinematic, method=gmr, method=teacher]
scenes: ["width_m=0.68,height_m=0.42", "width_m=0.76,height_m=0.45", "width_m=0.9,height_m=0.42"]
stages: [straighten, fold]
voxel_m: 0.02
table: towel
params:
  paper:
    scenes: ["width_m=0.68,height_m=0.42", "width_m=0.76,height_m=0.45", "width_m=0.9,height_m=0.42"]
    unit: "qualitative"
    ours: ["straightened and folded", "straightened and folded", "straightened and folded"]
    force_default_gains: ["-", "-", "-"]
    kinematic: ["failed to straighten", "failed to straighten", "failed to straighten"]
