# Rope around a pipe (paper 001 Fig. 6): wrap the rope round a fixed pipe and pull it taut.
# Every parameter is documented (with its unit and source) in lfd/sim/pipe.py.
defaults:
  - pipe_schema
  - _self_

name: pipe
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
  settle_s: 0.5
  mode: "panda"               # or "floating": task-space floating grippers with the Panda's Cartesian inertia
  camera_height_m: 1.0
  image_width: 320
  image_height: 240
  pipe_radius_m: 0.02
  pipe_height_m: 0.12
  pipe_length_m: 0.4
  wrap_radius_m: 0.1
  wrap_pitch_m: 0.03
  leg_angle_rad: 0.5236       # 30 deg: each leg from +x, apart in y, so two Franka Hands can hold the ends
  reach_s: 1.0
  tighten_s: 2.5
  hold_s: 0.3
  pull_Kp_N_m: 40.0          # across the pull
  pull_axis_Kp_N_m: 0.0      # along the pull: none (the hands go until the knot jams)
  pull_force_N: 5.0
  pull_distance_m: 0.35
  lift_m: 0.1
  grasp_clearance_m: 0.012    # fingertip centre at the grasp: the pads (8 mm below it) 4 mm above the table
  speed_jitter: 0.15
  force_jitter: 0.15
  stop_jitter: 0.15          # where a person's pull aims, relative
  noise_m: 0.004
  record_dt_s: 0.01
  settle_after_s: 0.5        # every plan holds its last setpoint this long before the outcome (lfd.sim.params.COMMON)
