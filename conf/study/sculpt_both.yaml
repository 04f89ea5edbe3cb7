# Fig. 6 of paper 000: new normal and parallel plan, x'_n = 0.8 x_n^(3), x'_p = 1.1 x_p^(3).
# Claims: conf/claims/sculpt.yaml.
defaults:
  - study_schema
  - _self_

name: sculpt_both
kind: generalize
paper: "000 Fig. 6"
experiment: sculpt_both
seeds: [0, 1, 2, 3, 4]
variants: [method=lr, method=lwr, method=lwpr, "method=gwdl,order=1", "method=gwdl,order=2", "method=gwdl,order=3"]
scales_n: [0.8]
scales_p: [1.1]
table: table_both
