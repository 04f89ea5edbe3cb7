"""Linear-regression force policy (paper 000, Sec. III-A, eqs. 4-7)."""

from __future__ import annotations

from numbers import Real

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin, _fit_context
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import _check_sample_weight

from ._base import validate_fit_data, validate_predict_data

__all__ = ["LR"]


class LR(RegressorMixin, BaseEstimator):
    """Force policy ``f = w^T [s 1]`` fitted by least squares.

    Minimises ``R = sum_i (f_i - w^T phi(s_i))^2`` (eqs. 4-5) with the basis
    ``phi(s) = [s 1]^T``; the normal equations (eq. 6) give
    ``w = H^{-1} w_1`` with ``H = sum phi phi^T`` and ``w_1 = sum f phi``
    (eq. 7). We solve them with an SVD-based least-squares solver
    (``numpy.linalg.lstsq``), which returns the same ``w`` when ``H`` is
    invertible and the minimum-norm solution when it is not.

    Parameters
    ----------
    fit_intercept : bool, default=True
        Include the constant basis function (the ``1`` in ``phi``).
    ridge : float, default=0.0
        Optional Tikhonov term ``ridge * ||w||^2`` (the intercept is not
        penalised). The paper uses none.

    Attributes
    ----------
    w_ : ndarray, shape (n_features + 1,) or (n_features + 1, n_outputs)
        Parameter vector of eq. (7), intercept last (``phi = [s 1]``).
    coef_ : ndarray, shape (n_features,) or (n_outputs, n_features)
        Slopes (scikit-learn convention).
    intercept_ : float or ndarray, shape (n_outputs,)
    n_features_in_ : int
    """

    _parameter_constraints: dict = {
        "fit_intercept": ["boolean"],
        "ridge": [Interval(Real, 0, np.inf, closed="left")],
    }

    def __init__(self, fit_intercept: bool = True, ridge: float = 0.0):
        self.fit_intercept = fit_intercept
        self.ridge = ridge

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y, sample_weight=None):
        """Fit the policy.

        Parameters
        ----------
        X : array-like, shape (n_samples, n_features)
            Policy inputs ``s`` (SI units).
        y : array-like, shape (n_samples,) or (n_samples, n_outputs)
            Forces in N.
        sample_weight : array-like, shape (n_samples,), optional
            Non-negative weights (weighted least squares).
        """
        X, y = validate_fit_data(self, X, y)
        Phi = self._design(X)
        if sample_weight is not None:
            # finite, non-negative, shape (n_samples,), not all zero
            sw = _check_sample_weight(sample_weight, X, dtype=np.float64, ensure_non_negative=True)
            r = np.sqrt(sw)
            A, b = Phi * r[:, None], (y * r) if y.ndim == 1 else y * r[:, None]
        else:
            A, b = Phi, y
        if self.ridge > 0:
            reg = np.sqrt(self.ridge) * np.eye(Phi.shape[1])
            if self.fit_intercept:
                reg[-1, -1] = 0.0
            A = np.vstack([A, reg])
            b = np.concatenate([b, np.zeros((Phi.shape[1],) + b.shape[1:])])
        w, *_ = np.linalg.lstsq(A, b, rcond=None)  # eq. (7)
        self.w_ = w
        if self.fit_intercept:
            self.coef_ = w[:-1].T
            self.intercept_ = w[-1]
        else:
            self.coef_ = w.T
            self.intercept_ = 0.0 if w.ndim == 1 else np.zeros(w.shape[1])
        return self

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    def predict(self, X):
        """Predict forces, shape (n_samples,) or (n_samples, n_outputs), in N."""
        X = validate_predict_data(self, X, ["w_"])
        return self._design(X) @ self.w_

    def _design(self, X):
        if self.fit_intercept:
            return np.hstack([X, np.ones((X.shape[0], 1))])
        return X
