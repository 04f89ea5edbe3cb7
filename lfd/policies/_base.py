"""Shared input validation for the force policies (scikit-learn conventions)."""

from __future__ import annotations

import numpy as np
from sklearn.utils.validation import check_array, check_is_fitted, check_X_y

__all__ = ["validate_fit_data", "validate_predict_data"]


def validate_fit_data(estimator, X, y, *, multi_output: bool = True):
    """Validate training data: finite, 2-D ``X`` (n, d), 1-D or 2-D ``y``.

    Sets ``n_features_in_``. Raises ``ValueError`` naming the argument.
    """
    X, y = check_X_y(
        X, y, dtype=np.float64, multi_output=multi_output, y_numeric=True, ensure_all_finite=True
    )
    estimator.n_features_in_ = X.shape[1]
    return X, y


def validate_predict_data(estimator, X, attributes=None):
    """Validate query data against the fitted estimator (finite, right width)."""
    check_is_fitted(estimator, attributes)
    X = check_array(X, dtype=np.float64, ensure_all_finite=True)
    if X.shape[1] != estimator.n_features_in_:
        raise ValueError(
            f"X has {X.shape[1]} features, but {type(estimator).__name__} is expecting "
            f"{estimator.n_features_in_} features as input; pass the same policy inputs "
            "used in fit (e.g. s_n = [x, xd, xdd] or s_p = [x_p, xd_p, xdd_p, x_n, xd_n])"
        )
    return X
