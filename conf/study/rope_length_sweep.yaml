# Beyond paper 001: knot tightening over rope lengths 100-250 cm (demos on 130 cm).
defaults:
  - study_schema
  - _self_

name: rope_length_sweep
paper: "beyond 001 Table I"
experiment: rope_length_sweep
task: rope
seeds: [0, 1, 2, 3, 4]
variants: [method=ours, method=force_default_gains, method=kinematic]
scenes: ["length_m=1.0", "length_m=1.15", "length_m=1.45", "length_m=1.8", "length_m=2.25", "length_m=2.5"]
table: sweep
