# @package _global_
# Sculpting on the ci budget: shallow, short demonstrations, few samples, a
# 2 x 2 sweep, cheap LWPR.
task:
  depths_m: [0.004, 0.006, 0.008]
  insertion_speeds_m_s: [0.005, 0.004, 0.003]
  parallel_speeds_m_s: [0.010, 0.008, 0.006]
  parallel_length_m: 0.01
align:
  n_samples: 400
