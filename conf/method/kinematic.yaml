# Baseline of paper 001 (its prior work): trajectory transfer only -- the warped
# mean trajectory tracked with the robot's standard high PD gains, no force term.
defaults:
  - method_schema
  - _self_

name: kinematic
variant: method=kinematic
params:
  default_Kp_N_m: ${oc.select:task.params.default_Kp_N_m,${robot_default_gain:Kp_N_m}}     # the robot's default gains of the task (lfd/sim/robot.py)
  default_Kv_N_s_m: ${oc.select:task.params.default_Kv_N_s_m,${robot_default_gain:Kv_N_s_m}}
