# A variable-impedance baseline of another group (beyond paper 001): stiffness from the
# demonstrations' variability by Gaussian mixture regression (Calinon, Sardellitti & Caldwell,
# IROS 2010; Kormushev, Calinon & Caldwell, Advanced Robotics 2011): a mixture over (t, pose, force)
# per arm of the same warped, aligned demos ours uses; the GMR mean path and mean force; the
# inverse of the positional covariance mapped into [gmr_K_min_N_m, default_Kp_N_m], damping
# critical for the arm's mass (lfd/gmr_impedance.py). The number of components is chosen on the
# training demos by leaving one demo out (gmr_selection: lodo): the larger of the one-SE choices by the
# held-out poses' likelihood and by their distance from the mean path, up to gmr_max_components.
defaults:
  - method_schema
  - _self_

name: gmr
variant: method=gmr
params:
  default_Kp_N_m: ${oc.select:task.params.default_Kp_N_m,${robot_default_gain:Kp_N_m}}     # K_max: the robot's default stiffness (lfd/sim/params.py)
  default_Kv_N_s_m: ${oc.select:task.params.default_Kv_N_s_m,${robot_default_gain:Kv_N_s_m}}
  gmr_K_min_N_m: 0.0          # stiffness of the least precise direction; 0 as ours' floor (gains clipped at 0)
  gmr_mass_kg: ${oc.select:task.params.gripper_mass_kg,6.5}          # critical damping for the Panda's Cartesian mass
  gmr_min_std_m: 1.0e-4       # spread floor: the Panda's pose repeatability, +-0.1 mm (datasheet, ISO 9283)
  gmr_max_components: 64      # components tried per arm: 1, 2, 3, 4, 6, 8, 12, ... 64
  gmr_selection: lodo         # leave one demo out (or bic)
  gmr_fit_steps: 200          # time steps per demo given to EM
  gmr_seed: 0
