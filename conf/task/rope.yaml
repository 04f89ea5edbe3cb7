# Knot tightening (paper 001 Sec. VII, Table I): a capsule-chain rope with a loose overhand knot;
# the teacher grasps both ends (position-driven) and pulls (force-driven). Demos on 130 cm by default.
# Every parameter is documented (with its unit and source) in lfd/sim/rope.py.
defaults:
  - rope_schema
  - _self_

name: rope
n_demos: 5               # the paper records 5 demonstrations per stage
stage: null              # null = the task's first stage
params:
  length_m: 1.3
  segment_m: 0.02
  radius_m: 0.005
  line_density_kg_m: 0.2
  friction: 0.5
  lin_damping: 0.4
  ang_damping: 0.4
  joint_max_force_N: 10000.0
  dt_s: 0.001
  substeps: 4
  solver_iterations: 20
  gripper_mass_kg: 6.5
  max_force_N: 50.0
  grip_force_limit_N: 42.0
  max_stretch_ratio: 1.2
  knot_scale_m: 0.03
  knot_height_m: 0.012
  layout_length_m: 1.3
  settle_s: 0.5
  mode: "panda"               # or "floating": task-space floating grippers with the Panda's Cartesian inertia
  camera_height_m: 1.0
  image_width: 320
  image_height: 240
  reach_s: 1.0
  tighten_s: 2.5
  hold_s: 0.3
  pull_Kp_N_m: 40.0          # across the pull
  pull_axis_Kp_N_m: 0.0      # along the pull: none (the hands go until the knot jams)
  pull_force_N: 5.0
  pull_distance_m: 0.25
  lift_m: 0.03
  grasp_clearance_m: 0.012    # fingertip centre at the grasp: the pads (8 mm below it) 4 mm above the table
  speed_jitter: 0.15
  force_jitter: 0.15
  stop_jitter: 0.15          # where a person's pull aims, relative
  noise_m: 0.004
  record_dt_s: 0.01
  settle_after_s: 0.5        # every plan holds its last setpoint this long before the outcome (lfd.sim.params.COMMON)
