# Table II / Fig. 4 of paper 000: policy interpolation to a new normal plan,
# x'_n = 0.8 x_n^(3), parallel plan of demo 3. Claims: conf/claims/sculpt.yaml.
defaults:
  - study_schema
  - _self_

name: sculpt_interp
kind: generalize
paper: "000 Table II, Fig. 4"
experiment: sculpt_interp
seeds: [0, 1, 2, 3, 4]
variants: [method=lr, method=lwr, method=lwpr, "method=gwdl,order=1", "method=gwdl,order=2", "method=gwdl,order=3"]
scales_n: [0.8]
scales_p: [1.0]
table: table2
params:
  paper:                 # Table II [m^2]
    LR: [0.0020, 0.0564]
    LWR: [0.0029, 0.1294]
    LWPR: [0.00055, 0.1385]
    GWDL-3: [0.00058, 0.0343]
