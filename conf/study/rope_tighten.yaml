# Paper 001, Table I: knot tightening on ropes of 130, 160 and 200 cm; demos on 130 cm.
defaults:
  - study_schema
  - _self_

name: rope_tighten
kind: deformable
paper: "001 Table I"
experiment: rope_tighten
task: rope
seeds: [0, 1, 2, 3, 4]
variants: [method=ours, method=force_default_gains, method=kinematic, method=gmr, method=teacher]
scenes: ["length_m=1.3", "length_m=1.6", "length_m=2.0"]
table: table1
params:
  paper:
    scenes: ["length_m=1.3", "length_m=1.6", "length_m=2.0"]                 # final loop diameter, cm (Table I)
    unit: cm
    ours: [0.0, 0.0, 3.5]
    force_default_gains: [3.0, 6.0, 11.0]
    kinematic: [5.5, 8.0, 13.0]
