# Beyond paper 001 (issue: default gains and prior on one scale): the prior gains of ours on the
# robot's default scale (method=ours, K0p = default_Kp_N_m), the paper's literal PR2 numbers
# (method=ours_paper_prior, K0p = 100 N/m, K0v = 20 N s/m) and the authors' execution code
# (method=ours_pfactor: learned gains + default PD x clip(min_xyz |Kp| / 100, 0, 1)).
defaults:
  - study_schema
  - _self_

name: whiteboard_gain_prior
kind: deformable
paper: "beyond 001 (prior scale)"
experiment: whiteboard_gain_prior
task: whiteboard
seeds: [0, 1, 2, 3, 4]
variants: [method=ours, method=ours_paper_prior, method=ours_pfactor, method=ours_fullcov, method=gmr, method=teacher]
scenes: ["default"]
table: sweep
