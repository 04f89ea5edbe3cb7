# Paper 001 (Fig. 3, Sec. VI): mean trajectory, mean force and the time-varying
# gains of the inverse-Wishart model of the warped, aligned demonstrations.
# The paper's settings (Sec. VII): wp = 0.1, wv = 10, sigma = 1 s; the prior gains K0p, K0v
# "on the same order as the default PD gains" of the robot (Sec. VI-B): here exactly the
# robot's defaults of the task (lfd/sim/robot.py). The paper's literal PR2 numbers
# (K0p = 100 N/m, K0v = 20 N s/m) are method=ours_paper_prior.
defaults:
  - method_schema
  - _self_

name: ours
variant: method=ours
params:
  sigma: 1.0           # temporal window of the covariance, s
  K0p: ${oc.select:task.params.default_Kp_N_m,${robot_default_gain:Kp_N_m}}     # prior position gain, N/m
  K0v: ${oc.select:task.params.default_Kv_N_s_m,${robot_default_gain:Kv_N_s_m}}   # prior velocity gain, N s/m
  wp: 0.1              # prior weight on K0p
  wv: 10.0             # prior weight on K0v
  default_Kp_N_m: ${oc.select:task.params.default_Kp_N_m,${robot_default_gain:Kp_N_m}}     # the robot's default gains (execution=pfactor)
  default_Kv_N_s_m: ${oc.select:task.params.default_Kv_N_s_m,${robot_default_gain:Kv_N_s_m}}
  execution: learned   # or pfactor: + default PD x clip(min_xyz |Kp| / 100, 0, 1) (authors' code)
