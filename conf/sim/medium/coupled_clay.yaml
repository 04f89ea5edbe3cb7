# The clay plus the thrust of orthogonal cutting (Merchant): while engraving,
# the chip pushes the tool up, so the normal resistance depends on the parallel
# motion (lfd.sim.sculpt.device.CoupledClayParams; physics in the module docstring).
# The clay's constants repeat sim/medium/clay.yaml (tests/test_sculpt_media.py
# checks that they agree), so the two media differ in the thrust only.
defaults:
  - coupled_clay_schema
  - _self_

name: coupled_clay
w: 0.010
e: 0.002
p_y: 1.0e5
tau_y: 1.5e4
tau_w: 2.0e3
mu_p: 1.0e3
delta: 1.0e-3
mu_c: 0.3         # also the rake-face friction: friction angle atan(0.3) = 16.7 deg
rho: 1.8e3
l_c: 0.01
v_0: 1.0e-3
rake_deg: 0.0     # blade perpendicular to the surface, as the device holds it
