# Table I of paper 000: mean square force estimation error of LR on the
# (time-aligned) training demos, per demo and direction.
defaults:
  - study_schema
  - _self_

name: sculpt_table1
kind: table1
paper: "000 Table I, Fig. 3"
experiment: sculpt_table1
seeds: [0, 1, 2, 3, 4]
methods: [lr]
params:
  paper_table1:          # the paper's numbers, N^2 (for the side-by-side table)
    normal: [0.0131, 0.0151, 0.0252]
    parallel: [0.666e-3, 0.0554e-3, 0.9041e-3]
