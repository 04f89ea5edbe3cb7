# Locally weighted projection regression, as the LWPR 1.2.x C library does it;
# parameter names and defaults are the library's. Inputs/outputs are normalised
# by the training data's std ("auto" = norm_in/norm_out from the training set).
defaults:
  - method_schema
  - _self_

name: lwpr
variant: method=lwpr
params:
  init_D: 25.0
  init_alpha: 250.0
  w_gen: 0.2
  diag_only: true
  meta: false
  update_D: true
  penalty: 1.0e-6
  n_epochs: 10
  norm_in: auto
  norm_out: auto
  seed: 0
cv_grid:                 # chosen by leave-one-demo-out CV on the training demos
  init_D: [5.0, 25.0, 100.0]
