# Baseline of paper 001: the warped mean trajectory and the mean force u_t, with
# the robot's fixed default PD gains instead of the learned ones.
defaults:
  - method_schema
  - _self_

name: force_default_gains
variant: method=force_default_gains
params:
  default_Kp_N_m: 1500.0   # the floating grippers' standard position gain, N/m
  damping_ratio: 1.0       # Kv = 2 * ratio * sqrt(Kp * m)
  robot_mass_kg: 0.1
