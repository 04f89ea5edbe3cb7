# Towel straightening (stage 1) and folding (stage 2) in PyBullet's deformable world (paper 001
# Fig. 8); crumpled by a seeded drop. Demos on 68 x 42 cm by default.
# Every parameter is documented (with its unit and source) in lfd/sim/towel.py.
defaults:
  - towel_schema
  - _self_

name: towel
n_demos: 5               # the paper records 5 demonstrations per stage
stage: null              # null = the task's first stage
params:
  width_m: 0.68
  height_m: 0.42
  spacing_m: 0.04
  areal_density_kg_m2: 0.9
  stiffness_factor: 0.85
  damping_stiffness: 0.1
  friction: 0.8
  self_collision: false
  dt_s: 0.001
  solver_iterations: 20
  gripper_mass_kg: 6.5
  max_force_N: 50.0
  grip_force_limit_N: 42.0
  default_Kp_N_m: 1500.0
  default_Kv_N_s_m: 197.5
  crumple: true
  drop_sphere_radius_m: 0.04
  drop_sphere_height_m: 0.5
  drape_s: 0.7
  settle_s: 0.6
  max_stretch_ratio: 2.0
  mode: "floating"            # or "panda": two Franka Pandas under joint torque control (slower)
  panda_setback_straighten_m: 0.6
  panda_setback_fold_m: 0.56
  image_width: 320
  image_height: 240
  reach_s: 0.8
  lift_s: 1.2
  lay_s: 1.0
  release_s: 0.4
  hang_s: 0.4
  lift_clearance_m: 0.08
  lay_height_m: 0.03
  spread_Kp_N_m: 30.0
  stretch_force_N: 1.5
  spread_fraction: 0.9
  speed_jitter: 0.1
  force_jitter: 0.15
  noise_m: 0.005
  record_dt_s: 0.01
