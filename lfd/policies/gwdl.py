"""Generalization by weight-differential learning (GWDL), paper 000 Sec. III-B.

The policy of eq. (7) is expanded around the nearest point of the average
demonstrated plan with learned "weight differentials" (eqs. 8-14).
"""

from __future__ import annotations

from numbers import Integral, Real

import numpy as np
from scipy.spatial import cKDTree
from sklearn.base import BaseEstimator, RegressorMixin, _fit_context
from sklearn.utils._param_validation import Interval

from ._base import validate_fit_data, validate_predict_data
from .lr import LR

__all__ = ["GWDL"]


class GWDL(RegressorMixin, BaseEstimator):
    """GWDL force policy of order ``R`` (paper 000, eqs. 7-14), read literally.

    ``fit(X, y, groups)`` takes ``K >= 2`` time-aligned demonstrations of
    equal length ``N`` (rows of demo ``k`` are those with ``groups == k``, in
    time order):

    * ``w``: linear regression with intercept on all rows (eq. 7).
    * For ``r = 1..R``: the dataset ``D_r`` holds, for every *ordered* pair of
      different demos ``k1 != k2`` and every step ``i``, the element-wise
      r-th powers ``(s_i^(k1) - s_i^(k2))^r`` (inputs) and
      ``(f_i^(k1) - f_i^(k2))^r`` (targets) (eqs. 8-9). Linear regression
      (with intercept by default, as the paper applies "Linear Regression"
      of Sec. III-A) on ``D_r`` gives ``Delta w_r`` (D+1 entries, intercept
      last).
    * ``s^av_i``: mean over demos at each step (eq. 10).

    ``predict(S')`` finds for each query row its nearest point of ``s^av``
    (eqs. 11-12, Euclidean distance, KD-tree) and evaluates eq. (14)::

        f' = w^T [s_min 1] + sum_r Delta w_r^T h_r([s' 1] - [s_min 1])

    with ``h_r`` the element-wise r-th power (eq. 13). The last component of
    ``[s' 1] - [s_min 1]`` is 0 and ``0^r = 0``, so **the intercept of
    Delta w_r multiplies zero and never enters a prediction**; it only
    absorbs the mean of the r-th power force differences while fitting
    (for odd r the ordered pairs make ``D_r`` symmetric and that mean is 0;
    for even r it is not, and fitting it changes the slopes).

    Parameters
    ----------
    order : int >= 1, default=1
        Number ``R`` of difference terms in eq. (14).
    standardize_distance : bool, default=False
        Variant: measure the eq. (12) distance in inputs divided by their
        training standard deviation instead of plain Euclidean distance
        (mixes positions, velocities, accelerations on a common scale).
    diff_intercept : bool, default=True
        Fit ``Delta w_r`` with an intercept (the paper read literally).
        ``False`` is the variant of a regression through the origin.
    ridge : float >= 0, default=0.0
        Optional ridge term passed to :class:`LR` for all regressions.

    Attributes
    ----------
    w_ : ndarray, shape (n_features + 1,) or (n_features + 1, n_outputs)
        eq. (7), intercept last.
    dw_ : ndarray, shape (order, n_features + 1[, n_outputs])
        ``Delta w_r`` for r = 1..R, intercept last.
    s_av_ : ndarray, shape (N, n_features)
        Average plan, eq. (10).
    n_demos_ : int
    n_steps_ : int
    n_features_in_ : int
    """

    _parameter_constraints: dict = {
        "order": [Interval(Integral, 1, None, closed="left")],
        "standardize_distance": ["boolean"],
        "diff_intercept": ["boolean"],
        "ridge": [Interval(Real, 0, np.inf, closed="left")],
    }

    def __init__(self, order=1, standardize_distance=False, diff_intercept=True, ridge=0.0):
        self.order = order
        self.standardize_distance = standardize_distance
        self.diff_intercept = diff_intercept
        self.ridge = ridge

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y, groups=None):
        """Fit from K time-aligned demos of equal length.

        Parameters
        ----------
        X : array-like, shape (K * N, n_features)
            Policy inputs ``s`` of all demos.
        y : array-like, shape (K * N,) or (K * N, n_outputs)
            Forces in N.
        groups : array-like, shape (K * N,)
            Demo index of each row (any hashable labels); rows of one demo
            must be in time order.
        """
        if isinstance(self.order, bool):  # an Integral to the constraints, but not a count
            raise ValueError(f"order must be an integer >= 1, got {self.order!r}")
        if groups is None:
            raise ValueError(
                "groups is required: pass the demo index of every row, e.g. GWDL(order=2).fit(X, y, groups=demo_index)"
            )
        X, y = validate_fit_data(self, X, y)
        groups = np.asarray(groups)
        if groups.shape != (X.shape[0],):
            raise ValueError(f"groups must have shape ({X.shape[0]},) (one demo index per row), got {groups.shape}")
        labels, inverse, counts = np.unique(groups, return_inverse=True, return_counts=True)
        if len(labels) < 2:
            raise ValueError(
                f"GWDL needs at least 2 demonstrations (eqs. 8-9 use differences between demos), got {len(labels)}"
            )
        if np.any(counts != counts[0]):
            raise ValueError(
                "GWDL needs time-aligned demos of equal length; got lengths "
                f"{dict(zip(labels.tolist(), counts.tolist()))} (align them with DTW first)"
            )
        K, N = len(labels), int(counts[0])
        single = y.ndim == 1
        Y = y.reshape(len(y), -1)
        # S[k, i] = s_i^(k), F[k, i] = f_i^(k); stable order keeps time order
        order_idx = np.argsort(inverse, kind="stable")
        S = X[order_idx].reshape(K, N, -1)
        F = Y[order_idx].reshape(K, N, -1)

        lr = LR(fit_intercept=True, ridge=self.ridge).fit(X, Y)  # eq. (7)
        w = lr.w_
        k1, k2 = np.array([(a, b) for a in range(K) for b in range(K) if a != b]).T
        dS = (S[k1] - S[k2]).reshape(-1, S.shape[2])  # rows of D_r, eqs. (8)-(9)
        dF = (F[k1] - F[k2]).reshape(-1, F.shape[2])
        dws = []
        for r in range(1, self.order + 1):
            lr_r = LR(fit_intercept=self.diff_intercept, ridge=self.ridge).fit(dS**r, dF**r)
            dw = lr_r.w_ if self.diff_intercept else np.vstack([lr_r.w_, np.zeros((1, Y.shape[1]))])
            dws.append(dw)
        self.s_av_ = S.mean(axis=0)  # eq. (10)
        std = X.std(axis=0)
        self._scale = np.where(std > 0, std, 1.0) if self.standardize_distance else np.ones(X.shape[1])
        self._tree = cKDTree(self.s_av_ / self._scale)  # for eq. (12)
        self._single = single
        self.w_ = w[:, 0] if single else w
        self.dw_ = np.stack(dws)[:, :, 0] if single else np.stack(dws)
        self.n_demos_, self.n_steps_ = K, N
        return self

    def nearest_average_point(self, X):
        """Index into ``s_av_`` of the nearest average-plan point of each row (eq. 12)."""
        X = validate_predict_data(self, X, ["w_"])
        _, idx = self._tree.query(X / self._scale)
        return idx

    def predict(self, X):
        """Generalised forces f' of eq. (14), shape (n_samples,) or (n_samples, n_outputs)."""
        X = validate_predict_data(self, X, ["w_"])
        _, idx = self._tree.query(X / self._scale)  # eqs. (11)-(12)
        s_min = self.s_av_[idx]
        ones = np.ones((len(X), 1))
        w = self.w_.reshape(self.w_.shape[0], -1)
        dw = self.dw_.reshape(self.dw_.shape[0], self.dw_.shape[1], -1)
        f = np.hstack([s_min, ones]) @ w  # w^T s~_min
        diff = np.hstack([X - s_min, np.zeros((len(X), 1))])  # s~' - s~_min, last entry 0
        for r in range(1, dw.shape[0] + 1):
            f += (diff**r) @ dw[r - 1]  # Delta w_r^T h_r(.), eqs. (13)-(14)
        return f[:, 0] if self._single else f

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags
