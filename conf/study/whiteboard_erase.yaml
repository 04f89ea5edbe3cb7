# Paper 001, Sec. VII: erase seeded ink marks from a whiteboard.
defaults:
  - study_schema
  - _self_

name: whiteboard_erase
kind: deformable
paper: "001 Sec. VII (whiteboard)"
experiment: whiteboard_erase
task: whiteboard
seeds: [0, 1, 2, 3, 4]
variants: [method=ours, method=force_default_gains, method=kinematic, method=gmr, method=teacher]
scenes: ["default"]
table: whiteboard
params:
  paper:
    scenes: ["default"]
    unit: "qualitative"
    ours: ["board clean"]
    force_default_gains: ["-"]
    kinematic: ["board left dirty"]
