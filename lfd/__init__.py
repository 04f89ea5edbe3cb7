"""lfd: learning force-based manipulation from demonstrations.

A reproducible workflow that reproduces two papers in simulation:

* Koropouli, Hirche, Lee -- *Learning and generalizing force control policies
  for sculpting* (LR, LWR, LWPR and GWDL force policies on a 2-DOF admittance
  device in plasticine);
* Lee, Lu, Gupta, Levine, Abbeel -- *Learning force-based manipulation of
  deformable objects from multiple demonstrations* (TPS-RPM warping of poses
  and forces, DTW, inverse-Wishart variable-impedance gains).

The algorithm sub-packages (:mod:`lfd.align`, :mod:`lfd.policies`,
:mod:`lfd.registration`, :mod:`lfd.impedance`, :mod:`lfd.data`) depend on
numpy/scipy (and open3d for point clouds) only.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
