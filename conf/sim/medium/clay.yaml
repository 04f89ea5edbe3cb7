# Plasticine: a visco-plastic (Bingham-like) clay with a yield switch and
# Coulomb friction (lfd.sim.sculpt.device.MediumParams; each constant's source is in
# the module docstring). The default medium: its results keep the paths
# without a medium= part.
defaults:
  - clay_schema
  - _self_

name: clay
w: 0.010          # m, blade width
e: 0.002          # m, blade-edge thickness
p_y: 1.0e5        # Pa, indentation pressure (~3x yield stress, Tabor)
tau_y: 1.5e4      # Pa, shear yield stress of modelling clay
tau_w: 2.0e3      # Pa, adhesive shear at the blade faces
mu_p: 1.0e3       # Pa s, Bingham plastic viscosity
delta: 1.0e-3     # m, sheared boundary layer
mu_c: 0.3         # plastic-on-clay friction coefficient
rho: 1.8e3        # kg/m^3
l_c: 0.01         # m, chip carried ahead of the blade
v_0: 1.0e-3       # m/s, regularisation speed of the yield switch
