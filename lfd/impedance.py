"""Variable-impedance gains from aligned demonstrations (paper 001, Sec. V-B, VI).

The demonstrations are modelled as samples of a time-varying linear-Gaussian
control law (eq. (2))::

    p(u_t | q_t, qd_t) = N(Kp_t (q̄_t - q_t) + Kv_t (q̄d_t - qd_t) + ū_t ; C_t)

Fitting a joint Gaussian N(mu_t, Sigma_t) to the samples ``(q, qd, u)`` at each
step gives the mean trajectory ``q̄_t = mu_q,t``, ``q̄d_t = mu_qd,t``,
``ū_t = mu_u,t`` and, by conditioning ``u`` on the poses and velocities, the
feedback gains (Sec. VI-A)::

    Kp_t = -Sigma_uq,t  Sigma_qq,t^-1
    Kv_t = -Sigma_uqd,t Sigma_qdqd,t^-1

Sigma_t is the inverse-Wishart MAP estimate (Sec. VI-B) built from a
temporally windowed empirical covariance (Sec. VI-C), with a prior matrix Psi
that encodes the prior gains ``K0p`` and ``K0v``. Negative gains are clipped to
zero. By default each degree of freedom is treated in isolation, as in the
paper (Sec. VI-C, last paragraph).

:func:`to_joint_space` and :func:`joint_torque` convert the plan into
joint-space gains and torques (Sec. VI-D), through :mod:`lfd.control`.

Only numpy and scipy are used.

The fit
-------
The default of :func:`fit_gains` is the paper read literally:

1. means ``mu_t`` over the demos at each step, without temporal window
   (Sec. VI-A, VI-C);
2. empirical covariance ``Σ̂_t`` of the deviations of ``(q, qd, u)`` from
   the mean of their own step, pooled over steps ``tau`` with weights
   ``exp(-(tau - t)^2 / (2 sigma^2))`` normalised to sum to one over all
   (demo, step) samples (Sec. VI-C);
3. inverse-Wishart MAP ``Σ_t = (D Σ̂_t + Ψ) / (ν + D + P + 1)``, with
   ``ν = P + 2``, ``Ψ_qq = wp Cov(Q)``, ``Ψ_qdqd = wv Cov(Qd)`` (population
   covariances over every demo and step), ``Ψ_uq = -K0p Ψ_qq``,
   ``Ψ_uqd = -K0v Ψ_qdqd``, ``Ψ_qqd = 0`` (Sec. VI-B);
4. ``Kp = -Σ_uq Σ_qq^-1``, ``Kv = -Σ_uqd Σ_qdqd^-1`` (Sec. VI-A), negative
   gains clipped to zero (Sec. VI-B);
5. every degree of freedom in isolation (Sec. VI-C, last paragraph).

Because the MAP denominator ``ν + D + P + 1`` scales the whole of ``Σ_t``,
it cancels in the gains: ``ν`` changes ``plan.cov`` but not ``Kp``/``Kv``.
With identical demonstrations ``Σ̂_t = 0`` and the gains equal the prior,
``Kp = -Ψ_uq Ψ_qq^-1 = K0p``, ``Kv = K0v``. In general (per DOF, separate
conditioning) the raw gain is the convex combination
``(D Σ̂_qq K̂ + Ψ_qq K0) / (D Σ̂_qq + Ψ_qq)`` of the data's regression gain
``K̂ = -Σ̂_uq / Σ̂_qq`` and the prior gain.

Notation
--------
``D`` number of demonstrations, ``T`` number of (aligned) time steps, ``d``
task-space dimensions (3 for positions, 6 with orientations), ``P``
dimensionality of one data point ``(q, qd, u)``: 3 per degree of freedom
(``per_dof=True``) or ``3 d`` (full covariances).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from scipy.optimize import nnls

# the control law and the joint-space conversion on plain arrays live in lfd.control
from .control.gains import to_joint_space as _joint_gains
from .control.laws import impedance_law, joint_torque

__all__ = [
    "ImpedancePlan",
    "fit_gains",
    "fit_variable_impedance",
    "to_joint_space",
    "joint_torque",
    "windowed_covariance",
    "CONSTRAINTS",
]

logger = logging.getLogger(__name__)

#: The paper's prior gains (Sec. VII, the PR2's): the library's defaults of :func:`fit_gains`. The
#: studies set ``K0p``, ``K0v`` from the config (``conf/method/ours.yaml``: the robot's default
#: gains, :data:`lfd.sim.params.DEFAULT_KP_N_M`; ``ours_paper_prior.yaml``: these numbers).
PAPER_K0P_N_M = 100.0
PAPER_K0V_N_S_M = 20.0

#: Ways of keeping the gains non-negative: ``"clip"`` (paper's choice),
#: ``"nnls"`` (non-negative least squares) and ``"none"`` (raw gains).
CONSTRAINTS = ("clip", "nnls", "none")

# Gaussian window weights beyond this many sigmas (exp(-32) ~ 1e-14 relative
# to the window's centre) are not computed; this bounds the cost for long
# trajectories and is invisible in float64 results.
_WINDOW_CUTOFF_SIGMAS = 8.0
# Rows of the window matrix computed at once (memory: _ROW_BLOCK x T floats).
_ROW_BLOCK = 256
# Relative ridge added to the population covariances in Psi so that a degree
# of freedom that never moves (zero variance) still gets the prior gains
# instead of 0/0.
_RIDGE_REL = 1e-9
_RIDGE_ABS_REL = 1e-10


@dataclass(frozen=True, eq=False)
class ImpedancePlan:
    """Mean trajectory and time-varying feedback gains (Sec. VI).

    Attributes
    ----------
    t : ndarray, shape (T,)
        Time stamps of the aligned steps, s.
    q_mean : ndarray, shape (T, d)
        Mean pose q̄_t over the demonstrations, m (or rad for orientations).
    qd_mean : ndarray, shape (T, d)
        Mean velocity q̄d_t, m/s.
    u_mean : ndarray, shape (T, d)
        Mean force ū_t (feed-forward term), N (or N m).
    Kp : ndarray, shape (T, d, d)
        Position gains (stiffness) after the non-negativity constraint, N/m.
        Diagonal when ``per_dof`` is true.
    Kv : ndarray, shape (T, d, d)
        Velocity gains (damping), N s/m.
    Kp_raw, Kv_raw : ndarray, shape (T, d, d)
        The gains before the constraint (may be negative), same units.
    cov : ndarray, shape (T, d, 3, 3) or (T, 3d, 3d)
        MAP covariance Sigma_t of ``(q, qd, u)``: one 3x3 block per degree of
        freedom (``per_dof``), ordered ``(q_k, qd_k, u_k)``, or the full matrix
        ordered ``(q, qd, u)``.
    sigma : float
        Temporal window width, s.
    K0p, K0v : float or ndarray, shape (d,)
        Prior position and velocity gains.
    wp, wv : float
        Prior weights.
    nu : float
        Inverse-Wishart degrees of freedom.
    per_dof : bool
        Whether each degree of freedom was treated in isolation.
    joint : bool
        Whether u was conditioned on (q, qd) jointly.
    constraint : str
        ``"clip"``, ``"nnls"`` or ``"none"``.
    n_demos : int
        Number of demonstrations D.
    """

    t: np.ndarray
    q_mean: np.ndarray
    qd_mean: np.ndarray
    u_mean: np.ndarray
    Kp: np.ndarray
    Kv: np.ndarray
    Kp_raw: np.ndarray = field(repr=False)
    Kv_raw: np.ndarray = field(repr=False)
    cov: np.ndarray = field(repr=False)
    sigma: float = 1.0
    K0p: Any = PAPER_K0P_N_M
    K0v: Any = PAPER_K0V_N_S_M
    wp: float = 0.1
    wv: float = 10.0
    nu: float = 5.0
    per_dof: bool = True
    joint: bool = False
    constraint: str = "clip"
    n_demos: int = 0

    @property
    def n_steps(self) -> int:
        """Number of time steps T."""
        return int(self.t.shape[0])

    @property
    def n_dims(self) -> int:
        """Task-space dimension d."""
        return int(self.q_mean.shape[1])

    @property
    def settings(self) -> dict[str, Any]:
        """The hyper-parameters used, as a plain dict (for logging)."""
        k0p = self.K0p if np.isscalar(self.K0p) else list(np.asarray(self.K0p).tolist())
        k0v = self.K0v if np.isscalar(self.K0v) else list(np.asarray(self.K0v).tolist())
        return {
            "sigma": self.sigma,
            "K0p": k0p,
            "K0v": k0v,
            "wp": self.wp,
            "wv": self.wv,
            "nu": self.nu,
            "per_dof": self.per_dof,
            "joint": self.joint,
            "constraint": self.constraint,
            "n_demos": self.n_demos,
        }

    def force(self, step: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Mean of the control law eq. (2) at one step.

        Parameters
        ----------
        step : int
            Time-step index in ``[0, T)``.
        q : ndarray, shape (d,)
            Current pose, m.
        qd : ndarray, shape (d,)
            Current velocity, m/s.

        Returns
        -------
        u : ndarray, shape (d,)
            ``Kp_t (q̄_t - q) + Kv_t (q̄d_t - qd) + ū_t``, N.
        """
        if not (-self.n_steps <= int(step) < self.n_steps):
            raise ValueError(f"step must be in [0, {self.n_steps}), got {step}")
        q = _as_vector(q, "q", self.n_dims)
        qd = _as_vector(qd, "qd", self.n_dims)
        # eq. (2), mean
        return impedance_law(
            self.Kp[step], self.Kv[step], self.q_mean[step], q, self.qd_mean[step], qd, self.u_mean[step]
        )


# ----------------------------------------------------------------------------
# validation helpers
# ----------------------------------------------------------------------------


def _as_vector(x, name: str, n: int) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return a


def _stack_demos(x, name: str) -> np.ndarray:
    """Turn an array (D, T, d) or a sequence of (T, d) arrays into (D, T, d)."""
    if isinstance(x, np.ndarray):
        a = x
    else:
        try:
            items = [np.asarray(v, dtype=float) for v in x]
        except TypeError:
            raise ValueError(
                f"{name} must be an array of shape (n_demos, T, d) or a sequence of "
                f"(T, d) arrays, got {type(x).__name__}"
            ) from None
        if items and any(v.ndim == 2 for v in items):
            lengths = sorted({v.shape[0] for v in items if v.ndim >= 1})
            if len(lengths) > 1:
                raise ValueError(
                    f"{name}: demonstrations have different lengths {lengths}; "
                    "time-align them first (lfd.align, Sec. V-B) so that all have the same T"
                )
        try:
            a = np.asarray(items, dtype=float)
        except ValueError:
            raise ValueError(
                f"{name}: demonstrations have different shapes {[v.shape for v in items]}; they must all be (T, d)"
            ) from None
    try:
        a = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must contain real numbers") from None
    if a.ndim != 3:
        raise ValueError(f"{name} must have shape (n_demos, T, d), got shape {a.shape} ({a.ndim}-D)")
    return a


def _check_positive(x, name: str, allow_zero: bool = False) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {x!r}") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {x!r}")
    return v


def _check_prior_gain(x, name: str, d: int):
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        _check_positive(a, name, allow_zero=True)
        return float(a), np.full(d, float(a))
    if a.shape != (d,):
        raise ValueError(f"{name} must be a scalar or have shape ({d},), got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"{name} must be finite and >= 0, got {a}")
    return a.copy(), a.copy()


def _check_times(t, T: int) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t must be 1-D of shape (T,), got shape {t.shape}")
    if t.shape[0] != T:
        raise ValueError(f"t has {t.shape[0]} time stamps but the demonstrations have T={T} steps")
    if not np.all(np.isfinite(t)):
        raise ValueError("t contains NaN or infinite values")
    if T > 1 and np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(f"t must be strictly increasing; t[{i}]={t[i]!r} >= t[{i + 1}]={t[i + 1]!r}")
    return t


# ----------------------------------------------------------------------------
# the estimator
# ----------------------------------------------------------------------------


def windowed_covariance(t: np.ndarray, moments: np.ndarray, sigma: float) -> np.ndarray:
    """Pool per-step second moments with a Gaussian temporal window (Sec. VI-C).

    ``out[t] = sum_tau w_{t,tau} moments[tau] / sum_tau w_{t,tau}`` with
    ``w_{t,tau} = exp(-(tau - t)^2 / (2 sigma^2))``. If ``moments[tau]`` is the
    mean over the D demos of the outer products of the deviations at step
    ``tau``, this is the empirical covariance with weights normalised to sum to
    one over all (demo, step) samples.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Strictly increasing time stamps, s.
    moments : ndarray, shape (T, ...)
        Per-step quantities to pool.
    sigma : float
        Window width, s (> 0).

    Returns
    -------
    ndarray, shape (T, ...)
    """
    sigma = _check_positive(sigma, "sigma")
    m = np.asarray(moments, dtype=float)
    if m.ndim < 1:
        raise ValueError("moments must have a leading time axis of length T")
    t = _check_times(t, m.shape[0])
    T = t.shape[0]
    flat = m.reshape(T, -1)
    out = np.empty_like(flat)
    reach = _WINDOW_CUTOFF_SIGMAS * sigma
    for start in range(0, T, _ROW_BLOCK):
        stop = min(start + _ROW_BLOCK, T)
        lo = int(np.searchsorted(t, t[start] - reach, side="left"))
        hi = int(np.searchsorted(t, t[stop - 1] + reach, side="right"))
        dt = t[start:stop, None] - t[None, lo:hi]
        w = np.exp(-0.5 * (dt / sigma) ** 2)  # Sec. VI-C window weights
        w /= w.sum(axis=1, keepdims=True)  # normalised over all samples
        out[start:stop] = w @ flat[lo:hi]
    return out.reshape(m.shape)


def _ridge(c: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Tiny ridge keeping a population covariance c (k, k) of samples x invertible.

    The ridge is ``1e-9`` times the mean variance, but at least the square of
    ``1e-10`` times the largest magnitude in ``x``, so that a coordinate that
    is constant up to round-off (variance ~1e-32) still gets the prior gain.
    """
    scale = float(np.trace(c)) / c.shape[0]
    eps = max(_RIDGE_REL * scale, (_RIDGE_ABS_REL * float(np.max(np.abs(x), initial=0.0))) ** 2)
    if eps == 0.0:
        eps = 1.0  # all samples exactly zero
    return c + eps * np.eye(c.shape[0])


def _project_psd(K: np.ndarray) -> np.ndarray:
    """Clip negative eigenvalues of the symmetric part of K (..., n, n) to 0."""
    S = 0.5 * (K + np.swapaxes(K, -1, -2))
    lam, V = np.linalg.eigh(S)
    lam = np.clip(lam, 0.0, None)
    return (V * lam[..., None, :]) @ np.swapaxes(V, -1, -2)


def _nnls_gains(Szz: np.ndarray, Suz: np.ndarray) -> np.ndarray:
    """Non-negative minimiser of E||u + K z||^2 under the Gaussian Sigma.

    The unconstrained minimiser of ``K Szz K^T + 2 K Szu`` is the conditional
    gain ``-Suz Szz^-1``; with the Cholesky factor ``Szz = L L^T`` each row
    ``k`` of ``K`` solves ``min ||L^T k - b||`` with ``b = -L^-1 Suz[i]^T``,
    here under ``k >= 0`` (scipy's NNLS).

    Szz (N, m, m), Suz (N, r, m) -> K (N, r, m).
    """
    N, r, m = Suz.shape
    K = np.zeros((N, r, m))
    for n in range(N):
        L = np.linalg.cholesky(Szz[n])
        B = -np.linalg.solve(L, Suz[n].T)  # (m, r)
        for i in range(r):
            K[n, i], _ = nnls(L.T, B[:, i])
    return K


class _FitInputs(NamedTuple):
    """The validated inputs of :func:`fit_gains` (see there for units)."""

    Q: np.ndarray  # (D, T, d) poses
    Qd: np.ndarray  # (D, T, d) velocities
    U: np.ndarray  # (D, T, d) forces
    t: np.ndarray  # (T,) times
    sigma: float
    K0p: Any  # as given (float or (d,) copy), for the plan
    K0v: Any
    k0p: np.ndarray  # (d,) prior gains
    k0v: np.ndarray
    wp: float
    wv: float
    per_dof: bool
    joint: bool
    constraint: str
    P: int  # dimension of one data point (q, qd, u): 3 per DOF or 3 d
    nu: float


def _fit_inputs(q, qd, u, t, sigma, K0p, K0v, wp, wv, per_dof, joint, constraint, nu) -> _FitInputs:
    """Step 1 of :func:`fit_gains`: stack and check the demonstrations and hyper-parameters."""
    Q = _stack_demos(q, "q")
    Qd = _stack_demos(qd, "qd")
    U = _stack_demos(u, "u")
    D, T, d = Q.shape
    if D < 2:
        raise ValueError(f"q: need at least 2 demonstrations to estimate a covariance, got {D}")
    for name, a in (("qd", Qd), ("u", U)):
        if a.shape[0] != D:
            raise ValueError(f"{name} has {a.shape[0]} demonstrations but q has {D}")
        if a.shape[1] != T:
            raise ValueError(
                f"{name} has T={a.shape[1]} steps but q has T={T}; all demonstrations "
                "must be time-aligned to the same length"
            )
        if a.shape[2] != d:
            raise ValueError(f"{name} has d={a.shape[2]} dimensions but q has d={d}")
    if T < 1 or d < 1:
        raise ValueError(f"q must have at least one step and one dimension, got shape {Q.shape}")
    for name, a in (("q", Q), ("qd", Qd), ("u", U)):
        if not np.all(np.isfinite(a)):
            bad = np.argwhere(~np.isfinite(a))[0]
            raise ValueError(
                f"{name} contains NaN or infinite values (first at demo {bad[0]}, step {bad[1]}, dim {bad[2]})"
            )
    tt = _check_times(t, T)
    sigma = _check_positive(sigma, "sigma")
    k0p_store, k0p = _check_prior_gain(K0p, "K0p", d)
    k0v_store, k0v = _check_prior_gain(K0v, "K0v", d)
    wp = _check_positive(wp, "wp")
    wv = _check_positive(wv, "wv")
    if constraint not in CONSTRAINTS:
        raise ValueError(f"constraint must be one of {CONSTRAINTS}, got {constraint!r}")
    per_dof = bool(per_dof)
    joint = bool(joint)
    P = 3 if per_dof else 3 * d
    nu_v = float(P + 2) if nu is None else _check_positive(nu, "nu")
    return _FitInputs(Q, Qd, U, tt, sigma, k0p_store, k0v_store, k0p, k0v, wp, wv, per_dof, joint, constraint, P, nu_v)


def _windowed_moments(x: _FitInputs) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Step 2 of :func:`fit_gains`: per-step means and the windowed empirical covariance Σ̂_t.

    The means ``mu_t`` over the demos at each step take no temporal window (Sec. VI-A, VI-C); the
    deviations of ``(q, qd, u)`` from the mean of their own step give per-step second moments (mean
    over the D demos of their outer products), pooled over the steps by :func:`windowed_covariance`
    (Sec. VI-C).

    Returns ``(q_mean, qd_mean, u_mean, S_hat)``: the means (T, d) each and ``S_hat`` of shape
    (T, d, 3, 3) per DOF, ordered ``(q_k, qd_k, u_k)``, or (T, 3d, 3d) ordered ``(q, qd, u)``.
    """
    Q, Qd, U = x.Q, x.Qd, x.U
    D, T, d = Q.shape
    # Sec. VI-A: means at each step, no temporal window (Sec. VI-C)
    mq, mqd, mu = Q.mean(axis=0), Qd.mean(axis=0), U.mean(axis=0)
    # deviations from the mean of their own step
    X = np.concatenate([Q - mq, Qd - mqd, U - mu], axis=2)  # (D, T, 3d), order (q, qd, u)
    if x.per_dof:
        # one 3x3 problem per degree of freedom: x_k = (q_k, qd_k, u_k)
        Xk = X.reshape(D, T, 3, d).transpose(0, 1, 3, 2)  # (D, T, d, 3)
        S = np.einsum("ntki,ntkj->tkij", Xk, Xk) / D  # per-step moments (T, d, 3, 3)
    else:
        S = np.einsum("nti,ntj->tij", X, X) / D  # (T, 3d, 3d)
    # Sec. VI-C: windowed empirical covariance Σ̂_t
    return mq, mqd, mu, windowed_covariance(x.t, S, x.sigma)


def _prior_matrix(x: _FitInputs) -> np.ndarray:
    """The inverse-Wishart prior matrix Ψ (Sec. VI-B), (d, 3, 3) per DOF or (3d, 3d).

    ``Ψ_qq = wp Cov(Q)``, ``Ψ_qdqd = wv Cov(Qd)`` (population covariances over every demo and step,
    with the tiny ridge of :func:`_ridge`), ``Ψ_uq = -K0p Ψ_qq``, ``Ψ_uqd = -K0v Ψ_qdqd``,
    ``Ψ_qqd = 0``; ``Ψ_uu``, which does not affect the gains, is the prior law's force covariance plus
    ``Cov(U)``, keeping Ψ positive definite. Per DOF only the diagonals of the covariances are used.
    """
    Q, Qd, U = x.Q, x.Qd, x.U
    d = Q.shape[2]
    k0p, k0v, wp, wv = x.k0p, x.k0v, x.wp, x.wv
    # population covariances of all warped poses / velocities / forces (Sec. VI-B)
    cQ = _ridge(np.atleast_2d(np.cov(Q.reshape(-1, d), rowvar=False, bias=True)), Q)
    cV = _ridge(np.atleast_2d(np.cov(Qd.reshape(-1, d), rowvar=False, bias=True)), Qd)
    cU = _ridge(np.atleast_2d(np.cov(U.reshape(-1, d), rowvar=False, bias=True)), U)
    if x.per_dof:
        vq, vv, vu = np.diag(cQ), np.diag(cV), np.diag(cU)
        Psi = np.zeros((d, 3, 3))
        Psi[:, 0, 0] = wp * vq  # Psi_qq = wp Var(Q)
        Psi[:, 1, 1] = wv * vv  # Psi_qdqd = wv Var(Qd); Psi_qqd = 0
        Psi[:, 2, 0] = Psi[:, 0, 2] = -k0p * Psi[:, 0, 0]  # Psi_uq = -K0p Psi_qq
        Psi[:, 2, 1] = Psi[:, 1, 2] = -k0v * Psi[:, 1, 1]  # Psi_uqd = -K0v Psi_qdqd
        # Psi_uu does not affect the gains; this choice (the prior law's force
        # covariance plus Var(U)) keeps Psi positive definite.
        Psi[:, 2, 2] = k0p**2 * Psi[:, 0, 0] + k0v**2 * Psi[:, 1, 1] + vu
        return Psi
    Pqq, Pvv = wp * cQ, wv * cV
    Puq, Puv = -k0p[:, None] * Pqq, -k0v[:, None] * Pvv
    Psi = np.zeros((3 * d, 3 * d))
    sq, sv, su = slice(0, d), slice(d, 2 * d), slice(2 * d, 3 * d)
    Psi[sq, sq] = Pqq
    Psi[sv, sv] = Pvv
    Psi[su, sq], Psi[sq, su] = Puq, Puq.T
    Psi[su, sv], Psi[sv, su] = Puv, Puv.T
    Psi[su, su] = k0p[:, None] * Pqq * k0p[None, :] + k0v[:, None] * Pvv * k0v[None, :] + cU
    return Psi


def _map_covariance(x: _FitInputs, S_hat: np.ndarray) -> np.ndarray:
    """Step 3 of :func:`fit_gains`: inverse-Wishart MAP ``Σ_t = (D Σ̂_t + Ψ) / (ν + D + P + 1)`` (Sec. VI-B)."""
    D = x.Q.shape[0]
    return (D * S_hat + _prior_matrix(x)) / (x.nu + D + x.P + 1)


def _blocks(per_dof: bool, d: int) -> tuple[list[int], list[int], list[int]]:
    """Indices of the q, qd and u entries in one data point: (0, 1, 2) per DOF, else blocks of d."""
    if per_dof:
        return [0], [1], [2]
    return list(range(d)), list(range(d, 2 * d)), list(range(2 * d, 3 * d))


def _sub(cov: np.ndarray, rows: list[int], cols: list[int]) -> np.ndarray:
    """The block ``cov[..., rows, cols]``."""
    return cov[..., rows, :][..., :, cols]


def _conditional_gain(cov: np.ndarray, zi: list[int], iu: list[int]) -> np.ndarray:
    """``K = -Σ_uz Σ_zz^-1`` (solved as ``K^T = -Σ_zz^-1 Σ_zu``, Sec. VI-A), shape (..., |iu|, |zi|)."""
    Szz, Suz = _sub(cov, zi, zi), _sub(cov, iu, zi)
    return -np.swapaxes(np.linalg.solve(Szz, np.swapaxes(Suz, -1, -2)), -1, -2)


def _raw_gains(cov: np.ndarray, per_dof: bool, joint: bool, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Step 4a of :func:`fit_gains`: ``Kp``, ``Kv`` from the MAP covariances, before any constraint.

    ``Kp = -Σ_uq Σ_qq^-1``, ``Kv = -Σ_uqd Σ_qdqd^-1`` (Sec. VI-A), or with ``joint``
    ``[Kp Kv] = -Σ_u,z Σ_zz^-1``, ``z = (q, qd)``. Shapes (T, d, 1, 1) per DOF, else (T, d, d).
    """
    iq, iv, iu = _blocks(per_dof, d)
    if joint:
        Kz = _conditional_gain(cov, iq + iv, iu)
        m = len(iq)
        return Kz[..., :m], Kz[..., m:]
    return _conditional_gain(cov, iq, iu), _conditional_gain(cov, iv, iu)


def _constrained_gains(
    cov: np.ndarray, Kp_r: np.ndarray, Kv_r: np.ndarray, x: _FitInputs
) -> tuple[np.ndarray, np.ndarray]:
    """Step 4b of :func:`fit_gains`: the gains after ``x.constraint`` (see :func:`fit_gains`)."""
    if x.constraint == "nnls":
        iq, iv, iu = _blocks(x.per_dof, x.Q.shape[2])

        def nnls_of(zi):
            Szz, Suz = _sub(cov, zi, zi), _sub(cov, iu, zi)
            flat_zz, flat_uz = Szz.reshape((-1,) + Szz.shape[-2:]), Suz.reshape((-1,) + Suz.shape[-2:])
            return _nnls_gains(flat_zz, flat_uz).reshape(Suz.shape)

        if x.joint:
            Kz_c = nnls_of(iq + iv)
            m = len(iq)
            return Kz_c[..., :m], Kz_c[..., m:]
        return nnls_of(iq), nnls_of(iv)
    if x.constraint == "clip":
        if x.per_dof:
            return np.clip(Kp_r, 0.0, None), np.clip(Kv_r, 0.0, None)
        return _project_psd(Kp_r), _project_psd(Kv_r)
    return Kp_r, Kv_r


def _gain_matrix(K: np.ndarray, per_dof: bool) -> np.ndarray:
    """Gains as (T, d, d) matrices: the per-DOF (T, d, 1, 1) gains on the diagonal, full ones as they are."""
    if per_dof:  # (T, d, 1, 1) -> diagonal (T, d, d)
        T, d = K.shape[:2]
        out = np.zeros((T, d, d))
        idx = np.arange(d)
        out[:, idx, idx] = K[..., 0, 0]
        return out
    return np.array(K, dtype=float)


def fit_gains(
    q,
    qd,
    u,
    t,
    *,
    sigma: float = 1.0,
    K0p=PAPER_K0P_N_M,
    K0v=PAPER_K0V_N_S_M,
    wp: float = 0.1,
    wv: float = 10.0,
    per_dof: bool = True,
    joint: bool = False,
    constraint: str = "clip",
    nu: float | None = None,
) -> ImpedancePlan:
    """Fit the mean trajectory and variable-impedance gains (Sec. VI).

    The default is the paper read literally (steps 1-5 of the module docstring, *The fit*).

    Parameters
    ----------
    q : ndarray, shape (D, T, d), or sequence of D arrays (T, d)
        Aligned (warped, time-aligned) poses, m. ``D >= 2``.
    qd : ndarray, shape (D, T, d)
        Velocities, m/s (Sec. V-B: finite differences of the aligned poses;
        see :func:`fit_variable_impedance`).
    u : ndarray, shape (D, T, d)
        Forces at the end effector, N.
    t : ndarray, shape (T,)
        Strictly increasing time stamps of the aligned steps, s.
    sigma : float, default 1.0
        Width of the temporal window, s (> 0). The paper uses 1 s.
    K0p, K0v : float or ndarray of shape (d,), default :data:`PAPER_K0P_N_M`, :data:`PAPER_K0V_N_S_M`
        Prior position (N/m) and velocity (N s/m) gains, >= 0.
    wp, wv : float, default 0.1, 10.0
        Weights of the position and velocity priors (> 0); small means the data dominate.
    per_dof : bool, default True
        Every degree of freedom in isolation (paper); ``False`` fits full covariances across them
        (beyond the paper), which can give stiffness along non-axis-aligned directions.
    joint : bool, default False
        Condition ``u`` on ``z = (q, qd)`` together, ``[Kp Kv] = -Σ_u,z Σ_zz^-1`` (beyond the paper,
        which conditions on each separately: unbiased only for uncorrelated deviations).
    constraint : {"clip", "nnls", "none"}, default "clip"
        How negative gains are removed. ``"clip"`` (paper): negative gains set
        to zero; with ``per_dof=False`` the negative eigenvalues of the
        symmetric part of each gain matrix are set to zero (the antisymmetric
        part is dropped). ``"nnls"``: every gain entry >= 0 from non-negative
        least squares on the MAP Gaussian (identical to clipping for
        ``per_dof=True, joint=False``). ``"none"``: raw gains.
    nu : float, optional
        Inverse-Wishart degrees of freedom; default ``P + 2`` (paper). Only affects ``plan.cov``.

    Returns
    -------
    ImpedancePlan

    Raises
    ------
    ValueError
        Fewer than 2 demos, mismatched shapes or lengths, NaN or infinite values, non-increasing
        ``t``, ``sigma <= 0``, negative prior gains, non-positive weights or an unknown ``constraint``.
    """
    x = _fit_inputs(q, qd, u, t, sigma, K0p, K0v, wp, wv, per_dof, joint, constraint, nu)  # step 1
    D, T, d = x.Q.shape
    logger.debug(
        "fit_gains: D=%d demos, T=%d steps, d=%d, sigma=%g s, per_dof=%s, joint=%s, constraint=%s",
        D,
        T,
        d,
        x.sigma,
        x.per_dof,
        x.joint,
        x.constraint,
    )
    mq, mqd, mu, S_hat = _windowed_moments(x)  # step 2, Sec. VI-A, VI-C
    cov = _map_covariance(x, S_hat)  # step 3, Sec. VI-B
    Kp_r, Kv_r = _raw_gains(cov, x.per_dof, x.joint, d)  # step 4, Sec. VI-A
    Kp_c, Kv_c = _constrained_gains(cov, Kp_r, Kv_r, x)  # Sec. VI-B
    return ImpedancePlan(
        t=x.t.copy(),
        q_mean=mq,
        qd_mean=mqd,
        u_mean=mu,
        Kp=_gain_matrix(Kp_c, x.per_dof),
        Kv=_gain_matrix(Kv_c, x.per_dof),
        Kp_raw=_gain_matrix(Kp_r, x.per_dof),
        Kv_raw=_gain_matrix(Kv_r, x.per_dof),
        cov=cov,
        sigma=x.sigma,
        K0p=x.K0p,
        K0v=x.K0v,
        wp=x.wp,
        wv=x.wv,
        nu=x.nu,
        per_dof=x.per_dof,
        joint=x.joint,
        constraint=x.constraint,
        n_demos=D,
    )


# ----------------------------------------------------------------------------
# wrapper on aligned demonstrations
# ----------------------------------------------------------------------------

_POSITION_KEYS = ("q", "positions", "x_m", "x", "pos")
_FORCE_KEYS = ("u", "forces", "f_N", "f", "force")
_TIME_KEYS = ("t", "times", "t_s", "time")


def _get(container, keys: Sequence[str], what: str, required: bool = True):
    for k in keys:
        if isinstance(container, Mapping):
            if k in container:
                return container[k]
        else:
            chans = getattr(container, "channels", None)
            if isinstance(chans, Mapping) and k in chans:
                return chans[k]
            if hasattr(container, k):
                return getattr(container, k)
    if required:
        have = sorted(container) if isinstance(container, Mapping) else type(container).__name__
        raise ValueError(f"aligned_demos has no {what}; expected one of the keys/attributes {list(keys)} (got {have})")
    return None


def fit_variable_impedance(aligned_demos, *, t=None, **kwargs) -> ImpedancePlan:
    """Fit the plan from time-aligned demonstrations (Sec. V-B, VI).

    Velocities are finite differences (``numpy.gradient`` over ``t``, second
    order in the interior) of the aligned, warped poses, as in Sec. V-B, so no
    bookkeeping of the time warp is needed. Any velocities stored in
    ``aligned_demos`` are ignored.

    Parameters
    ----------
    aligned_demos : mapping or object, or sequence of them
        Either one container with stacked arrays, poses ``(D, T, d)`` in m
        under ``q``/``positions``/``x_m``/``x``/``pos`` and forces ``(D, T, d)``
        in N under ``u``/``forces``/``f_N``/``f``/``force``, and optionally the
        times ``(T,)`` (or ``(D, T)`` with identical rows) in s under
        ``t``/``times``/``t_s``/``time``; or a sequence of D such containers
        with one demonstration each (``(T, d)`` arrays; e.g.
        :class:`lfd.data.Demo`). Keys are looked up as mapping keys, entries of
        a ``channels`` mapping, or attributes.
    t : ndarray, shape (T,), optional
        Time stamps, s; overrides those in ``aligned_demos`` (required if it
        has none).
    **kwargs
        Passed to :func:`fit_gains` (``sigma``, ``K0p``, ``K0v``, ``wp``,
        ``wv``, ``per_dof``, ``joint``, ``constraint``, ``nu``).

    Returns
    -------
    ImpedancePlan

    Raises
    ------
    ValueError
        Missing poses, forces or times, fewer than 2 steps, or anything
        :func:`fit_gains` rejects.
    """
    single = isinstance(aligned_demos, Mapping) or (
        not isinstance(aligned_demos, (list, tuple)) and _get(aligned_demos, _POSITION_KEYS, "", False) is not None
    )
    if single:
        q = _stack_demos(_get(aligned_demos, _POSITION_KEYS, "poses"), "aligned_demos poses")
        u = _stack_demos(_get(aligned_demos, _FORCE_KEYS, "forces"), "aligned_demos forces")
        tt = _get(aligned_demos, _TIME_KEYS, "times", required=t is None)
    else:
        demos = list(aligned_demos)
        if len(demos) < 2:
            raise ValueError(f"aligned_demos: need at least 2 demonstrations, got {len(demos)}")
        q = _stack_demos([_get(dm, _POSITION_KEYS, "poses") for dm in demos], "aligned_demos poses")
        u = _stack_demos([_get(dm, _FORCE_KEYS, "forces") for dm in demos], "aligned_demos forces")
        tt = None
        if t is None:
            tt = [np.asarray(_get(dm, _TIME_KEYS, "times"), dtype=float) for dm in demos]
            try:
                tt = np.asarray(tt, dtype=float)
            except ValueError:
                raise ValueError(
                    "aligned_demos: demonstrations have time vectors of different lengths; time-align them first"
                ) from None
    if t is not None:
        tt = t
    tt = np.asarray(tt, dtype=float)
    if tt.ndim == 2:
        if tt.shape[0] != q.shape[0] or not np.allclose(tt, tt[:1], rtol=0, atol=1e-9):
            raise ValueError(
                f"aligned_demos times must be shared by all demonstrations after alignment; "
                f"got shape {tt.shape} with differing rows"
            )
        tt = tt[0]
    if q.shape[1] < 2:
        raise ValueError(
            f"aligned_demos: need at least 2 time steps for finite-difference velocities, got {q.shape[1]}"
        )
    tt = _check_times(tt, q.shape[1])
    if not np.all(np.isfinite(q)):
        raise ValueError("aligned_demos poses contain NaN or infinite values")
    qd = np.gradient(q, tt, axis=1)  # Sec. V-B: finite differences of aligned poses
    return fit_gains(q, qd, u, tt, **kwargs)


# ----------------------------------------------------------------------------
# joint space (Sec. VI-D)
# ----------------------------------------------------------------------------


def to_joint_space(plan: ImpedancePlan, jacobians, kp_pd, kv_pd) -> tuple[np.ndarray, np.ndarray]:
    """Joint-space gains of a plan along its trajectory (Sec. VI-D): :func:`lfd.control.to_joint_space`
    on ``plan.Kp``, ``plan.Kv``.

    ``Kθp_t = J(θ_t)^T Kp_t J(θ_t) + Kθp,pd`` and ``Kθv_t = J(θ_t)^T Kv_t J(θ_t) + Kθv,pd``, with
    ``jacobians`` of shape (T, d, n_joints) at the planned joint angles (m/rad) and the low joint PD
    gains ``kp_pd`` (N m/rad), ``kv_pd`` (N m s/rad); returns ``(Kp_theta, Kv_theta)``, each of shape
    (T, n_joints, n_joints).
    """
    if not isinstance(plan, ImpedancePlan):
        raise ValueError(f"plan must be an ImpedancePlan, got {type(plan).__name__}")
    J = np.asarray(jacobians, dtype=float)
    T, d = plan.n_steps, plan.n_dims
    if J.ndim != 3 or J.shape[0] != T or J.shape[1] != d:
        raise ValueError(f"jacobians must have shape (T={T}, d={d}, n_joints), got shape {J.shape}")
    return _joint_gains(plan.Kp, plan.Kv, J, kp_pd, kv_pd)  # Sec. VI-D
