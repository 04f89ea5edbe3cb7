# @package _global_
# LWR on the ci budget: two CV candidates.
method:
  cv_grid:
    bandwidth: [0.2, 0.5]
