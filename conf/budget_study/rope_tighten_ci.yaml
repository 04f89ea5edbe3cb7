# @package _global_
# Table I on the ci budget: one rope length (the 160 cm one), one seed.
study:
  scenes: ["length_m=1.6"]
