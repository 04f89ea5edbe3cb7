# Table III / Fig. 5 of paper 000: policy extrapolation, x'_n = 1.2 x_n^(3). Claims: conf/claims/sculpt.yaml.
defaults:
  - study_schema
  - _self_

name: sculpt_extrap
kind: generalize
paper: "000 Table III, Fig. 5"
experiment: sculpt_extrap
seeds: [0, 1, 2, 3, 4]
variants: [method=lr, method=lwr, method=lwpr, "method=gwdl,order=1", "method=gwdl,order=2", "method=gwdl,order=3"]
scales_n: [1.2]
scales_p: [1.0]
table: table3
params:
  paper:                 # Table III [m^2]
    LR: [0.0393, 0.0501]
    LWR: [0.0062, 0.1114]
    LWPR: [0.0059, 0.1286]
    GWDL-2: [0.0042, 0.0488]
