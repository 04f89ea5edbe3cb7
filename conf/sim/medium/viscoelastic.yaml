# A smooth visco-elastic (Kelvin-Voigt) medium, a soft silicone gel: the clay's
# yield switch and Coulomb terms replaced by a linear spring, the clay's
# viscosity kept (lfd.sim.sculpt.device.ViscoelasticParams; physics and sources in the
# module docstring). At a fixed depth the force is linear in the speed.
defaults:
  - viscoelastic_schema
  - _self_

name: viscoelastic
w: 0.010          # m, blade width (the clay's tool)
e: 0.002          # m, blade-edge thickness
E: 3.0e4          # Pa, Young's modulus of a soft silicone gel (Ecoflex 00-10..00-30: ~30-70 kPa)
nu: 0.5           # incompressible
mu: 1.0e3         # Pa s, viscosity of the sheared layer (the clay's mu_p)
delta: 1.0e-3     # m, sheared boundary layer (the clay's)
