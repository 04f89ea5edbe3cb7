# Sculpting demonstrations (paper 000, Sec. IV-A): insert the tool normally to a
# depth, then engrave a fixed parallel length. One list entry per demonstration;
# deeper is slower (the paper: "demonstrations require longer time when we push
# harder into the object"). Demo 3 is the deepest, so 0.8 x its depth is an
# interpolation and 1.2 x an extrapolation (Tables II/III).
defaults:
  - sculpt_schema
  - _self_

name: sculpt
depths_m: [0.008, 0.012, 0.016]
insertion_speeds_m_s: [0.005, 0.004, 0.003]
parallel_speeds_m_s: [0.012, 0.010, 0.008]
parallel_length_m: 0.03

demonstrator:            # lfd.sim.sculpt.teacher: human-like feedback with delay and motor noise
  reaction_delay_s: 0.12
  kp_N_m: 2000.0
  kd_Ns_m: 400.0
  ki_N_ms: 2000.0
  motor_noise_N: 0.02
  motor_noise_rel: 0.02
  motor_noise_cutoff_Hz: 8.0
  speed_jitter: 0.05
  depth_jitter: 0.02
  dwell_s: 0.4

sensors:                 # what the real device records
  encoder_resolution_m: 1.0e-6
  force_noise_N: 0.01
  force_resolution_N: 1.0e-3
  filter_cutoff_Hz: 20.0
