"""Thin plate splines in 3-D (kernel ``k(r) = -r``).

A TPS maps ``x -> f(x)`` with (paper 001, Sec. IV-A)

.. math::  f(x) = x B + t + \\sum_j W_j\\, k(\\lVert x - c_j \\rVert), \\qquad k(r) = -r

where the centres ``c_j`` are the source points of the fit, ``B`` (3, 3) is the
linear part applied as a row-vector product (row ``a`` of ``B`` says how input
coordinate ``a`` maps to the outputs), ``t`` (3,) the translation and ``W``
(n, 3) the kernel weights, which satisfy the affine-null constraint
``[1 X]^T W = 0``.

:meth:`TPS.fit` minimises (weighted eq. (1) of paper 001 plus a prior on the
linear part)

.. math::  \\sum_i w_i \\lVert y_i - f(x_i)\\rVert^2 + \\lambda\\, \\mathrm{tr}(W^T K W)
           + \\sum_a r_a \\lVert B_{a,:} - e_a \\rVert^2

exactly: the constraint is eliminated with a null-space basis ``N`` of
``[1 X]^T`` (``W = N z``) and the remaining quadratic is solved by a Cholesky
factorisation (least squares if it is singular).  ``tr(W^T K W)`` with
``K_ij = -||c_i - c_j||`` is the TPS bending energy (up to the constant of the
3-D Green's function); it is ``>= 0`` under the constraint because ``-r`` is
conditionally positive definite of order 1.

All arrays are float64 and all lengths are in metres.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.spatial.distance import cdist

__all__ = ["TPS", "TPSFitter", "tps_kernel"]


def tps_kernel(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3-D TPS kernel matrix ``K_ij = -||a_i - b_j||``.

    Parameters
    ----------
    a : ndarray, shape (n, 3)
    b : ndarray, shape (m, 3)

    Returns
    -------
    K : ndarray, shape (n, m)
    """
    return -cdist(a, b)


def _as_points(x, name: str, min_points: int = 1) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {np.shape(x)}")
    if arr.shape[0] < min_points:
        raise ValueError(f"{name} needs at least {min_points} points, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite coordinates")
    return arr


def _rot_reg_vector(rot_reg) -> np.ndarray:
    r = np.asarray(rot_reg, dtype=np.float64)
    if r.ndim == 0:
        r = np.full(3, float(r))
    if r.shape != (3,):
        raise ValueError(f"rot_reg must be a scalar or a length-3 sequence, got shape {r.shape}")
    if not np.all(np.isfinite(r)) or np.any(r < 0):
        raise ValueError(f"rot_reg must be finite and >= 0, got {r}")
    return r


class TPSFitter:
    """Repeated exact TPS fits on one fixed set of centres.

    Precomputes the null-space basis of the affine constraint and the kernel
    products once, so that each :meth:`fit` with new targets, weights and
    ``regularization`` costs one n x n Cholesky solve (plus one n x n product when
    the centres are coplanar).
    Used by :func:`lfd.registration.tps_rpm`; :meth:`TPS.fit` uses it too.

    Parameters
    ----------
    centers : ndarray, shape (n, 3)
        Source points (m); they become the TPS centres.
    """

    def __init__(self, centers):
        x = _as_points(centers, "src", min_points=1)
        self.centers = x
        n = x.shape[0]
        self.mean = x.mean(axis=0)
        xc = x - self.mean
        self.K = tps_kernel(x, x)
        A = np.hstack([np.ones((n, 1)), xc])  # (n, 4)
        U, s, _ = np.linalg.svd(A, full_matrices=True)
        tol = max(A.shape) * np.finfo(float).eps * (s[0] if s.size else 1.0) * 1e3
        rank = int(np.sum(s > tol))
        self.rank = rank
        self.N = U[:, rank:]  # (n, n - rank), basis of null([1 X]^T)
        self.A = A
        KN = self.K @ self.N
        self.M = np.hstack([A, KN])  # (n, 4 + n - rank)
        self.NKN = self.N.T @ KN
        self.NKN = 0.5 * (self.NKN + self.NKN.T)
        # Fast path (A of full rank, M square): parameterise by the fitted
        # values u = f(X) = M theta, theta = P u with P = M^-1.  The objective
        # becomes (u-y)^T D (u-y) + (Pu - theta0)^T G_R (Pu - theta0) + lam u^T S_K u,
        # so each fit is one Cholesky of D + S_R + lam S_K (no n^3 product).
        self.P = None
        if rank == 4 and n > 4:
            try:
                P = np.linalg.inv(self.M)
            except np.linalg.LinAlgError:
                P = None
            if P is not None and np.all(np.isfinite(P)):
                self.P = P
                Pz = P[4:]
                SK = Pz.T @ (self.NKN @ Pz)
                self.SK = 0.5 * (SK + SK.T)
        self._sr_cache = {}

    def fit(self, targets, weights=None, regularization: float = 1e-3, rot_reg=0.0, method: str = "auto") -> "TPS":
        """Fit a TPS mapping the centres to ``targets``.

        Parameters
        ----------
        targets : ndarray, shape (n, 3)
            Target position of every centre (m).
        weights : ndarray, shape (n,), optional
            Non-negative per-point weights (default 1).  Zero-weight points
            do not pull the warp.
        regularization : float
            Bending coefficient lambda >= 0.
        rot_reg : float or sequence of 3 floats
            Per-input-axis penalty ``r_a`` on ``B[a, :] - e_a``.
        method : {"auto", "direct"}
            ``"auto"`` uses the fitted-value parameterisation when the centres
            are not coplanar (faster, same solution); ``"direct"`` always solves
            the null-space normal equations.

        Returns
        -------
        tps : TPS
        """
        y = np.asarray(targets, dtype=np.float64)
        n = self.centers.shape[0]
        if y.shape != (n, 3):
            raise ValueError(f"dst must have shape ({n}, 3) like src, got {y.shape}")
        if not np.all(np.isfinite(y)):
            raise ValueError("dst contains NaN or infinite coordinates")
        if weights is None:
            w = np.ones(n)
        else:
            w = np.asarray(weights, dtype=np.float64).reshape(-1)
            if w.shape != (n,):
                raise ValueError(f"weights must have shape ({n},), got {np.shape(weights)}")
            if not np.all(np.isfinite(w)) or np.any(w < 0):
                raise ValueError("weights must be finite and >= 0")
        lam = float(regularization)
        if not np.isfinite(lam) or lam < 0:
            raise ValueError(f"regularization must be finite and >= 0, got {regularization}")
        r = _rot_reg_vector(rot_reg)

        if self.P is not None and method != "direct":
            return self._fit_fast(y, w, lam, r)
        M = self.M
        Mw = M * w[:, None]
        H = M.T @ Mw
        rhs = Mw.T @ y
        # rot_reg: sum_a r_a ||B[a,:] - e_a||^2 on rows 1..3 of the affine block
        H[1:4, 1:4] += np.diag(r)
        rhs[1:4, :] += np.diag(r)
        H[4:, 4:] += lam * self.NKN
        H = 0.5 * (H + H.T)
        theta = _solve_psd(H, rhs)
        t_c = theta[0]
        B = theta[1:4]
        W = self.N @ theta[4:]
        t = t_c - self.mean @ B
        tps = TPS._from_params(self.centers, W, B, t)
        tps.regularization_ = lam
        tps.rot_reg_ = r
        tps.weights_ = w
        self.last_values = M @ theta  # f(centres), (n, 3)
        return tps

    def _fit_fast(self, y, w, lam, r) -> "TPS":
        """Fit in the fitted-value parameterisation u = f(X) (see ``__init__``)."""
        P = self.P
        key = tuple(r)
        if key not in self._sr_cache:
            Pa = P[1:4]
            SR = Pa.T @ (r[:, None] * Pa)
            self._sr_cache = {key: (0.5 * (SR + SR.T), (Pa * r[:, None]).T)}
        SR, C = self._sr_cache[key]
        H = SR + lam * self.SK
        H[np.diag_indices_from(H)] += w
        u = _solve_psd(H, w[:, None] * y + C)
        theta = P @ u
        B = theta[1:4]
        W = self.N @ theta[4:]
        t = theta[0] - self.mean @ B
        tps = TPS._from_params(self.centers, W, B, t)
        tps.regularization_ = lam
        tps.rot_reg_ = r
        tps.weights_ = w
        self.last_values = u
        return tps


def _solve_psd(H: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``H x = rhs`` for symmetric PSD ``H`` (Cholesky, else least squares)."""
    try:
        c = sla.cho_factor(H, lower=False, check_finite=False)
        x = sla.cho_solve(c, rhs, check_finite=False)
        if np.all(np.isfinite(x)):
            return x
    except (np.linalg.LinAlgError, sla.LinAlgError):
        pass
    x, *_ = np.linalg.lstsq(H, rhs, rcond=None)
    return x


class TPS:
    """A 3-D thin plate spline warp ``f: R^3 -> R^3`` (kernel ``-r``).

    Use :meth:`fit` (returns ``self``) or the constructors :meth:`identity`
    and :meth:`affine`.

    Attributes
    ----------
    centers_ : ndarray, shape (n, 3)
        Kernel centres (the source points of the fit), m.
    w_ : ndarray, shape (n, 3)
        Kernel weights ``W`` (dimensionless), ``[1 X]^T W = 0``.
    lin_ : ndarray, shape (3, 3)
        Linear part ``B`` applied as ``x @ B``.
    trans_ : ndarray, shape (3,)
        Translation ``t`` (m).
    regularization_ : float
        Bending coefficient lambda of the fit.
    rot_reg_ : ndarray, shape (3,)
        Per-axis penalty on ``B - I`` used in the fit.
    """

    def __init__(self):
        self.centers_ = np.zeros((0, 3))
        self.w_ = np.zeros((0, 3))
        self.lin_ = np.eye(3)
        self.trans_ = np.zeros(3)
        self.regularization_ = 0.0
        self.rot_reg_ = np.zeros(3)

    # ----------------------------------------------------------- constructors
    @classmethod
    def _from_params(cls, centers, w, lin, trans) -> "TPS":
        t = cls()
        t.centers_ = np.asarray(centers, dtype=np.float64)
        t.w_ = np.asarray(w, dtype=np.float64)
        t.lin_ = np.asarray(lin, dtype=np.float64)
        t.trans_ = np.asarray(trans, dtype=np.float64).reshape(3)
        return t

    @classmethod
    def identity(cls) -> "TPS":
        """The identity warp."""
        return cls()

    @classmethod
    def affine(cls, lin, trans) -> "TPS":
        """Affine warp ``f(x) = x @ lin + trans`` (no kernel part)."""
        lin = np.asarray(lin, dtype=np.float64)
        if lin.shape != (3, 3):
            raise ValueError(f"lin must have shape (3, 3), got {lin.shape}")
        return cls._from_params(np.zeros((0, 3)), np.zeros((0, 3)), lin, trans)

    # ------------------------------------------------------------------- fit
    def fit(self, src, dst, regularization: float = 1e-3, rot_reg=0.0, weights=None) -> "TPS":
        """Fit the TPS to point pairs ``src[i] -> dst[i]`` (eq. (1), weighted).

        Parameters
        ----------
        src : ndarray, shape (n, 3)
            Source points (m); they become the centres.
        dst : ndarray, shape (n, 3)
            Target points (m).
        regularization : float, default 1e-3
            Bending coefficient lambda >= 0 (objective is a *sum* over
            points, so the same lambda smooths less when there are more
            points).  ``0`` interpolates.
        rot_reg : float or sequence of 3, default 0
            Per-input-axis penalty ``r_a ||B[a,:] - e_a||^2`` pulling the
            linear part towards the identity (rotation *and* scale).  A large
            value on an axis pins that row of ``B``, e.g. ``(1e-4, 1e-4, 0.1)``
            for objects lying on a horizontal table.
        weights : ndarray, shape (n,), optional
            Non-negative per-point weights (default 1).

        Returns
        -------
        self : TPS
        """
        x = _as_points(src, "src", min_points=1)
        _as_points(dst, "dst", min_points=1)
        fitted = TPSFitter(x).fit(dst, weights=weights, regularization=regularization, rot_reg=rot_reg)
        self.__dict__.update(fitted.__dict__)
        return self

    # ------------------------------------------------------------ evaluation
    def __call__(self, points) -> np.ndarray:
        """Warp points.

        Parameters
        ----------
        points : ndarray, shape (m, 3) or (3,)

        Returns
        -------
        warped : ndarray, shape (m, 3) (or (3,) for a single point), m
        """
        p = np.asarray(points, dtype=np.float64)
        single = p.ndim == 1
        p = _as_points(p, "points", min_points=0)
        out = p @ self.lin_ + self.trans_
        if self.centers_.shape[0]:
            out += tps_kernel(p, self.centers_) @ self.w_
        return out[0] if single else out

    transform_points = __call__

    def jacobian(self, points, chunk: int = 2048) -> np.ndarray:
        """Jacobian of the warp, ``J[m, g, a] = d f_g / d x_a`` at ``points[m]``.

        The ``-r`` kernel has a cone at every centre; exactly at a centre the
        kernel's gradient is taken as 0 (its sub-gradient average).

        Parameters
        ----------
        points : ndarray, shape (m, 3) or (3,)
        chunk : int
            Number of query points processed at once (memory bound).

        Returns
        -------
        J : ndarray, shape (m, 3, 3) (or (3, 3) for a single point)
        """
        p = np.asarray(points, dtype=np.float64)
        single = p.ndim == 1
        p = _as_points(p, "points", min_points=0)
        m = p.shape[0]
        J = np.broadcast_to(self.lin_.T, (m, 3, 3)).copy()
        c = self.centers_
        if c.shape[0]:
            for s in range(0, m, chunk):
                d = p[s : s + chunk, None, :] - c[None, :, :]  # (k, n, 3)
                r = np.sqrt(np.einsum("kna,kna->kn", d, d))
                with np.errstate(divide="ignore", invalid="ignore"):
                    inv = np.where(r > 1e-12, 1.0 / r, 0.0)
                # d(-r)/dx_a = -(x_a - c_a) / r
                J[s : s + chunk] -= np.einsum("kna,kn,ng->kga", d, inv, self.w_)
        return J[0] if single else J

    def transform_vectors(self, points, vectors) -> np.ndarray:
        """Push vectors forward: ``J(points[m]) @ vectors[m]``.

        Parameters
        ----------
        points : ndarray, shape (m, 3)
        vectors : ndarray, shape (m, 3)

        Returns
        -------
        ndarray, shape (m, 3)
        """
        v = np.asarray(vectors, dtype=np.float64)
        J = self.jacobian(np.atleast_2d(points))
        return np.einsum("mga,ma->mg", J, np.atleast_2d(v)).reshape(v.shape)

    def bending_energy(self) -> float:
        """Bending energy ``tr(W^T K W)`` with ``K_ij = -||c_i - c_j||`` (m).

        Zero for an affine warp, ``>= 0`` otherwise.
        """
        if not self.centers_.shape[0]:
            return 0.0
        K = tps_kernel(self.centers_, self.centers_)
        return float(max(np.einsum("ig,ij,jg->", self.w_, K, self.w_), 0.0))

    def __repr__(self) -> str:  # pragma: no cover - cosmetic
        return f"TPS(n_centers={self.centers_.shape[0]}, regularization={self.regularization_:g})"
