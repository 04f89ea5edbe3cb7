"""Shared input validation for the force policies: scikit-learn's ``validate_data``.

Hyper-parameters are checked by scikit-learn's parameter constraints (each estimator's
``_parameter_constraints``, enforced by ``sklearn.base._fit_context`` on ``fit``); data by
:func:`sklearn.utils.validation.validate_data` (``reset=True`` in ``fit``, ``reset=False``
when predicting). The only addition is a hint on wrong-width queries.
"""

from __future__ import annotations

import numpy as np
from sklearn.utils.validation import check_is_fitted, validate_data

__all__ = ["validate_fit_data", "validate_predict_data"]


def validate_fit_data(estimator, X, y, *, reset: bool = True):
    """Training data: finite, 2-D ``X`` (n, d) of float64, numeric 1-D or 2-D ``y``.

    Sets ``n_features_in_`` (``reset=True``) or checks ``X`` against it (``reset=False``,
    e.g. a later :meth:`partial_fit`). Raises ``ValueError`` naming the argument.
    """
    return validate_data(
        estimator,
        X,
        y,
        reset=reset,
        dtype=np.float64,
        multi_output=True,
        y_numeric=True,
        ensure_all_finite=True,
    )


def validate_predict_data(estimator, X, attributes=None):
    """Query data against the fitted estimator (finite, the width seen in ``fit``)."""
    check_is_fitted(estimator, attributes)
    _width_hint(estimator, X)
    return validate_data(estimator, X, reset=False, dtype=np.float64, ensure_all_finite=True)


def _width_hint(est, X):
    """Wrong-width queries get scikit-learn's wording plus what the policy inputs are."""
    a = X if hasattr(X, "shape") else np.asarray(X)
    if getattr(a, "ndim", 0) == 2 and a.shape[1] != est.n_features_in_:
        raise ValueError(
            f"X has {a.shape[1]} features, but {type(est).__name__} is expecting "
            f"{est.n_features_in_} features as input; pass the same policy inputs "
            "used in fit (e.g. s_n = [x, xd, xdd] or s_p = [x_p, xd_p, xdd_p, x_n, xd_n])"
        )
