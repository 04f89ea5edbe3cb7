# Table III / Fig. 5 of paper 000: policy extrapolation, x'_n = 1.2 x_n^(3).
defaults:
  - study_schema
  - _self_

name: sculpt_extrap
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
  claims:
    - {text: "Table III, E_n: GWDL(2) < LWPR ≈ LWR < LR", metric: E_n, relation: "gwdl2 < lwpr ~ lwr < lr"}
    - {text: "Table III, E_p: GWDL(2) ≈ LR < LWR, LWPR", metric: E_p, relation: "gwdl2 ~ lr < lwr, lwpr"}
    - {text: "Sec. IV-D: GWDL with 3 terms fails in extrapolation (worse than 2 terms)", metric: E_n, relation: "gwdl2 < gwdl3"}
