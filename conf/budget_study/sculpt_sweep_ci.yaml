# @package _global_
# The sweep on the ci budget: a 2 x 2 grid, two of the six methods.
study:
  variants: [method=lr, "method=gwdl,order=1"]
  scales_n: [0.8, 1.2]
  scales_p: [1.0, 1.1]
