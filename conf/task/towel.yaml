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
  crumple: true
  yaw_max_rad: 0.52        # crumple: yaw within +-30 deg of facing the robot (-y)
  n_bumps_min: 3           # crumple: 3-4 low bumps under the towel's inner region
  n_bumps_max: 4
  bump_radius_m: 0.06
  bump_height_m: 0.10      # bump tops at 10 cm x U(0.75, 1.25)
  bump_region: 0.45        # bumps within 45 % of the half-width/half-height from the middle
  drop_height_m: 0.03      # laid down 3 cm above the highest bump
  drape_s: 0.7
  settle_s: 0.6
  max_stretch_ratio: 2.0
  mode: "panda"               # or "floating": task-space floating grippers (the Panda's Cartesian inertia)
  panda_setback_m: 0.42         # panda: bases 0.42 m in front of the towel's centroid (both stages: parked once)
  panda_lateral_offset_m: 0.3   # ... and 0.3 m outside its half-width; chosen on the demos' reach (docs/worlds.md)
  image_width: 320
  image_height: 240
  reach_s: 0.8
  lift_s: 1.2
  lay_s: 1.0
  release_s: 0.4
  stretch_s: 0.8            # straighten: the lifted edge pulled taut over 0.8 s
  hang_s: 0.4
  hem_rest_m: 0.03           # straighten: lifted to H - 3 cm, the towel's lower edge rests on the table (no swing)
  lay_height_m: 0.03
  spread_Kp_N_m: 30.0
  stretch_force_N: 1.5       # fold: outward force along the folded edge
  taut_sag_fraction: 0.05    # straighten: pull per hand = towel weight / (8 x 0.05), the edge sagging W/20
  stop_jitter: 0.1           # straighten: where the person stops the lay, +-10 %
  speed_jitter: 0.1
  force_jitter: 0.15
  noise_m: 0.005
  record_dt_s: 0.01
  settle_after_s: 0.5        # every plan holds its last setpoint this long before the outcome (lfd.sim.params.COMMON)
