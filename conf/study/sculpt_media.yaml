# Which of paper 000's claims depend on the medium: Tables I, II and III in every
# medium of the group sim/medium (conf/sim/medium/), each medium with its own
# demonstrations, alignment, CV-chosen policies and executions. The plans are
# Table II's (x'_n = 0.8 x_n^(3)) and Table III's (1.2 x_n^(3)); the claims are
# those of conf/claims/sculpt.yaml about these plans, judged once per medium.
# The clay's cells reuse the demos and policies of sculpt_interp/sculpt_extrap.
defaults:
  - study_schema
  - _self_

name: sculpt_media
kind: media
paper: "000 Tables I-III, per medium"
experiment: sculpt_media
seeds: [0, 1, 2, 3, 4]
media: [clay, viscoelastic, coupled_clay]
variants: [method=lr, method=lwr, method=lwpr, "method=gwdl,order=1", "method=gwdl,order=2", "method=gwdl,order=3"]
scales_n: [0.8, 1.2]
scales_p: [1.0]
table: sculpt_media
params:
  tables:                # paper table -> its plan [scale_n, scale_p]
    Table II: [0.8, 1.0]
    Table III: [1.2, 1.0]
  paper:                 # [E_n, E_p] in m^2
    Table II:
      LR: [0.0020, 0.0564]
      LWR: [0.0029, 0.1294]
      LWPR: [0.00055, 0.1385]
      GWDL-3: [0.00058, 0.0343]
    Table III:
      LR: [0.0393, 0.0501]
      LWR: [0.0062, 0.1114]
      LWPR: [0.0059, 0.1286]
      GWDL-2: [0.0042, 0.0488]
  paper_table1:          # N^2
    normal: [0.0131, 0.0151, 0.0252]
    parallel: [0.666e-3, 0.0554e-3, 0.9041e-3]
