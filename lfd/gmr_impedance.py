"""Variable impedance from the demonstrations' variability by Gaussian mixture regression (GMR).

The family of methods paper 001 cites as similar (Sec. VI-A: "least-squares methods proposed in
prior work for learning variable-impedance motions from demonstrations"), here as in

* S. Calinon, I. Sardellitti and D. G. Caldwell, "Learning-based control strategy for safe
  human-robot interaction exploiting task and robot redundancies", IEEE/RSJ IROS 2010,
  pp. 249-254 (stiffness from the inverse of the covariance of the demonstrations, its
  eigenvalues mapped into a range of admissible stiffness);
* P. Kormushev, S. Calinon and D. G. Caldwell, "Imitation learning of positional and force
  skills demonstrated via kinesthetic teaching and haptic input", Advanced Robotics 25(5),
  2011, pp. 581-603 (positional and force profiles encoded together against time, reproduced by
  a task-space controller with variable stiffness plus the force profile as feed-forward;
  stiffness eigenvalues bounded to ``[κ_min, κ_max]``);
* the GMR itself: S. Calinon, F. Guenter and A. Billard, "On learning, representing and
  generalizing a task in a humanoid robot", IEEE Trans. SMC-B 37(2), 2007.

Only the first pages of these papers (abstract, introduction) could be read here, so their
equation numbers are not cited and the summaries above, beyond those pages, are from the
literature's common account of the method; the equations are numbered (G1)-(G7) below and the
code refers to those numbers.

Model
-----
Per arm ``a`` (``arm_dims`` position coordinates ``q_a`` and the matching forces ``u_a``), a
Gaussian mixture with ``K`` full-covariance components is fitted by EM to the samples
``x = (t, q_a, u_a)`` of all (warped, time-aligned) demonstrations, time being the input::

    p(x) = sum_i pi_i N(x; mu_i, Sigma_i),  mu_i = (mu_t,i, mu_y,i), y = (q_a, u_a)       (G1)

Gaussian mixture regression conditions it on time::

    h_i(t)    = pi_i N(t; mu_t,i, s_tt,i) / sum_j pi_j N(t; mu_t,j, s_tt,j)               (G2)
    mu_i(t)   = mu_y,i + Sigma_yt,i (t - mu_t,i) / s_tt,i                                (G3)
    Sigma_i^y = Sigma_yy,i - Sigma_yt,i Sigma_ty,i / s_tt,i                              (G4)
    mu(t)     = sum_i h_i(t) mu_i(t)                                                     (G5)
    Sigma(t)  = sum_i h_i(t) (Sigma_i^y + mu_i(t) mu_i(t)^T) - mu(t) mu(t)^T              (G6)

(G6) is the exact covariance of the conditional mixture (law of total covariance). The mean path
``q̄(t)`` and the force feed-forward ``ū(t)`` are the ``q`` and ``u`` parts of ``mu(t)``; the
velocity ``q̄d(t)`` is its finite difference over the time axis (as for ``ours``, paper 001
Sec. V-B). The stiffness comes from the position block ``Sigma_qq(t)`` (Calinon et al. 2010):
with ``Sigma_qq(t) + s_min^2 I = V diag(c) V^T``, the precisions ``lambda = 1 / c`` are mapped
linearly into ``[K_min, K_max]``::

    K_k(t) = K_min + (K_max - K_min) (lambda_k(t) - lambda_lo) / (lambda_hi - lambda_lo)
    Kp(t)  = V diag(K(t)) V^T,  Kv(t) = V diag(2 zeta sqrt(m K(t))) V^T                  (G7)

``lambda_lo`` and ``lambda_hi`` are the smallest and largest precision over the training time
steps, every arm and every direction: the direction and time where the demonstrations agree best
gets ``K_max``, the one where they vary most gets ``K_min``; in between, stiffness grows linearly
with precision. The damping is critical (``zeta = 1``) for the arm's Cartesian mass ``m`` in
every eigen-direction (per unit mass, ``κ^V = 2 sqrt(κ^P)``), as the robot's default gains are
(``lfd.sim.params.DEFAULT_KV_N_S_M``). The demonstrations' recorded forces enter only through
``ū(t)``: unlike paper 001 (Sec. VI-A), the gains are not the force's regression on the pose.

The number of components ``K`` is chosen on the training demonstrations only, from
1, 2, 3, 4, 6, 8, 12, ... up to ``max_components`` (:func:`candidate_components`).
``selection="lodo"`` (default) leaves one demonstration out at a time (as the sculpting
policies choose their hyper-parameters) and scores each ``K`` twice on the held-out
demonstration, once for each part the plan is made of. Its positions' log-likelihood under the
others' regression, ``log sum_i h_i(t) N(q; mu_q,i(t), Sigma_qq,i + s_min^2 I)``, scores the
positional spread (with the same floor ``s_min`` as (G7), so a coordinate the demonstrations
repeat to within the robot's repeatability, the board's normal while erasing, cannot dominate
it); a held-out squared error alone would ignore the spread and, on demonstrations whose spread
changes along a straight path, pick one component and a constant stiffness. The held-out mean
squared distance of its positions from the GMR mean path, m^2, scores the path: with four
training demonstrations the likelihood favours a few wide components (on the rope it takes
a few components, whose mean path cuts inside the reach-grasp-pull corners; see
``tests/test_gmr_impedance.py::test_leave_one_demo_out_follows_a_cornered_path_the_likelihood_alone_would_cut``),
which a path error does not. For each score the fewest components within one standard
error of its best are taken (the one-standard-error rule, Hastie, Tibshirani & Friedman, The
Elements of Statistical Learning, 2nd ed., Sec. 7.10), and ``K`` is the larger of the two: the
fewest components that predict both a new demonstration's path and its spread. ``"bic"`` takes the smallest BIC of the
mixture on all demos; the samples of a demo are correlated in time, so it tends to the largest
``K``. EM starts from ``K`` equal time slices of the data (a time-based initialisation), so the
fit is deterministic.

Only numpy, scipy and scikit-learn's :class:`~sklearn.mixture.GaussianMixture` are used.
"""

from __future__ import annotations

import logging
import numbers
from collections.abc import Mapping

import numpy as np
from scipy.special import logsumexp
from sklearn.base import BaseEstimator
from sklearn.exceptions import NotFittedError
from sklearn.mixture import GaussianMixture
from threadpoolctl import threadpool_limits

from .impedance import _FORCE_KEYS, _POSITION_KEYS, _TIME_KEYS, ImpedancePlan, _check_times, _get, _stack_demos

__all__ = ["GMRImpedance", "fit_gmr_impedance", "candidate_components", "SELECTIONS"]

logger = logging.getLogger(__name__)

#: Ways of choosing the number of mixture components on the training demos.
SELECTIONS = ("lodo", "bic")

#: Relative floor on a coordinate's standard deviation when the features are standardised for EM
#: (a coordinate that never moves is not divided by zero).
_STD_FLOOR_REL = 1e-12


def candidate_components(max_components: int) -> list[int]:
    """Numbers of components tried: 1, 2, 3, 4, 6, 8, 12, 16, 24, ... (about 1.5x apart) up to and
    including ``max_components``."""
    out, k = [], 1
    while k < max_components:
        out.append(k)
        k = k + 1 if k < 4 else (k * 3) // 2 if k & (k - 1) == 0 else (k * 4) // 3  # 4, 6, 8, 12, 16, 24, ...
    return out + [int(max_components)]


def _position_loglik(gm: GaussianMixture, t: np.ndarray, q: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """``log p(q | t)`` of the conditional mixture ``sum_i h_i(t) N(q; mu_q,i(t), Sigma_qq,i + diag(floor))``
    for the first ``k = q.shape[1]`` outputs (standardised units), shape (N,)."""
    h, mui, Sy, _, _ = _gmr(gm, t)
    k = q.shape[1]
    L = np.linalg.cholesky(Sy[:, :k, :k] + np.diag(floor)[None])  # (K, k, k)
    r = q[:, None, :] - mui[:, :, :k]  # (N, K, k)
    z = np.linalg.solve(L[None], r[..., None])[..., 0]
    logdet = 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
    logn = -0.5 * (np.sum(z**2, axis=2) + logdet[None] + k * np.log(2 * np.pi))
    with np.errstate(divide="ignore"):
        return logsumexp(np.log(h) + logn, axis=1)


def _one_se(cands, score: np.ndarray, se: np.ndarray) -> int:
    """The fewest of ``cands`` whose ``score`` lies within one ``se`` of the best (higher is better);
    ``cands[0]`` where no score is finite (BIC's NaN path score)."""
    if not np.isfinite(score).any():
        return int(cands[0])
    best = int(np.nanargmax(score))
    within = np.nan_to_num(score, nan=-np.inf) >= score[best] - se[best]
    return int(cands[int(np.argmax(within))])


def _real(x, name: str, *, low: float | None = None, strict: bool = False) -> float:
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {x!r}")
    v = float(x)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {x!r}")
    if low is not None and (v < low or (strict and v == low)):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {low:g}, got {x!r}")
    return v


def _integer(x, name: str, low: int) -> int:
    if isinstance(x, bool) or not isinstance(x, numbers.Integral):
        if isinstance(x, numbers.Real) and float(x).is_integer():
            x = int(x)
        else:
            raise ValueError(f"{name} must be an integer >= {low}, got {x!r}")
    if int(x) < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {x!r}")
    return int(x)


def _gmr(gm: GaussianMixture, t: np.ndarray):
    """GMR of a mixture over (t, y) on 1-D inputs ``t`` (standardised units), (G2)-(G6).

    Returns ``h`` (N, K), the components' conditional means ``mu_i(t)`` (N, K, p), their
    conditional covariances ``Sigma_i^y`` (K, p, p), the mean ``mu(t)`` (N, p) and the
    covariance ``Sigma(t)`` (N, p, p).
    """
    mu, S, w = gm.means_, gm.covariances_, gm.weights_
    mt, my = mu[:, 0], mu[:, 1:]
    stt = S[:, 0, 0]
    Syt = S[:, 1:, 0]
    Syy = S[:, 1:, 1:]
    dt = t[:, None] - mt[None, :]
    # (G2) in log space
    logp = np.log(w)[None, :] - 0.5 * (np.log(2 * np.pi * stt)[None, :] + dt**2 / stt[None, :])
    h = np.exp(logp - logsumexp(logp, axis=1, keepdims=True))
    mui = my[None] + (Syt / stt[:, None])[None] * dt[..., None]  # (G3)
    Sy = Syy - np.einsum("ki,kj->kij", Syt, Syt) / stt[:, None, None]  # (G4)
    m = np.einsum("nk,nkp->np", h, mui)  # (G5)
    second = np.einsum("nk,kpq->npq", h, Sy) + np.einsum("nk,nkp,nkq->npq", h, mui, mui)
    cov = second - np.einsum("np,nq->npq", m, m)  # (G6)
    return h, mui, Sy, m, 0.5 * (cov + np.swapaxes(cov, 1, 2))


class GMRImpedance(BaseEstimator):
    """Variable-impedance plan from demonstration variability by Gaussian mixture regression.

    The model and its sources are in the module docstring, (G1)-(G7): one Gaussian mixture over
    ``(t, q_a, u_a)`` per arm; the regression on time gives the mean path, the force
    feed-forward and the positional covariance; stiffness is the precision mapped into
    ``[K_min, K_max]``, damping critical for the mass ``mass``.

    Parameters
    ----------
    n_components : int or None, default None
        Number of mixture components ``K`` per arm; ``None`` chooses it from
        :func:`candidate_components` ``(max_components)`` by ``selection``.
    max_components : int, default 64
        Largest ``K`` tried when ``n_components`` is None (>= 1).
    selection : {"lodo", "bic"}, default "lodo"
        ``"lodo"``: leave-one-demonstration-out, the larger of the one-standard-error choices
        by the held-out positions' log-likelihood and by their squared distance from the mean path; ``"bic"``: the
        smallest BIC of the mixture on all demos (see
        the module docstring).
    K_min : float, default 0.0
        Stiffness of the least precise direction, N/m (>= 0). 0 is the floor ``ours`` has too
        (negative gains clipped to zero, paper 001 Sec. VI-B), so both span ``[0, K_max]``.
    K_max : float, default 1500.0
        Stiffness of the most precise direction, N/m (> ``K_min``): the robot's default
        Cartesian stiffness (``lfd.sim.params.DEFAULT_KP_N_M``), the admissible maximum.
    mass : float, default 6.5
        Cartesian mass for the critical damping, kg (> 0): the Panda's translational inertia at
        the studies' poses (``lfd.sim.params.PANDA_CARTESIAN_MASS_KG``).
    damping_ratio : float, default 1.0
        ``zeta`` in (G7) (>= 0); 1 is critical damping.
    min_std : float, default 1e-4
        Floor ``s_min`` added in quadrature to the positional spread before it is inverted, m
        (> 0): demonstrations cannot agree better than the robot repeats a pose (Franka Panda
        datasheet: pose repeatability ±0.1 mm, ISO 9283). It bounds the precision of a
        coordinate that never varies, in (G7) and in the held-out likelihood of ``"lodo"``.
    arm_dims : int, default 3
        Position coordinates per arm; the ``d`` coordinates of ``q`` are ``d / arm_dims`` arms,
        each with its own mixture (no coupling between arms, as the joint-space law executes
        them).
    fit_steps : int or None, default 200
        Time steps per demonstration given to EM (evenly spaced over the aligned time axis;
        ``None``: all). The regression is evaluated at every step.
    reg_covar : float, default 1e-6
        Ridge added to the components' covariances by EM, in units of each feature's variance
        over all demos (features are standardised before EM) (> 0).
    max_iter : int, default 500
        EM iterations per fit.
    tol : float, default 1e-4
        EM convergence threshold on the lower bound (per sample).
    random_state : int, default 0
        Passed to :class:`~sklearn.mixture.GaussianMixture`; EM starts from equal time slices,
        so the result does not depend on it.

    Attributes
    ----------
    n_components_ : ndarray of int, shape (n_arms,)
        ``K`` of each arm's mixture.
    mixtures_ : list of GaussianMixture
        Each arm's mixture over the standardised ``(t, q_a, u_a)``.
    scores_ : ndarray, shape (n_arms, max_components)
        Selection score of each candidate ``K`` (column ``K - 1``): the mean held-out
        log-likelihood per sample (standardised units) for ``"lodo"``, minus BIC for ``"bic"``;
        higher is better; NaN where not computed.
    score_se_ : ndarray, shape (n_arms, max_components)
        Standard error of ``scores_`` over the left-out demos (0 for ``"bic"``).
    path_scores_ : ndarray, shape (n_arms, max_components)
        Held-out mean squared distance from the GMR mean path, m^2, for ``"lodo"`` (lower is
        better); NaN where not computed and for ``"bic"``.
    precision_range_ : tuple of float
        ``(lambda_lo, lambda_hi)`` of (G7), 1/m^2.
    t_ : ndarray, shape (T,)
        Training time axis, s.
    n_demos_ : int
    n_arms_ : int
    n_dims_ : int
        ``d``.
    """

    def __init__(
        self,
        n_components=None,
        max_components=64,
        selection="lodo",
        K_min=0.0,
        K_max=1500.0,
        mass=6.5,
        damping_ratio=1.0,
        min_std=1e-4,
        arm_dims=3,
        fit_steps=200,
        reg_covar=1e-6,
        max_iter=500,
        tol=1e-4,
        random_state=0,
    ):
        self.n_components = n_components
        self.max_components = max_components
        self.selection = selection
        self.K_min = K_min
        self.K_max = K_max
        self.mass = mass
        self.damping_ratio = damping_ratio
        self.min_std = min_std
        self.arm_dims = arm_dims
        self.fit_steps = fit_steps
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.tol = tol
        self.random_state = random_state

    # ------------------------------------------------------------------ checks
    def _check_params(self) -> dict:
        p = {}
        p["n_components"] = None if self.n_components is None else _integer(self.n_components, "n_components", 1)
        p["max_components"] = _integer(self.max_components, "max_components", 1)
        if self.selection not in SELECTIONS:
            raise ValueError(f"selection must be one of {SELECTIONS}, got {self.selection!r}")
        p["K_min"] = _real(self.K_min, "K_min", low=0.0)
        p["K_max"] = _real(self.K_max, "K_max", low=0.0, strict=True)
        if p["K_max"] <= p["K_min"]:
            raise ValueError(f"K_max ({p['K_max']:g} N/m) must be larger than K_min ({p['K_min']:g} N/m)")
        p["mass"] = _real(self.mass, "mass", low=0.0, strict=True)
        p["damping_ratio"] = _real(self.damping_ratio, "damping_ratio", low=0.0)
        p["min_std"] = _real(self.min_std, "min_std", low=0.0, strict=True)
        p["arm_dims"] = _integer(self.arm_dims, "arm_dims", 1)
        p["fit_steps"] = None if self.fit_steps is None else _integer(self.fit_steps, "fit_steps", 2)
        p["reg_covar"] = _real(self.reg_covar, "reg_covar", low=0.0, strict=True)
        p["max_iter"] = _integer(self.max_iter, "max_iter", 1)
        p["tol"] = _real(self.tol, "tol", low=0.0, strict=True)
        if not isinstance(self.random_state, numbers.Integral) or isinstance(self.random_state, bool):
            raise ValueError(f"random_state must be an integer seed, got {self.random_state!r}")
        return p

    def _check_data(self, q, u, t, arm_dims: int):
        Q = _stack_demos(q, "q")
        U = _stack_demos(u, "u")
        D, T, d = Q.shape
        if D < 2:
            raise ValueError(f"q: need at least 2 demonstrations to estimate their variability, got {D}")
        if U.shape != Q.shape:
            raise ValueError(
                f"u has shape {U.shape} but q has {Q.shape}; poses and forces must be (n_demos, T, d) "
                "of the same demos, time-aligned to the same T"
            )
        if T < 2 or d < 1:
            raise ValueError(f"q must have at least 2 time steps and 1 dimension, got shape {Q.shape}")
        if d % arm_dims:
            raise ValueError(
                f"q has d={d} coordinates, not a multiple of arm_dims={arm_dims}; set arm_dims to the "
                "position coordinates per arm (3 for positions)"
            )
        for name, a in (("q", Q), ("u", U)):
            if not np.all(np.isfinite(a)):
                bad = np.argwhere(~np.isfinite(a))[0]
                raise ValueError(
                    f"{name} contains NaN or infinite values (first at demo {bad[0]}, step {bad[1]}, "
                    f"dim {bad[2]}); remove or repair that demonstration"
                )
        tt = _check_times(t, T)
        return Q, U, tt

    def _require_fitted(self):
        if not hasattr(self, "mixtures_"):
            raise NotFittedError(f"this {type(self).__name__} is not fitted yet; call fit(q, u, t) first")

    # --------------------------------------------------------------------- fit
    def fit(self, q, u, t):
        """Fit one mixture per arm to the aligned demonstrations.

        Parameters
        ----------
        q : ndarray, shape (D, T, d), or sequence of D arrays (T, d)
            Warped, time-aligned poses, m; ``D >= 2``, ``d`` a multiple of ``arm_dims``.
        u : ndarray, shape (D, T, d)
            The demos' forces at the end effector, N.
        t : ndarray, shape (T,)
            Strictly increasing time stamps of the aligned steps, s.

        Returns
        -------
        self

        Raises
        ------
        ValueError
            Fewer than 2 demos, mismatched shapes, NaN or infinite values, non-increasing ``t``,
            or a bad hyper-parameter (the message names it).
        """
        p = self._check_params()
        Q, U, tt = self._check_data(q, u, t, p["arm_dims"])
        # EM on (1 + 2 arm_dims)-dimensional samples: BLAS threads only contend (10x slower on a loaded machine)
        with threadpool_limits(limits=1, user_api="blas"):
            return self._fit(Q, U, tt, p)

    def _fit(self, Q, U, tt, p):
        D, T, d = Q.shape
        k = p["arm_dims"]
        n_arms = d // k
        steps = (
            np.arange(T)
            if p["fit_steps"] is None or p["fit_steps"] >= T
            else np.unique(np.round(np.linspace(0, T - 1, p["fit_steps"])).astype(int))
        )
        cands = [p["n_components"]] if p["n_components"] is not None else candidate_components(p["max_components"])
        mixtures, chosen, scales = [], [], []
        scores = np.full((n_arms, max(p["max_components"], max(cands))), np.nan)
        ses = np.full_like(scores, np.nan)
        path_scores = np.full_like(scores, np.nan)
        for a in range(n_arms):
            sl = slice(a * k, (a + 1) * k)
            # samples x = (t, q_a, u_a) of every demo at the fitting steps, (G1)
            X = np.concatenate(
                [np.broadcast_to(tt[steps][None, :, None], (D, steps.size, 1)), Q[:, steps, sl], U[:, steps, sl]],
                axis=2,
            )  # (D, S, 1 + 2k)
            mean = X.reshape(-1, X.shape[2]).mean(axis=0)
            std = X.reshape(-1, X.shape[2]).std(axis=0)
            std = np.maximum(std, _STD_FLOOR_REL * np.maximum(np.abs(mean), 1.0))
            Z = (X - mean) / std
            if len(cands) > 1:
                path = np.full(len(cands), np.nan)
                path_se = np.full(len(cands), np.nan)
                for i, K in enumerate(cands):
                    (scores[a, K - 1], ses[a, K - 1]), (path[i], path_se[i]) = self._score(
                        Z, K, p, (p["min_std"] / std[1 : 1 + k]) ** 2, std[1 : 1 + k]
                    )
                K_best = max(
                    _one_se(cands, scores[a, [K - 1 for K in cands]], ses[a, [K - 1 for K in cands]]),
                    _one_se(cands, -path, path_se),
                )
                path_scores[a, [K - 1 for K in cands]] = path
            else:
                K_best = cands[0]
            gm = self._em(Z.reshape(-1, Z.shape[2]), K_best, p)
            logger.debug(
                "GMR arm %d: K=%d components (%s), scores %s",
                a,
                K_best,
                self.selection,
                np.round(scores[a], 3).tolist(),
            )
            mixtures.append(gm)
            chosen.append(K_best)
            scales.append((mean, std))
        self.mixtures_ = mixtures
        self.n_components_ = np.asarray(chosen, int)
        self.scores_ = scores
        self.score_se_ = ses
        self.path_scores_ = path_scores
        self._scales = scales
        self._p = p
        self.t_ = tt.copy()
        self.n_demos_, self.n_arms_, self.n_dims_ = D, n_arms, d
        # precision range of (G7) over the training steps, every arm and direction
        lam = np.concatenate([self._precisions(a, tt)[0].ravel() for a in range(n_arms)])
        self.precision_range_ = (float(lam.min()), float(lam.max()))
        return self

    def _em(self, Z: np.ndarray, K: int, p: dict) -> GaussianMixture:
        """EM from K equal time slices of the standardised samples Z (N, 1 + 2k)."""
        n, m = Z.shape
        if n < K * 2:
            raise ValueError(
                f"{K} mixture components need at least {2 * K} samples, got {n}; lower "
                "max_components/n_components or raise fit_steps"
            )
        edges = np.linspace(Z[:, 0].min(), Z[:, 0].max(), K + 1)
        idx = np.clip(np.searchsorted(edges, Z[:, 0], side="right") - 1, 0, K - 1)
        means = np.zeros((K, m))
        precisions = np.zeros((K, m, m))
        weights = np.zeros(K)
        for i in range(K):
            zi = Z[idx == i]
            if zi.shape[0] < 2:  # an empty slice: the whole data's moments
                zi = Z
            means[i] = zi.mean(axis=0)
            C = np.cov(zi, rowvar=False, bias=True) + p["reg_covar"] * np.eye(m)
            precisions[i] = np.linalg.inv(C)
            weights[i] = max((idx == i).sum(), 1)
        # init_params: the explicit weights, means and precisions replace whatever it computes
        gm = GaussianMixture(
            n_components=K,
            covariance_type="full",
            reg_covar=p["reg_covar"],
            max_iter=p["max_iter"],
            tol=p["tol"],
            init_params="random_from_data",
            random_state=int(self.random_state),
            weights_init=weights / weights.sum(),
            means_init=means,
            precisions_init=0.5 * (precisions + np.swapaxes(precisions, 1, 2)),
        )
        return gm.fit(Z)

    def _score(self, Z: np.ndarray, K: int, p: dict, floor: np.ndarray, q_std: np.ndarray):
        """Selection scores of K on the standardised demos Z (D, S, 1 + 2k).

        Returns ``(score, se)`` (higher is better) and ``(path, path_se)``: for ``"lodo"`` the
        mean held-out log-likelihood and the held-out mean squared path error, m^2 (``q_std``
        converts to metres), each with its standard error over the left-out demos; for
        ``"bic"`` minus the BIC, SE 0, and a NaN path score.
        """
        D = Z.shape[0]
        if self.selection == "bic":
            flat = Z.reshape(-1, Z.shape[2])
            return (-float(self._em(flat, K, p).bic(flat)), 0.0), (np.nan, np.nan)
        k = p["arm_dims"]
        ll, se2 = [], []
        for j in range(D):  # leave demo j out: its positions under the others' GMR
            train = np.delete(Z, j, axis=0).reshape(-1, Z.shape[2])
            gm = self._em(train, K, p)
            ll.append(_position_loglik(gm, Z[j, :, 0], Z[j, :, 1 : 1 + k], floor).mean())
            m = _gmr(gm, Z[j, :, 0])[3][:, :k]
            se2.append(float(np.mean(np.sum(((m - Z[j, :, 1 : 1 + k]) * q_std) ** 2, axis=1))))
        sem = np.sqrt(D)
        return (
            (float(np.mean(ll)), float(np.std(ll, ddof=1) / sem)),
            (float(np.mean(se2)), float(np.std(se2, ddof=1) / sem)),
        )

    # ---------------------------------------------------------------- predict
    def _regress(self, a: int, t: np.ndarray):
        """GMR of arm ``a`` at times ``t`` (s) in SI units: mean (N, 2k) and covariance (N, 2k, 2k)."""
        mean, std = self._scales[a]
        ts = (t - mean[0]) / std[0]
        _, _, _, m, C = _gmr(self.mixtures_[a], ts)
        sy = std[1:]
        return mean[1:] + m * sy, C * sy[None, :, None] * sy[None, None, :]

    def _precisions(self, a: int, t: np.ndarray):
        """Precision eigenvalues (N, k), 1/m^2, and eigenvectors (N, k, k) of arm ``a``'s positions."""
        k = self._p["arm_dims"]
        _, C = self._regress(a, t)
        Cq = C[:, :k, :k] + self._p["min_std"] ** 2 * np.eye(k)
        c, V = np.linalg.eigh(Cq)
        return 1.0 / c, V

    def predict(self, t=None):
        """Mean pose, mean force and positional covariance at times ``t`` by GMR, (G5)-(G6).

        Parameters
        ----------
        t : ndarray, shape (N,), optional
            Query times, s (default: the training time axis).

        Returns
        -------
        q_mean : ndarray, shape (N, d)
            Mean pose, m.
        u_mean : ndarray, shape (N, d)
            Mean force, N.
        cov_q : ndarray, shape (N, n_arms, arm_dims, arm_dims)
            Conditional covariance of each arm's position, m^2.
        """
        self._require_fitted()
        tt = self.t_ if t is None else np.asarray(t, dtype=float)
        if tt.ndim != 1 or not np.all(np.isfinite(tt)):
            raise ValueError(f"t must be a finite 1-D array of times (s), got shape {np.shape(tt)}")
        k = self._p["arm_dims"]
        qm, um, cq = [], [], []
        for a in range(self.n_arms_):
            m, C = self._regress(a, tt)
            qm.append(m[:, :k])
            um.append(m[:, k:])
            cq.append(C[:, :k, :k])
        return np.concatenate(qm, axis=1), np.concatenate(um, axis=1), np.stack(cq, axis=1)

    def gains(self, t=None):
        """Stiffness and damping at times ``t``, (G7).

        Returns
        -------
        Kp : ndarray, shape (N, d, d)
            Block-diagonal stiffness (one symmetric ``arm_dims`` block per arm), N/m, eigenvalues
            in ``[K_min, K_max]``.
        Kv : ndarray, shape (N, d, d)
            Damping, N s/m: ``Kv Kv = 4 zeta^2 mass Kp`` blockwise.
        """
        self._require_fitted()
        tt = self.t_ if t is None else np.asarray(t, dtype=float)
        if tt.ndim != 1 or not np.all(np.isfinite(tt)):
            raise ValueError(f"t must be a finite 1-D array of times (s), got shape {np.shape(tt)}")
        p = self._p
        k = p["arm_dims"]
        lo, hi = self.precision_range_
        N = tt.shape[0]
        Kp = np.zeros((N, self.n_dims_, self.n_dims_))
        Kv = np.zeros_like(Kp)
        for a in range(self.n_arms_):
            lam, V = self._precisions(a, tt)
            frac = (lam - lo) / (hi - lo) if hi > lo else np.ones_like(lam)  # equal precision everywhere: K_max
            K = p["K_min"] + (p["K_max"] - p["K_min"]) * np.clip(frac, 0.0, 1.0)  # (G7)
            B = 2.0 * p["damping_ratio"] * np.sqrt(p["mass"] * K)  # critical damping per eigen-direction
            sl = slice(a * k, (a + 1) * k)
            Vt = np.swapaxes(V, 1, 2)
            Kp[:, sl, sl] = (V * K[:, None, :]) @ Vt
            Kv[:, sl, sl] = (V * B[:, None, :]) @ Vt
        return Kp, Kv

    def plan(self) -> ImpedancePlan:
        """The fitted model as an :class:`~lfd.impedance.ImpedancePlan` on the training time axis.

        ``q_mean``, ``u_mean`` by (G5); ``qd_mean`` the finite difference of ``q_mean``
        (``numpy.gradient`` over ``t``); ``Kp``, ``Kv`` by (G7) (``Kp_raw``, ``Kv_raw`` the
        same: no constraint is applied); ``cov`` the conditional covariance (G6) of each arm's
        ``(q_a, u_a)``, shape (T, n_arms, 2 arm_dims, 2 arm_dims). The fields of paper 001's
        prior (``sigma``, ``K0p``, ``K0v``, ``wp``, ``wv``, ``nu``) do not apply and are NaN.
        """
        self._require_fitted()
        tt = self.t_
        q_mean, u_mean, _ = self.predict(tt)
        Kp, Kv = self.gains(tt)
        cov = np.stack([self._regress(a, tt)[1] for a in range(self.n_arms_)], axis=1)
        nan = float("nan")
        return ImpedancePlan(
            t=tt.copy(),
            q_mean=q_mean,
            qd_mean=np.gradient(q_mean, tt, axis=0),
            u_mean=u_mean,
            Kp=Kp,
            Kv=Kv,
            Kp_raw=Kp.copy(),
            Kv_raw=Kv.copy(),
            cov=cov,
            sigma=nan,
            K0p=nan,
            K0v=nan,
            wp=nan,
            wv=nan,
            nu=nan,
            per_dof=False,
            joint=False,
            constraint="none",
            n_demos=self.n_demos_,
        )


def fit_gmr_impedance(aligned_demos, *, t=None, **params) -> ImpedancePlan:
    """Fit :class:`GMRImpedance` to aligned demonstrations and return its plan.

    Parameters
    ----------
    aligned_demos : mapping or object
        Stacked poses ``(D, T, d)`` in m and forces ``(D, T, d)`` in N and the times ``(T,)`` in
        s, under the keys :func:`lfd.impedance.fit_variable_impedance` accepts (``q``/``u``/``t``,
        e.g. :meth:`lfd.warped_demos.WarpedDemos.as_mapping`).
    t : ndarray, shape (T,), optional
        Time stamps, s; overrides those in ``aligned_demos``.
    **params
        Hyper-parameters of :class:`GMRImpedance`.

    Returns
    -------
    ImpedancePlan
    """
    if not isinstance(aligned_demos, Mapping) and _get(aligned_demos, _POSITION_KEYS, "", False) is None:
        raise ValueError(
            f"aligned_demos must be a mapping or object with poses, forces and times (keys "
            f"{list(_POSITION_KEYS)}, {list(_FORCE_KEYS)}, {list(_TIME_KEYS)}), got "
            f"{type(aligned_demos).__name__}"
        )
    q = _get(aligned_demos, _POSITION_KEYS, "poses")
    u = _get(aligned_demos, _FORCE_KEYS, "forces")
    tt = t if t is not None else _get(aligned_demos, _TIME_KEYS, "times")
    return GMRImpedance(**params).fit(q, u, tt).plan()
