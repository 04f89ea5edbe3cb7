# Locally weighted regression (Atkeson/Schaal): a local linear model per query,
# Gaussian kernel with a bandwidth per input relative to that input's std.
defaults:
  - method_schema
  - _self_

name: lwr
variant: method=lwr
params:
  bandwidth: 0.5
  ridge: 1.0e-8
cv_grid:                 # chosen by leave-one-demo-out CV on the training demos
  bandwidth: [0.1, 0.2, 0.5, 1.0, 2.0]
