# Paper 001 (Fig. 3, Sec. VI): mean trajectory, mean force and the time-varying
# gains of the inverse-Wishart model of the warped, aligned demonstrations.
# The paper's settings (Sec. VII): K0p = 100 N/m, K0v = 20 N s/m, wp = 0.1, wv = 10, sigma = 1 s.
defaults:
  - method_schema
  - _self_

name: ours
variant: method=ours
params:
  sigma: 1.0           # temporal window of the covariance, s
  K0p: 100.0           # prior position gain, N/m
  K0v: 20.0            # prior velocity gain, N s/m
  wp: 0.1              # prior weight on K0p
  wv: 10.0             # prior weight on K0v
  default_Kp_N_m: 1500.0   # the robot's standard gain (unused by this method; baselines)
  damping_ratio: 1.0
  robot_mass_kg: 0.1   # floating gripper mass, kg
