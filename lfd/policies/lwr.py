"""Memory-based locally weighted regression (LWR) force policy.

Atkeson, Moore & Schaal (1997), *Locally weighted learning*; the paper (000,
Sec. IV-D) uses LWR as a baseline. For each query ``q`` a linear model with
intercept is fitted by weighted least squares to all training rows, with
Gaussian weights ``w_i = exp(-1/2 sum_d ((x_id - q_d) / h_d)^2)``, and
evaluated at ``q``.
"""

from __future__ import annotations

from numbers import Integral, Real

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin, _fit_context
from sklearn.utils._param_validation import Interval

from ._base import validate_fit_data, validate_predict_data

__all__ = ["LWR"]


class LWR(RegressorMixin, BaseEstimator):
    """Locally weighted (linear) regression with a Gaussian kernel.

    Parameters
    ----------
    bandwidth : float or array-like, shape (n_features,), default=0.5
        Kernel width per input dimension *relative to that input's standard
        deviation* in the training data: ``h_d = bandwidth_d * std_d``
        (``std_d = 1`` for constant inputs). As the bandwidth grows the
        weights become uniform and LWR becomes global linear regression
        (:class:`LR`).
    ridge : float >= 0, default=1e-8
        Tikhonov term on the local slopes, in units of the standardised
        inputs and relative to the total weight of the query
        (``ridge * sum_i w_i``), so that it neither depends on the input
        scale nor on the bandwidth. The intercept is not penalised.
    chunk_size : int, default=512
        Queries processed together (memory ``~ 8 * chunk_size * n_train``
        bytes for the weights).

    Attributes
    ----------
    X_, y_ : training data (standardised ``X_``), kept for prediction
    h_ : ndarray, shape (n_features,)
        Kernel widths in input units.
    n_features_in_ : int

    Notes
    -----
    Weights are computed relative to the largest weight of each query
    (``exp(l_i - max_i l_i)``), which leaves the fit unchanged but keeps a
    query far from every training row well defined: it then gets the local
    model of its nearest rows instead of NaN.
    """

    _parameter_constraints: dict = {
        "bandwidth": [Interval(Real, 0, np.inf, closed="neither"), "array-like"],
        "ridge": [Interval(Real, 0, np.inf, closed="left")],
        "chunk_size": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(self, bandwidth=0.5, ridge=1e-8, chunk_size=512):
        self.bandwidth = bandwidth
        self.ridge = ridge
        self.chunk_size = chunk_size

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y):
        """Store the training data.

        Parameters
        ----------
        X : array-like, shape (n_samples, n_features)
            Policy inputs ``s`` (SI units).
        y : array-like, shape (n_samples,) or (n_samples, n_outputs)
            Forces in N.
        """
        X, y = validate_fit_data(self, X, y)
        d = X.shape[1]
        bw = np.asarray(self.bandwidth, dtype=float)
        if bw.ndim == 0:
            bw = np.full(d, float(bw))
        if bw.shape != (d,) or not np.all(np.isfinite(bw)) or np.any(bw <= 0):
            # a vector bandwidth's length and entries depend on the data (the scalar case
            # is covered by the parameter constraints)
            raise ValueError(
                f"bandwidth must be a positive finite scalar or a vector of length {d}, got {self.bandwidth!r}"
            )
        self._mean = X.mean(axis=0)
        std = X.std(axis=0)
        self._std = np.where(std > 0, std, 1.0)
        self.h_ = bw * self._std
        self._single = y.ndim == 1
        self.X_ = (X - self._mean) / self._std  # standardised inputs
        self.y_ = y.reshape(len(y), -1).copy()
        self._bw = bw
        # products needed for the weighted moments, one matmul per chunk
        Z, Y = self.X_, self.y_
        n = len(Z)
        self._feats = np.hstack(
            [
                np.ones((n, 1)),
                Z,
                (Z[:, :, None] * Z[:, None, :]).reshape(n, -1),
                Y,
                (Z[:, :, None] * Y[:, None, :]).reshape(n, -1),
            ]
        )
        U = Z / bw
        self._U = U
        self._U2h = 0.5 * np.einsum("ij,ij->i", U, U)
        return self

    def predict(self, X):
        """Predict forces, shape (n_samples,) or (n_samples, n_outputs), in N."""
        X = validate_predict_data(self, X, ["X_"])
        Q = (X - self._mean) / self._std
        d, m = Q.shape[1], self.y_.shape[1]
        out = np.empty((len(Q), m))
        for a in range(0, len(Q), self.chunk_size):
            out[a : a + self.chunk_size] = self._predict_chunk(Q[a : a + self.chunk_size], d, m)
        return out[:, 0] if self._single else out

    def _predict_chunk(self, Q, d, m):
        Uq = Q / self._bw
        # log-weights -1/2 |u_q - u_i|^2 = u_q.u_i - |u_i|^2/2 - |u_q|^2/2, shifted so
        # that the largest weight of each query is 1 (the |u_q|^2 term cancels in the shift)
        L = Uq @ self._U.T
        L -= self._U2h[None, :]
        L -= L.max(axis=1, keepdims=True)
        np.exp(L, out=L)
        S = L @ self._feats  # weighted sums of 1, z, z z^T, y, z y^T
        s0 = S[:, 0]
        o = 1
        mz = S[:, o : o + d] / s0[:, None]
        o += d
        szz = S[:, o : o + d * d].reshape(-1, d, d) / s0[:, None, None]
        o += d * d
        my = S[:, o : o + m] / s0[:, None]
        o += m
        szy = S[:, o : o + d * m].reshape(-1, d, m) / s0[:, None, None]
        # weighted covariances; the local model is y = my + b^T (z - mz)
        czz = szz - mz[:, :, None] * mz[:, None, :]
        czy = szy - mz[:, :, None] * my[:, None, :]
        czz += (self.ridge + 1e-12) * np.eye(d)
        beta = np.linalg.solve(czz, czy)  # (q, d, m)
        return my + np.einsum("qd,qdm->qm", Q - mz, beta)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags
