"""Force policies with the scikit-learn estimator API.

* :class:`LR` -- linear regression (paper 000, eqs. 4-7).
* :class:`LWR` -- memory-based locally weighted (linear) regression.
* :class:`LWPR` -- locally weighted projection regression, as the LWPR C
  library 1.2.x implements it (incremental, ``partial_fit``).
* :class:`GWDL` -- generalization by weight-differential learning
  (paper 000, eqs. 7-14); ``fit(X, y, groups=demo_index)``.
"""

from .gwdl import GWDL
from .lr import LR
from .lwpr import LWPR
from .lwr import LWR

__all__ = ["LR", "LWR", "LWPR", "GWDL"]
