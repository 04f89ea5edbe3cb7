# Generalisation by weight-differential learning (paper 000, Sec. III-B,
# eqs. 8-14), the paper read literally by default. `order` is the number R of
# expansion terms in eq. (14); the studies run R = 1, 2, 3.
defaults:
  - method_schema
  - _self_

name: gwdl
variant: method=gwdl,order=${.params.order}
params:
  order: 3
  standardize_distance: false
  diff_intercept: true
cv_grid: {}
