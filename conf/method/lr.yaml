# Linear regression force policy (paper 000, eqs. 4-7).
defaults:
  - method_schema
  - _self_

name: lr
variant: method=lr
params:
  fit_intercept: true
  ridge: 0.0
cv_grid: {}
