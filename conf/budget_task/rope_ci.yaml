# @package _global_
# The rope on the ci budget: 3 demonstrations instead of 5.
task:
  n_demos: 3
