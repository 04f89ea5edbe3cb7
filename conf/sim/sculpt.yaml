# 2-DOF admittance device in a medium (lfd.sim.sculpt.device; every constant is
# explained in that module's docstring). Device values are the paper's; the
# medium is the group sim/medium (sim/medium=clay|viscoelastic|coupled_clay).
defaults:
  - sculpt_schema
  - medium: clay
  - _self_

name: sculpt
device:
  mass_kg: 40.0
  damping_Ns_m: 30.0
  stiffness_N_m: 10.0
  dt_s: 1.0e-3
  x_max_m: 0.5
  v_max_m_s: 1.0
