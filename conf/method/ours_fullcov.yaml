# Ours with full 3x3 covariances of each arm's positions, velocities and forces (paper 001, Sec. VI-C:
# the authors' stated future work): full symmetric PSD gain matrices per arm instead of one gain per axis.
# Everything else (prior, sigma, execution) as method=ours.
defaults:
  - ours
  - _self_

variant: method=ours_fullcov
params:
  covariance: full
