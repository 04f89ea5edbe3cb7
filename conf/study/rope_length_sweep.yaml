# Beyond paper 001: knot tightening over rope lengths 120-250 cm (demos on 130 cm).
# Shorter ropes cannot hold the seeded test knot: it alone takes 0.93-1.09 m of rope over seeds 0-4,
# and the world refuses a rope of 1.0 m (4 of 5 seeds) or 1.15 m (seed 4) with "too short for a knot".
defaults:
  - study_schema
  - _self_

name: rope_length_sweep
kind: deformable
paper: "beyond 001 Table I"
experiment: rope_length_sweep
task: rope
seeds: [0, 1, 2, 3, 4]
variants: [method=ours, method=force_default_gains, method=kinematic, method=teacher]
scenes: ["length_m=1.2", "length_m=1.45", "length_m=1.8", "length_m=2.25", "length_m=2.5"]
table: sweep
