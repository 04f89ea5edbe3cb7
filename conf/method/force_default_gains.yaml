# Baseline of paper 001: the warped mean trajectory and the mean force u_t, with
# the robot's fixed default PD gains instead of the learned ones.
defaults:
  - method_schema
  - _self_

name: force_default_gains
variant: method=force_default_gains
params:
  default_Kp_N_m: ${oc.select:task.params.default_Kp_N_m,${robot_default_gain:Kp_N_m}}     # the robot's default gains of the task (lfd/sim/robot.py)
  default_Kv_N_s_m: ${oc.select:task.params.default_Kv_N_s_m,${robot_default_gain:Kv_N_s_m}}
