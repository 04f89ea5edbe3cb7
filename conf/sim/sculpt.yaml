# 2-DOF admittance device in plasticine (lfd.sim.sculpt; every constant is
# explained in that module's docstring). Device values are the paper's.
defaults:
  - sculpt_schema
  - _self_

name: sculpt
device:
  mass_kg: 40.0
  damping_Ns_m: 30.0
  stiffness_N_m: 10.0
  dt_s: 1.0e-3
  x_max_m: 0.5
  v_max_m_s: 1.0
medium:
  w: 0.010
  e: 0.002
  p_y: 1.0e5
  tau_y: 1.5e4
  tau_w: 2.0e3
  mu_p: 1.0e3
  delta: 1.0e-3
  mu_c: 0.3
  rho: 1.8e3
  l_c: 0.01
  v_0: 1.0e-3
