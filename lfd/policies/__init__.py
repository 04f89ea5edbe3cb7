"""Force policies with the scikit-learn estimator API.

* :class:`LR` -- linear regression (paper 000, eqs. 4-7).
"""

from .lr import LR

__all__ = ["LR"]
