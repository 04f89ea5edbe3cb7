"""Locally weighted projection regression (LWPR), as the LWPR C library 1.2.x does it.

Vijayakumar, D'Souza & Schaal (2005), *Incremental online learning in high
dimensions*; library by Klanke & Vijayakumar. The update rules, constants and
defaults follow ``lwpr_aux.c`` / ``lwpr_init_model`` as documented in
``shared/reference/lwpr_library_notes.md``; the numerical core is in
:mod:`lfd.policies._lwpr_kernels` (numba).
"""

from __future__ import annotations

from numbers import Integral, Real

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin, _fit_context
from sklearn.utils._param_validation import Interval, StrOptions, validate_params

from . import _lwpr_kernels as K
from ._base import validate_fit_data, validate_predict_data

__all__ = ["LWPR"]

_KERNELS = {"gaussian": K.GAUSSIAN, "bisquare": K.BISQUARE}


class LWPR(RegressorMixin, BaseEstimator):
    """Incremental LWPR regressor with the LWPR C library's parameters.

    Each output dimension has its own, independent set of receptive fields
    (RFs), as in the library. An RF holds a centre ``c``, a distance metric
    ``D = M^T M`` (Gaussian or BiSquare kernel of ``q = (x-c)^T D (x-c)``) and
    a local PLS regression on incremental statistics with forgetting. An
    update (:meth:`partial_fit`, one row at a time, in order):

    1. updates every RF with activation ``w > 0.001`` (means, PLS, and, if
       ``update_D``, a leave-one-out gradient step on ``M`` with the penalty
       ``penalty/N * sum D^2``; ``meta`` adds incremental delta-bar-delta on
       the learning rates ``alpha``);
    2. adds an RF at ``x`` if no RF has ``w > w_gen`` (copying the metric of
       the most active RF if it is trustworthy and ``w > 0.1 w_gen``);
       otherwise, if the second most active RF has ``w > w_prune``, removes
       the one of the two with the smaller ``trace(D)`` (the library's rule).

    Parameters
    ----------
    init_D : float or array-like, shape (n_features, n_features), default=25
        Initial distance metric of new RFs (in normalised input units); a
        scalar means ``init_D * I``. Must be symmetric positive definite.
    init_alpha : float or array-like, shape (n_features, n_features), default=50
        Initial learning rates of the metric update. A scalar fills *every*
        element, as the library's ``lwpr_set_init_alpha`` does (this matters
        for the off-diagonal elements when ``diag_only=False``).
    w_gen : float in (0, 1), default=0.1
        Create an RF when no activation exceeds this.
    w_prune : float in (0, 1], default=1.0
        Prune when two RFs are both activated above this (never, with a
        Gaussian kernel and the default 1.0).
    diag_only : bool, default=True
        Learn only the diagonal of ``M`` (and ``D``).
    meta : bool, default=False
        Meta-learn the learning rates (incremental delta-bar-delta).
    meta_rate : float > 0, default=250
    penalty : float >= 0, default=1e-6
        Weight of the metric penalty (larger = wider RFs).
    init_lambda, tau_lambda, final_lambda : float in (0, 1], defaults 0.999, 0.9999, 0.99999
        Forgetting factor schedule ``lambda <- tau lambda + final (1 - tau)``.
    update_D : bool, default=True
        Adapt the distance metrics.
    kernel : {"gaussian", "bisquare"}, default="gaussian"
    add_threshold : float in (0, 1], default=0.5
        Add a PLS direction when the last one's error falls below this
        fraction of the previous one's.
    norm_in : float, array-like of shape (n_features,) or "auto", default=1
        Input normalisation: the RFs see ``x / norm_in``. ``"auto"``: the standard
        deviation of each input in the data of :meth:`fit` (of the first
        :meth:`partial_fit` call), 1 for a constant input.
    norm_out : float, array-like of shape (n_outputs,) or "auto", default=1
        Output normalisation: the RFs see ``y / norm_out``; ``"auto"`` as for ``norm_in``.
    init_S2 : float > 0, default=1e-10
        Initial ``SSs2`` of a PLS direction.
    n_epochs : int >= 1, default=20
        Passes over the data in :meth:`fit` (the library's examples use 20).
    shuffle : bool, default=True
        In :meth:`fit`, present each epoch in a fresh random order (as the
        library's example scripts do); ``False`` keeps the row order.
    cutoff : float >= 0, default=0.0
        Default activation cutoff of :meth:`predict` (the MEX/Python
        default; the library's 2-D examples use 0.001).
    random_state : int >= 0, numpy.random.Generator or None, default=0
        Seed of :meth:`fit`'s per-epoch permutations (``numpy.random.default_rng``); the
        config key is ``method.params.seed`` (:func:`lfd.experiments.sculpt.make_policy`).

    Attributes
    ----------
    n_receptive_fields_ : ndarray of int, shape (n_outputs,)
        Number of RFs per output dimension.
    n_pruned_ : ndarray of int, shape (n_outputs,)
    n_updates_ : int
        Rows seen by :meth:`partial_fit` since the last reset.
    train_prediction_ : ndarray, shape (n_rows,) or (n_rows, n_outputs)
        Predictions returned by the library's ``lwpr_update`` for the rows of
        the last :meth:`partial_fit` call (in-sample, post-update).
    norm_in_ : ndarray, shape (n_features,)
        The input normalisation in use (``norm_in`` resolved, e.g. ``"auto"``).
    norm_out_ : ndarray, shape (n_outputs,)
    n_features_in_ : int
    n_outputs_ : int

    Notes
    -----
    Differences from the C code, all without effect on the numbers: the
    library reads ``e_cv[-1]`` (out of bounds, unused) for 1-D inputs in the
    first updates, we do not; multi-output models are trained output by
    output instead of row by row (the outputs are independent).
    """

    _parameter_constraints: dict = {
        "init_D": [Interval(Real, 0, np.inf, closed="neither"), "array-like"],
        "init_alpha": [Interval(Real, 0, np.inf, closed="neither"), "array-like"],
        "w_gen": [Interval(Real, 0, 1, closed="neither")],
        "w_prune": [Interval(Real, 0, 1, closed="right")],
        "diag_only": ["boolean"],
        "meta": ["boolean"],
        "meta_rate": [Interval(Real, 0, np.inf, closed="neither")],
        "penalty": [Interval(Real, 0, np.inf, closed="left")],
        "init_lambda": [Interval(Real, 0, 1, closed="right")],
        "tau_lambda": [Interval(Real, 0, 1, closed="both")],
        "final_lambda": [Interval(Real, 0, 1, closed="right")],
        "update_D": ["boolean"],
        "kernel": [StrOptions(set(_KERNELS))],
        "add_threshold": [Interval(Real, 0, 1, closed="right")],
        "norm_in": [StrOptions({"auto"}), Interval(Real, 0, np.inf, closed="neither"), "array-like"],
        "norm_out": [StrOptions({"auto"}), Interval(Real, 0, np.inf, closed="neither"), "array-like"],
        "init_S2": [Interval(Real, 0, np.inf, closed="neither")],
        "n_epochs": [Interval(Integral, 1, None, closed="left")],
        "shuffle": ["boolean"],
        "cutoff": [Interval(Real, 0, np.inf, closed="left")],
        "random_state": [Interval(Integral, 0, None, closed="left"), np.random.Generator, None],
    }

    def __init__(
        self,
        init_D=25.0,
        init_alpha=50.0,
        w_gen=0.1,
        w_prune=1.0,
        diag_only=True,
        meta=False,
        meta_rate=250.0,
        penalty=1e-6,
        init_lambda=0.999,
        tau_lambda=0.9999,
        final_lambda=0.99999,
        update_D=True,
        kernel="gaussian",
        add_threshold=0.5,
        norm_in=1.0,
        norm_out=1.0,
        init_S2=1e-10,
        n_epochs=20,
        shuffle=True,
        cutoff=0.0,
        random_state=0,
    ):
        self.init_D = init_D
        self.init_alpha = init_alpha
        self.w_gen = w_gen
        self.w_prune = w_prune
        self.diag_only = diag_only
        self.meta = meta
        self.meta_rate = meta_rate
        self.penalty = penalty
        self.init_lambda = init_lambda
        self.tau_lambda = tau_lambda
        self.final_lambda = final_lambda
        self.update_D = update_D
        self.kernel = kernel
        self.add_threshold = add_threshold
        self.norm_in = norm_in
        self.norm_out = norm_out
        self.init_S2 = init_S2
        self.n_epochs = n_epochs
        self.shuffle = shuffle
        self.cutoff = cutoff
        self.random_state = random_state

    # ------------------------------------------------------------------ setup
    def _check_params(self, X, y):
        """Kernel parameters and the data-dependent checks (the parameter constraints, run
        by ``_fit_context``, cover every scalar); resolves ``norm_in/norm_out="auto"``
        on ``X`` (n, n_in) and ``y`` (n,) or (n, n_out)."""
        n_in, n_out = X.shape[1], (1 if y.ndim == 1 else y.shape[1])
        p = np.zeros(K.N_PARAMS)
        p[K.P_DIAG] = bool(self.diag_only)
        p[K.P_META] = bool(self.meta)
        p[K.P_META_RATE] = float(self.meta_rate)
        p[K.P_PENALTY] = float(self.penalty)
        p[K.P_WGEN] = float(self.w_gen)
        p[K.P_WPRUNE] = float(self.w_prune)
        p[K.P_INIT_LAMBDA] = float(self.init_lambda)
        p[K.P_TAU_LAMBDA] = float(self.tau_lambda)
        p[K.P_FINAL_LAMBDA] = float(self.final_lambda)
        p[K.P_INIT_S2] = float(self.init_S2)
        p[K.P_ADD_THRESHOLD] = float(self.add_threshold)
        p[K.P_KERNEL] = _KERNELS[self.kernel]
        p[K.P_UPDATE_D] = bool(self.update_D)

        D = self._matrix("init_D", self.init_D, n_in)
        if not np.allclose(D, D.T):
            raise ValueError("init_D must be symmetric")
        try:
            M = np.linalg.cholesky(D).T  # upper factor, D = M^T M
        except np.linalg.LinAlgError:
            raise ValueError(
                f"init_D must be positive definite (a scalar init_D must be > 0), got {self.init_D!r}"
            ) from None
        alpha = self._matrix("init_alpha", self.init_alpha, n_in, fill=True)
        if np.any(alpha <= 0):
            raise ValueError(f"init_alpha must be > 0, got {self.init_alpha!r}")
        norm_in = self._vector("norm_in", _auto_scale(self.norm_in, X), n_in)
        norm_out = self._vector("norm_out", _auto_scale(self.norm_out, y), n_out)
        return p, D, np.ascontiguousarray(M), alpha, norm_in, norm_out

    @staticmethod
    def _matrix(name, value, n, fill=False):
        a = np.asarray(value, dtype=float)
        if a.ndim == 0:
            a = np.full((n, n), float(a)) if fill else float(a) * np.eye(n)
        if a.shape != (n, n) or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be a finite scalar or an ({n}, {n}) matrix, got shape {a.shape}")
        return np.ascontiguousarray(a)

    @staticmethod
    def _vector(name, value, n):
        a = np.asarray(value, dtype=float)
        if a.ndim == 0:
            a = np.full(n, float(a))
        if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise ValueError(f"{name} must be a positive scalar or a vector of length {n}, got {value!r}")
        return a

    def _reset(self, X, y):
        n_in, n_out = X.shape[1], (1 if y.ndim == 1 else y.shape[1])
        (self._params, self._init_D, self._init_M, self._init_alpha, self._norm_in, self._norm_out) = (
            self._check_params(X, y)
        )
        self.norm_in_, self.norm_out_ = self._norm_in.copy(), self._norm_out.copy()
        self._state = []
        for _ in range(n_out):
            self._state.append(list(K.empty_state(n_in, 16)))
        self._n_rf = np.zeros((n_out, 1), dtype=np.int64)
        self._n_pruned = np.zeros((n_out, 1), dtype=np.int64)
        self.n_updates_ = 0
        self.__dict__.pop("train_prediction_", None)
        self.n_features_in_ = n_in
        self.n_outputs_ = n_out

    # --------------------------------------------------------------- learning
    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y):
        """Reset the model and train ``n_epochs`` passes over (X, y).

        Parameters
        ----------
        X : array-like, shape (n_samples, n_features)
        y : array-like, shape (n_samples,) or (n_samples, n_outputs)
        """
        X, y = validate_fit_data(self, X, y)
        self._single = y.ndim == 1
        Y = y.reshape(len(y), -1)
        self._reset(X, y)
        rng = np.random.default_rng(self.random_state)
        for _ in range(self.n_epochs):
            idx = rng.permutation(len(X)) if self.shuffle else np.arange(len(X))
            self._update(X[idx], Y[idx])
        return self

    @_fit_context(prefer_skip_nested_validation=True)
    def partial_fit(self, X, y):
        """Apply the library's ``lwpr_update`` to each row of (X, y), in order.

        The first call initialises the model (and resolves ``"auto"``
        normalisations on its rows); later calls continue training it and
        need the same number of features.
        """
        first = not hasattr(self, "_state")
        X, y = validate_fit_data(self, X, y, reset=first)
        Y = y.reshape(len(y), -1)
        if first:
            self._single = y.ndim == 1
            self._reset(X, y)
        elif Y.shape[1] != self.n_outputs_:
            raise ValueError(f"y has {Y.shape[1]} outputs, but the model has {self.n_outputs_}")
        yp = self._update(X, Y)
        self.train_prediction_ = yp[:, 0] if self._single else yp
        return self

    def _update(self, X, Y):
        Xn = np.ascontiguousarray(X / self._norm_in)
        yp = np.zeros(Y.shape)
        wmax = np.zeros(len(X))
        for d in range(Y.shape[1]):
            yn = np.ascontiguousarray(Y[:, d] / self._norm_out[d])
            ypd = np.zeros(len(X))
            st = self._state[d]
            t = 0
            while True:
                t = K.train(
                    st[0],
                    st[1],
                    st[2],
                    self._n_rf[d],
                    Xn,
                    yn,
                    t,
                    self._params,
                    self._init_D,
                    self._init_M,
                    self._init_alpha,
                    ypd,
                    wmax,
                    self._n_pruned[d],
                )
                if t >= len(X):
                    break
                st[0], st[1], st[2] = K.grow_state(st[0], st[1], st[2], 2 * st[0].shape[0])
            yp[:, d] = ypd * self._norm_out[d]
        self.n_updates_ += len(X)
        return yp

    # -------------------------------------------------------------- prediction
    @validate_params(
        {"X": ["array-like"], "cutoff": [Interval(Real, 0, np.inf, closed="left"), None], "return_conf": ["boolean"]},
        prefer_skip_nested_validation=True,
    )
    def predict(self, X, cutoff=None, return_conf=False):
        """Predict with the trustworthy RFs whose activation exceeds ``cutoff``.

        Parameters
        ----------
        X : array-like, shape (n_samples, n_features)
        cutoff : float, optional
            Activation threshold; defaults to the ``cutoff`` parameter.
        return_conf : bool, default=False
            Also return the library's confidence bound (``lwpr_predict``'s
            ``conf``; ``1e20`` where no RF qualifies).

        Returns
        -------
        y : ndarray, shape (n_samples,) or (n_samples, n_outputs)
            0 where no RF qualifies, as in the library.
        conf : ndarray, same shape as y (only if ``return_conf``)
        """
        X = validate_predict_data(self, X, ["_state"])
        cutoff = self.cutoff if cutoff is None else cutoff
        Xn = np.ascontiguousarray(X / self._norm_in)
        n = len(X)
        Y = np.zeros((n, self.n_outputs_))
        C = np.zeros((n, self.n_outputs_))
        wmax = np.zeros(n)
        for d in range(self.n_outputs_):
            st = self._state[d]
            yd, cd = np.zeros(n), np.zeros(n)
            K.predict(
                st[0],
                st[1],
                st[2],
                int(self._n_rf[d, 0]),
                Xn,
                float(cutoff),
                int(self._params[K.P_KERNEL]),
                bool(return_conf),
                yd,
                cd,
                wmax,
            )
            Y[:, d] = yd * self._norm_out[d]
            C[:, d] = np.where(cd >= 1e20, cd, cd * self._norm_out[d])
        if self._single:
            Y, C = Y[:, 0], C[:, 0]
        return (Y, C) if return_conf else Y

    def predict_conf(self, X, cutoff=None):
        """Return ``(y, conf)``; see :meth:`predict`."""
        return self.predict(X, cutoff=cutoff, return_conf=True)

    # ------------------------------------------------------------- inspection
    @property
    def n_receptive_fields_(self):
        if not hasattr(self, "_n_rf"):
            raise AttributeError("n_receptive_fields_ is set by fit/partial_fit")
        return self._n_rf[:, 0].copy()

    @property
    def n_pruned_(self):
        if not hasattr(self, "_n_pruned"):
            raise AttributeError("n_pruned_ is set by fit/partial_fit")
        return self._n_pruned[:, 0].copy()

    def receptive_fields(self, output=0):
        """Centres, metrics and local statistics of one output's RFs (copies).

        Returns a dict of arrays, in normalised units: ``c (n_rf, n_in)``,
        ``D``, ``M``, ``alpha (n_rf, n_in, n_in)``, ``beta0``, ``mean_x``,
        ``n_reg``, ``trustworthy``, ``n_data (n_rf, n_in)``.
        """
        if not hasattr(self, "_state"):
            raise AttributeError("the model is not fitted")
        mats, vecs, scal = self._state[output]
        n = int(self._n_rf[output, 0])
        return {
            "c": vecs[:n, K._C].copy(),
            "D": mats[:n, K._D].copy(),
            "M": mats[:n, K._M].copy(),
            "alpha": mats[:n, K._ALPHA].copy(),
            "beta0": scal[:n, K._BETA0].copy(),
            "mean_x": vecs[:n, K._MEANX].copy(),
            "n_reg": scal[:n, K._NREG].astype(int),
            "trustworthy": scal[:n, K._TRUST] != 0,
            "n_data": vecs[:n, K._NDATA].copy(),
        }

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        # check_estimator's score check (R^2 > 0.5 on 200 rows of standardised 10-D data)
        # does not apply to the library's defaults: with init_D = 25 every row gets its own
        # receptive field, and an RF predicts only after more than 2 n_features = 20 updates,
        # so after the default 20 epochs nothing predicts yet (score 0). The library behaves
        # alike; with init_D = 1 the score passes (tests/test_estimators.py checks it).
        tags.regressor_tags.poor_score = True
        return tags


def _auto_scale(value, data):
    """``"auto"``: the standard deviation of each column of ``data`` (1 where it is 0),
    the training data's spread; any other value is returned unchanged."""
    if isinstance(value, str) and value == "auto":
        s = np.std(data, axis=0)
        return np.where(s > 0, s, 1.0)
    return value
