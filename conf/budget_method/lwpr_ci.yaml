# @package _global_
# LWPR on the ci budget: few epochs, two CV candidates.
method:
  params:
    n_epochs: 2
  cv_grid:
    init_D: [5.0, 25.0]
