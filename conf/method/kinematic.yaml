# Baseline of paper 001 (its prior work): trajectory transfer only -- the warped
# mean trajectory tracked with the robot's standard high PD gains, no force term.
defaults:
  - method_schema
  - _self_

name: kinematic
variant: method=kinematic
params:
  default_Kp_N_m: 1500.0
  damping_ratio: 1.0
  robot_mass_kg: 0.1
