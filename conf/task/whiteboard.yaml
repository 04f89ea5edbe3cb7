# Whiteboard erasing (paper 001 Fig. 7): an eraser pressed onto a board with seeded ink marks.
# Every parameter is documented (with its unit and source) in lfd/sim/whiteboard.py.
defaults:
  - whiteboard_schema
  - _self_

name: whiteboard
n_demos: 5               # the paper records 5 demonstrations per stage
stage: null              # null = the task's first stage
params:
  board_size_m: [0.7, 0.5]
  ink_region_m: [0.36, 0.24]
  ink_cell_m: 0.005
  stroke_width_m: 0.01
  n_strokes: 4
  eraser_size_m: [0.05, 0.12, 0.03]
  eraser_mass_kg: 0.1
  gripper_mass_kg: 6.5
  max_force_N: 50.0
  grip_force_limit_N: 42.0
  friction: 0.4
  k_wear: 0.03
  wear_threshold_N: 2.0
  wear_every: 5
  dt_s: 0.001
  solver_iterations: 20
  mode: "panda"               # or "floating": a floating gripper holding the eraser
  reach_s: 1.0
  pass_speed_m_s: 0.15
  pass_overlap: 0.25
  margin_m: 0.02
  z_Kp_N_m: 100.0
  press_force_N: 6.0
  lift_s: 0.4
  speed_jitter: 0.15
  force_jitter: 0.15
  noise_m: 0.003
  offset_m: 0.005
  record_dt_s: 0.01
  settle_after_s: 0.5        # every plan holds its last setpoint this long before the outcome (lfd.sim.params.COMMON)
