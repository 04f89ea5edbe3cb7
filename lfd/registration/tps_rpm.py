"""TPS-RPM: thin plate spline robust point matching (Chui & Rangarajan; paper 001, Sec. IV-A).

Registers a demonstration-scene cloud ``x`` (``n`` points) to a test-scene cloud ``y`` (``m``
points) with a forward warp ``f`` (source -> target) and, by default, a backward warp ``g``
(target -> source) that share one soft correspondence matrix, as the Berkeley reference
implementation's ``tps_rpm_bij`` does.  Both warps are 3-D thin plate splines
(:class:`~lfd.registration.tps.TPS`: ``f(p) = p B + t + sum_j W_j k(||p - c_j||)``, ``k(r) = -r``,
with ``B`` (3, 3) applied as a row-vector product and the centres ``c_j`` the warp's own cloud).
Correspondences and fits alternate while the temperature ``r`` (the correspondence length scale)
and the bending coefficient ``lambda`` decrease geometrically (deterministic annealing).

Units and shapes
----------------
Clouds, ``r``, spacings and warped points are in metres: ``source`` (n, 3), ``target`` (m, 3),
``n, m >= 5``, finite.  ``lambda`` multiplies the bending energy in a sum-of-squares objective
whose residuals are in m^2 (:meth:`TPS.fit`); affinities, priors, masses and the correspondence
matrix (n, m) are dimensionless.  Everything is float64.

Model
-----
Iteration ``k`` at ``(r_k, lambda_k)``:

1. Affinities (E-step).  ``kernel="laplace"`` (the reference's Euclidean distances)::

       A_ij = pi_i rho_j exp(-(||f(x_i) - y_j|| + ||x_i - g(y_j)||) / (2 r_k))

   (forward only: ``exp(-||f(x_i) - y_j|| / r_k)``; ``kernel="gaussian"``: squared distances over
   ``4 r_k^2``, forward only ``2 r_k^2``).  ``pi`` (n,) and ``rho`` (m,) are inlier priors in (0, 1].
2. Softassign (E-step).  :func:`sinkhorn` balances ``A`` with a slack (outlier) column and row of
   value ``outlier_prior``: every real row is normalised to the mass ``a`` and every real column
   to the mass ``b``, its slack entry included; the slack row and column are not normalised, so
   any point may stay unmatched (RPM's partial matching).  Result: the correspondences ``p_ij``.
3. Virtual targets (M-step): ``x'_i = sum_j p_ij y_j / sum_j p_ij`` with weight
   ``w_i = sum_j p_ij / a``; for ``g``, ``y'_j = sum_i p_ij x_i / sum_i p_ij``,
   ``v_j = sum_i p_ij / b``.  A point without matched mass keeps its current image, weight 0.
4. Weighted TPS fits (M-step), exact (:class:`~lfd.registration.tps.TPSFitter`), eq. (1) with
   weights: ``sum_i w_i ||x'_i - f(x_i)||^2 + lambda_k E_f + sum_a rot_reg_a ||B_a - e_a||^2``
   (``E_f = tr(W^T K W)``, :meth:`TPS.bending_energy`; ``B_a`` the row of input axis ``a``); the
   same for ``g``.

The choices of this implementation, beyond the reference:

* Count balance (``balance_counts``): ``a = min(1, M/N)`` and ``b = min(1, N/M)`` with the
  density-weighted point counts ``N = sum(pi)``, ``M = sum(rho)``, so both sides carry the same
  total mass ``min(N, M)`` and the TPS weights stay below 1.  The reference has ``a = b = 1``,
  with which a cloud with more points than the other is matched only in part.
* Density weighting (``density_prior``): ``pi_i = 1 / (1 + (d_i / (density_ratio median(d)))^
  density_power)``, ``d_i`` the distance from ``x_i`` to its ``density_k``-th nearest neighbour
  (``rho`` alike on ``y``), so isolated clutter cannot pull the warp during the wide early levels
  (with the defaults, points of a randomly resampled surface keep a prior above 0.9, isolated
  clutter drops below 0.1).  The reference's priors are uniform.
* Schedule: ``coarse_iter`` iterations at ``(rad_init, reg_init)``, then ``n_iter`` levels spaced
  geometrically (:func:`loglinspace`) with ``em_iter`` iterations each, then ``polish_iter``
  iterations at ``(rad_final, reg_final)``.  When the target is sparser than the source, ``r_k``
  is kept at least ``rad_floor * (s_y - s_x)``, ``s`` the median nearest-neighbour spacing.
* Initialisation: ``f_0(p) = p B_0 + t_0`` from density-weighted per-axis medians (the reference:
  plain medians, translation only) and, with ``init_scale``, ``B_0 = diag(s, s, 1)``, ``s`` the ratio
  of the in-plane (x, y) spreads clipped to [0.5, 2]; ``g_0 = f_0^-1``.  No rotation is estimated.
* Numerics: no epsilon is added to the correspondence matrix (rll/lfd's reference adds 1e-9).
* Cost (:class:`TPSRPMResult`): eq. (1) at the final correspondences and ``lambda``, divided by the
  matched weight ``sum_i w_i``, averaged over ``f`` and ``g``.

Invariants: the result is deterministic (no random numbers); permuting the target rows permutes the
correspondence columns and leaves the warps unchanged up to rounding (the source rows alike); rows of
the correspondence matrix sum to less than ``a`` and its columns to about less than ``b``; ``f`` has
the source points as centres, ``g`` the target points.  :class:`RegistrationError` is raised, rather
than a bad warp returned, when a warp becomes non-finite or the matched mass is below
``min_matched_fraction * min(n, m)``.

Defaults and their sources
--------------------------
"Reference": ``tps_rpm_bij`` in ``rapprentice/registration.py`` of the Berkeley code (the public
repositories joschu/rapprentice and rll/lfd, the latter also holding paper 001's ``lfd/lfmd``
code) and rll/lfd's ``registration/constants.py``.  "Benchmark": chosen on the synthetic rope and
towel cases of ``benchmarks/registration.py`` (rope 1.3-2 m, ~200 points, ~7 mm spacing; towel
0.68 x 0.42 to 0.9 x 0.45 m, ~400 points), the scale for which the metre-valued defaults are meant.

==========================================  =================  =====================================
parameter                                   default            source
==========================================  =================  =====================================
``bidirectional``, ``kernel``               True, "laplace"    reference
``rad_init``                                0.1 m              reference
``rad_final``                               3 mm               benchmark (reference: rll/lfd 5 mm,
                                                               joschu/rapprentice 1 cm)
``n_iter``                                  30                 benchmark (reference: 20)
``em_iter``                                 1                  reference (one fit per level)
``polish_iter``, ``coarse_iter``            5, 0               benchmark (reference: none)
``reg_init``, ``reg_final``                 0.1, 1e-3          reference
``rot_reg``                                 (1e-4, 1e-4, 0.1)  rll/lfd ``TpsConstant.ROT_REG``
                                                               (``tps_rpm_bij``: 1e-3 on every axis)
``outlier_prior``                           0.1                reference (``outlierprior``)
``n_sinkhorn``                              10                 reference (10 balancing sweeps)
``density_k``, ``density_ratio``,           4, 1.8, 8          benchmark
``density_power``
``balance_counts``, ``rad_floor``           True, 1.0          benchmark
``init_scale``                              True               benchmark
``min_matched_fraction``                    0.25               this implementation (a safeguard)
==========================================  =================  =====================================

Presets (:data:`PRESETS`, ``preset=``): ``"default"`` is the table above, which the deformable
studies use; ``"accurate"`` sets ``rot_reg`` 1e-3 on every axis and ``reg_final`` 3e-3, closer to
the reference on the benchmark's synthetic clouds, but its free vertical row of ``B``, which a thin
object on a table cannot determine, shrinks the heights of the simulator's rendered clouds.

Known limits: along a thin object (rope) tangential sliding is nearly free; with sparse clouds
(spacing above ~1.5 cm) or clutter, ``f(x)`` may land on the right curve but shifted by about one
point spacing along it; a regular grid rotated in its plane by ~0.2 rad or more aliases by one
lattice step.

Measurements, ablations and the history of these choices: ``docs/registration.md``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .pointcloud import validate_cloud
from .tps import TPS, TPSFitter, _rot_reg_vector

__all__ = ["TPSRPMResult", "RegistrationError", "tps_rpm", "loglinspace", "sinkhorn", "PRESETS"]

log = logging.getLogger(__name__)


class RegistrationError(RuntimeError):
    """TPS-RPM did not find an acceptable registration."""


@dataclass
class TPSRPMResult:
    """Result of :func:`tps_rpm`.

    Attributes
    ----------
    forward : TPS
        Warp from the source (demonstration) scene to the target (test) scene.
    backward : TPS or None
        Warp from the target to the source (``None`` if not bidirectional).
    correspondence : ndarray, shape (n_source, n_target)
        Final soft correspondence matrix (rows and columns sum to <= 1; the
        remainder is the outlier mass).
    cost : float
        Registration cost used to rank demonstrations (lower is closer), eq. (1)
        evaluated at the final correspondences and ``lambda``, normalised by the
        matched mass, averaged over the forward and backward warps:
        ``(sum_i w_i ||x'_i - f(x_i)||^2 + lambda E_f) / sum_i w_i`` (m^2-like).
    cost_terms : dict
        ``residual_f``, ``bending_f`` (:meth:`TPS.bending_energy`), and the
        ``_g`` counterparts, ``matched_fraction_source``, ``matched_fraction_target``.
    n_iter : int
        Number of correspondence/fit iterations run.
    """

    forward: TPS
    backward: TPS | None
    correspondence: np.ndarray
    cost: float
    cost_terms: dict = field(default_factory=dict)
    n_iter: int = 0

    # tuple-like convenience: ``f, cost = tps_rpm(...)``
    def __iter__(self):
        yield self.forward
        yield self.cost


def loglinspace(a: float, b: float, n: int) -> np.ndarray:
    """``n`` geometrically spaced values from ``a`` to ``b`` (both included)."""
    if n == 1:
        return np.array([float(b)])
    return np.exp(np.linspace(np.log(a), np.log(b), n))


def sinkhorn(
    aff: np.ndarray,
    outlier_prior,
    n_iter: int = 10,
    outlier_prior_col=None,
    row_mass: float = 1.0,
    col_mass: float = 1.0,
):
    """Balance an affinity matrix with an unnormalised outlier row and column.

    Parameters
    ----------
    aff : ndarray, shape (n, m)
        Non-negative affinities.
    outlier_prior : float or ndarray, shape (n,)
        Value of the slack entries (> 0) of the rows: a row or column whose
        affinities sum to much less than this is treated as an outlier.
    outlier_prior_col : float or ndarray, shape (m,), optional
        Slack entries of the columns (default: ``outlier_prior`` if scalar).
    n_iter : int
        Number of (column, row) normalisation sweeps; rows are normalised last.
    row_mass, col_mass : float, default 1
        Mass of every real row / column, slack entry included (``tps_rpm``
        passes ``min(1, m/n)`` and ``min(1, n/m)`` so that both sides carry
        the same total mass when the clouds have different point counts).

    Returns
    -------
    corr : ndarray, shape (n, m)
        ``diag(a) aff diag(b)``; each row sums to ``row_mass - a_i p`` and each
        column to about ``col_mass - b_j p``.
    """
    if not (row_mass > 0 and col_mass > 0):
        raise ValueError(f"row_mass and col_mass must be > 0, got {row_mass}, {col_mass}")
    n, m = aff.shape
    p_row = np.broadcast_to(np.asarray(outlier_prior, dtype=np.float64), (n,))
    if outlier_prior_col is None:
        outlier_prior_col = outlier_prior if np.ndim(outlier_prior) == 0 else float(np.mean(outlier_prior))
    p_col = np.broadcast_to(np.asarray(outlier_prior_col, dtype=np.float64), (m,))
    a = np.ones(n)
    b = np.ones(m)
    for _ in range(n_iter):
        b = col_mass / (a @ aff + p_col)
        a = row_mass / (aff @ b + p_row)
    return aff * a[:, None] * b[None, :]


def _sqdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances, clipped at 0.

    Parameters
    ----------
    a : ndarray, shape (n, 3)
    b : ndarray, shape (m, 3)
        Points (m).

    Returns
    -------
    ndarray, shape (n, m)
        ``||a_i - b_j||^2`` (m^2).
    """
    d = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * (a @ b.T)
    np.maximum(d, 0.0, out=d)
    return d


def _density_prior(x: np.ndarray, k: int, ratio: float, power: float) -> np.ndarray:
    """Inlier prior in (0, 1] from the distance to the k-th nearest neighbour.

    Parameters
    ----------
    x : ndarray, shape (n, 3)
        Cloud (m).
    k : int
        Neighbour rank (capped at ``n - 1``).
    ratio, power : float
        Knee (relative to the median distance) and steepness.

    Returns
    -------
    ndarray, shape (n,)
        ``1 / (1 + (d_k / (ratio median(d_k)))^power)``; all 1 if ``k < 1`` or the median is 0.
    """
    n = x.shape[0]
    k = min(k, n - 1)
    if k < 1:
        return np.ones(n)
    d, _ = cKDTree(x).query(x, k=k + 1)
    dk = d[:, -1]
    ref = np.median(dk)
    if ref <= 0:
        return np.ones(n)
    return 1.0 / (1.0 + (dk / (ratio * ref)) ** power)


def _spacing(x: np.ndarray) -> float:
    """Median nearest-neighbour distance of a cloud (m)."""
    d, _ = cKDTree(x).query(x, k=2)
    return float(np.median(d[:, 1]))


#: Named parameter sets for :func:`tps_rpm` (``preset=``; in a study's config
#: ``params.registration.preset``).  ``"default"``: the defaults, which the
#: deformable studies use.  ``"accurate"``: ``rot_reg`` 1e-3 on every axis (the
#: reference's value) and final ``lambda`` 3e-3, closer to the reference on the
#: synthetic clouds of ``benchmarks/registration.py``, but its free vertical row
#: of ``B`` shrinks the heights of the simulator's rendered clouds (module
#: docstring; measurements in docs/registration.md).
PRESETS = {
    "default": {},
    "accurate": {"rot_reg": 1e-3, "reg_final": 3e-3},
}


def _weighted_median(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per-axis weighted median.

    Parameters
    ----------
    x : ndarray, shape (n, d)
        Points (m).
    w : ndarray, shape (n,)
        Non-negative weights, not all 0.

    Returns
    -------
    ndarray, shape (d,)
        Per axis, the first sorted coordinate whose cumulative weight reaches half the total (m).
    """
    out = np.empty(x.shape[1])
    for d in range(x.shape[1]):
        order = np.argsort(x[:, d])
        cw = np.cumsum(w[order])
        out[d] = x[order[np.searchsorted(cw, 0.5 * cw[-1])], d]
    return out


def _init_affine(x, y, wx, wy, init_scale: bool):
    """Robust initial linear part and translation mapping x -> y.

    Parameters
    ----------
    x : ndarray, shape (n, 3)
        Source cloud (m).
    y : ndarray, shape (m, 3)
        Target cloud (m).
    wx, wy : ndarray, shapes (n,) and (m,)
        Inlier priors of the points.
    init_scale : bool
        Estimate the isotropic in-plane scale ``s`` (ratio of the weighted (x, y) spreads about the
        medians, clipped to [0.5, 2]); otherwise ``s = 1``.

    Returns
    -------
    B : ndarray, shape (3, 3)
        ``diag(s, s, 1)``.
    t : ndarray, shape (3,)
        Translation (m) such that the weighted median of ``x`` maps to that of ``y``: ``f(p) = p B + t``.
    """
    mx = _weighted_median(x, wx)
    my = _weighted_median(y, wy)
    s = 1.0
    if init_scale:
        # isotropic scale from the in-plane (x, y) spread: objects lie on a table
        sx = np.sqrt(np.sum(wx[:, None] * (x[:, :2] - mx[:2]) ** 2) / wx.sum())
        sy = np.sqrt(np.sum(wy[:, None] * (y[:, :2] - my[:2]) ** 2) / wy.sum())
        if sx > 0 and sy > 0:
            s = float(np.clip(sy / sx, 0.5, 2.0))
    B = np.diag([s, s, 1.0])
    return B, my - mx @ B


def tps_rpm(
    source,
    target,
    *,
    bidirectional: bool = True,
    n_iter: int = 30,
    polish_iter: int = 5,
    rad_init: float = 0.1,
    rad_final: float = 0.003,
    reg_init: float = 0.1,
    reg_final: float = 1e-3,
    rot_reg=(1e-4, 1e-4, 0.1),
    outlier_prior: float = 0.1,
    n_sinkhorn: int = 10,
    density_prior: bool = True,
    density_k: int = 4,
    density_ratio: float = 1.8,
    density_power: float = 8.0,
    init_scale: bool = True,
    min_matched_fraction: float = 0.25,
    callback=None,
    em_iter: int = 1,
    coarse_iter: int = 0,
    kernel: str = "laplace",
    balance_counts: bool = True,
    rad_floor: float = 1.0,
    preset: str | None = None,
    blas_threads: int | None = 1,
) -> TPSRPMResult:
    """Register ``source`` to ``target`` with (bidirectional) TPS-RPM (the model: module docstring).

    Parameters
    ----------
    source, target : ndarray, shapes (n, 3) and (m, 3)
        Demonstration-scene and test-scene clouds (m), ``n, m >= 5``.
    bidirectional : bool, default True
        Fit a forward warp f (source -> target) and a backward warp g (target -> source) sharing
        one correspondence matrix (rapprentice's ``tps_rpm_bij``); otherwise only f.
    n_iter, em_iter, polish_iter, coarse_iter : int, default 30, 1, 5, 0
        Annealing levels, iterations per level, extra iterations at the final ``r`` and ``lambda``
        after them and at the initial ones before them.
    rad_init, rad_final : float, default 0.1, 0.003
        Correspondence length scale (temperature) ``r`` (m) at the first / last level.
    reg_init, reg_final : float, default 0.1, 1e-3
        TPS bending coefficient ``lambda`` at the first / last level (objective: :meth:`TPS.fit`).
    rot_reg : float or sequence of 3, default (1e-4, 1e-4, 0.1)
        Per-axis penalty on ``B - I``; the default pins the vertical row (rapprentice: 1e-3).
    outlier_prior : float, default 0.1
        Slack entry of the softassign (a perfect match has affinity 1): with the Laplace kernel a
        pair farther apart than about ``r ln(1 / outlier_prior)`` goes to the outlier row/column.
    n_sinkhorn : int, default 10
        Sinkhorn sweeps per iteration.
    density_prior, density_k, density_ratio, density_power : default True, 4, 1.8, 8
        Down-weight isolated points by the prior ``1 / (1 + (d_k / (density_ratio median(d_k)))^
        density_power)``, ``d_k`` the distance to the ``density_k``-th neighbour.
    init_scale : bool, default True
        Initialise with an isotropic in-plane scale (clipped to [0.5, 2]).
    min_matched_fraction : float, default 0.25
        Raise :class:`RegistrationError` if less of the smaller cloud is matched at the end.
    callback : callable, optional
        Called as ``callback(iteration, f, g, correspondence)`` after every iteration.
    kernel : {"laplace", "gaussian"}, default "laplace"
        Affinity on Euclidean or squared distances.
    balance_counts : bool, default True
        Real softassign rows / columns of mass ``min(1, M/N)`` / ``min(1, N/M)`` (``N``, ``M``: the
        density-weighted point counts): clouds of different point counts are matched in proportion.
    rad_floor : float, default 1.0
        Keep ``r`` at least ``rad_floor`` times by how much the target's median nearest-neighbour
        spacing exceeds the source's (0 disables; no effect for clouds of equal spacing).
    preset : {"default", "accurate"} or None, default None
        Named parameter set (:data:`PRESETS`); its values replace the parameters left at their
        default (an argument set to anything else wins).
    blas_threads : int or None, default 1
        BLAS threads inside the call (``threadpoolctl``); ``None`` keeps the process setting.

    Returns
    -------
    TPSRPMResult

    Raises
    ------
    ValueError, RegistrationError
        An invalid argument; a non-finite warp or too little matched mass.
    """
    params = dict(locals())  # the arguments: no other name is bound yet
    if preset is not None:
        return tps_rpm(**_apply_preset(params))
    limits = _blas_thread_limits(blas_threads)
    if limits is not None:
        with limits:
            return tps_rpm(**{**params, "blas_threads": None})
    x, y, rot = _check_arguments(**params)
    rads, regs = _schedule(n_iter, em_iter, coarse_iter, polish_iter, rad_init, rad_final, reg_init, reg_final)
    problem, state = _initialise(
        x, y, bidirectional, density_prior, density_k, density_ratio, density_power, init_scale, balance_counts
    )
    floor = _temperature_floor(x, y, rad_floor)
    _anneal(problem, state, rads, regs, floor, kernel, bidirectional, outlier_prior, n_sinkhorn, rot, callback)
    return _result(problem, state, float(regs[-1]), len(rads), bidirectional, min_matched_fraction)


# ------------------------------------------------------------ driver steps
def _apply_preset(params: dict) -> dict:
    """Arguments of :func:`tps_rpm` with ``params["preset"]`` resolved.

    Parameters
    ----------
    params : dict
        Every argument of :func:`tps_rpm` by name; ``params["preset"]`` is a key of
        :data:`PRESETS`.

    Returns
    -------
    dict
        ``params`` with each preset value replacing a parameter left at its default (an argument
        set to anything else wins), and ``preset`` set to ``None``.

    Raises
    ------
    ValueError
        Unknown preset name.
    """
    preset = params["preset"]
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    over = {k: v for k, v in PRESETS[preset].items() if _is_default(k, params[k])}
    return {**params, **over, "preset": None}


def _blas_thread_limits(blas_threads):
    """A ``threadpoolctl`` limit of the BLAS threads, or ``None``.

    Parameters
    ----------
    blas_threads : int or None
        Number of BLAS threads; ``None`` asks for no limit.

    Returns
    -------
    threadpoolctl.threadpool_limits or None
        The limit (already in force; use it as a context manager to restore the previous setting
        on exit); ``None`` if ``blas_threads`` is ``None`` or ``threadpoolctl`` is not installed.
    """
    if blas_threads is None:
        return None
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional
        return None
    return threadpool_limits(limits=int(blas_threads), user_api="blas")


def _check_arguments(
    source,
    target,
    *,
    n_iter,
    polish_iter,
    n_sinkhorn,
    rad_init,
    rad_final,
    reg_init,
    reg_final,
    outlier_prior,
    kernel,
    em_iter,
    coarse_iter,
    rad_floor,
    density_power,
    rot_reg,
    **_other,
):
    """Validate the arguments of :func:`tps_rpm` (in this order, the first failure raises).

    Parameters
    ----------
    source, target : array_like, shapes (n, 3) and (m, 3)
        The clouds (m); at least 5 finite points each.
    n_iter, polish_iter, n_sinkhorn, em_iter, coarse_iter : int
        Iteration counts: ``n_iter``, ``n_sinkhorn``, ``em_iter`` >= 1; ``polish_iter``,
        ``coarse_iter`` >= 0.
    rad_init, rad_final, reg_init, reg_final, outlier_prior : float
        Positive and finite (``rad_*`` in m).
    kernel : str
        ``"laplace"`` or ``"gaussian"``.
    rad_floor, density_power : float
        Finite and >= 0.
    rot_reg : float or sequence of 3
        Finite and >= 0.
    **_other
        The remaining arguments of :func:`tps_rpm`, not checked here.

    Returns
    -------
    x : ndarray, shape (n, 3)
        The source as float64 (m).
    y : ndarray, shape (m, 3)
        The target as float64 (m).
    rot : ndarray, shape (3,)
        Per-axis ``rot_reg``.

    Raises
    ------
    ValueError
        The first argument that fails its check.
    """
    x = validate_cloud(source, "source", min_points=5)
    y = validate_cloud(target, "target", min_points=5)
    for name, v in (("n_iter", n_iter), ("n_sinkhorn", n_sinkhorn)):
        if int(v) < 1:
            raise ValueError(f"{name} must be >= 1, got {v}")
    if int(polish_iter) < 0:
        raise ValueError(f"polish_iter must be >= 0, got {polish_iter}")
    for name, v in (
        ("rad_init", rad_init),
        ("rad_final", rad_final),
        ("reg_init", reg_init),
        ("reg_final", reg_final),
        ("outlier_prior", outlier_prior),
    ):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number, got {v}")
    if kernel not in ("laplace", "gaussian"):
        raise ValueError(f"kernel must be 'laplace' or 'gaussian', got {kernel!r}")
    if int(em_iter) < 1 or int(coarse_iter) < 0:
        raise ValueError("em_iter must be >= 1 and coarse_iter >= 0")
    for name, v in (("rad_floor", rad_floor), ("density_power", density_power)):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {v}")
    return x, y, _rot_reg_vector(rot_reg)


def _schedule(n_iter, em_iter, coarse_iter, polish_iter, rad_init, rad_final, reg_init, reg_final):
    """Temperature and bending coefficient of every iteration.

    Parameters
    ----------
    n_iter : int
        Annealing levels, geometrically spaced from the initial to the final values
        (:func:`loglinspace`).
    em_iter : int
        Iterations per annealing level.
    coarse_iter, polish_iter : int
        Extra iterations at the initial values before / at the final values after the levels.
    rad_init, rad_final : float
        Correspondence length scale ``r`` (m) at the first / last level.
    reg_init, reg_final : float
        Bending coefficient ``lambda`` at the first / last level.

    Returns
    -------
    rads : ndarray, shape (coarse_iter + n_iter * em_iter + polish_iter,)
        ``r`` (m) per iteration, before the floor of :func:`_temperature_floor`.
    regs : ndarray, same shape
        ``lambda`` per iteration.
    """
    rads = np.r_[
        np.full(coarse_iter, rad_init),
        np.repeat(loglinspace(rad_init, rad_final, n_iter), em_iter),
        np.full(polish_iter, rad_final),
    ]
    regs = np.r_[
        np.full(coarse_iter, reg_init),
        np.repeat(loglinspace(reg_init, reg_final, n_iter), em_iter),
        np.full(polish_iter, reg_final),
    ]
    return rads, regs


def _temperature_floor(x: np.ndarray, y: np.ndarray, rad_floor: float) -> float:
    """Lower bound of the temperature ``r`` when the target is sparser than the source.

    Parameters
    ----------
    x : ndarray, shape (n, 3)
        Source cloud (m).
    y : ndarray, shape (m, 3)
        Target cloud (m).
    rad_floor : float
        Factor (>= 0; 0 disables).

    Returns
    -------
    float
        ``rad_floor * max(0, s_y - s_x)`` (m), ``s`` the median nearest-neighbour spacing
        (:func:`_spacing`); 0 if ``rad_floor`` is 0.
    """
    return rad_floor * max(0.0, _spacing(y) - _spacing(x)) if rad_floor > 0 else 0.0


@dataclass
class _Problem:
    """Quantities of one TPS-RPM run that stay fixed over the iterations.

    Attributes
    ----------
    x : ndarray, shape (n, 3)
        Source cloud (m); the centres of ``f``.
    y : ndarray, shape (m, 3)
        Target cloud (m); the centres of ``g``.
    log_prior : ndarray, shape (n, m)
        ``log(pi_i rho_j)`` of the inlier priors, the product floored at 1e-300.
    row_mass, col_mass : float
        Mass of every real row / column of the softassign (see :func:`_count_masses`).
    """

    x: np.ndarray
    y: np.ndarray
    log_prior: np.ndarray
    row_mass: float
    col_mass: float


@dataclass
class _State:
    """Warps and correspondences of one TPS-RPM run, updated by every iteration.

    Attributes
    ----------
    f : TPS
        Forward warp (source -> target).
    g : TPS or None
        Backward warp (target -> source); ``None`` if not bidirectional.
    fx : ndarray, shape (n, 3)
        ``f(x)`` (m).
    gy : ndarray, shape (m, 3)
        ``g(y)`` (m); the initial affine guess's if not bidirectional.
    corr : ndarray, shape (n, m), or None
        Last softassign (``None`` before the first iteration).
    xt, wf : ndarray, shapes (n, 3) and (n,)
        Virtual targets (m) and weights of the last fit of ``f``.
    yt, wg : ndarray, shapes (m, 3) and (m,)
        The same for ``g``.
    """

    f: TPS
    g: TPS | None
    fx: np.ndarray
    gy: np.ndarray
    corr: np.ndarray | None
    xt: np.ndarray
    yt: np.ndarray
    wf: np.ndarray
    wg: np.ndarray


def _count_masses(pi_x: np.ndarray, pi_y: np.ndarray, balance_counts: bool) -> tuple[float, float]:
    """Softassign masses of the real rows and columns.

    Parameters
    ----------
    pi_x : ndarray, shape (n,)
        Inlier priors of the source points, in (0, 1].
    pi_y : ndarray, shape (m,)
        Inlier priors of the target points, in (0, 1].
    balance_counts : bool
        Balance the density-weighted point counts ``N = sum(pi_x)`` and ``M = sum(pi_y)``.

    Returns
    -------
    row_mass, col_mass : float
        ``min(1, M/N)`` and ``min(1, N/M)`` (both sides then carry the total mass ``min(N, M)``);
        1 and 1 if not ``balance_counts``.
    """
    if balance_counts:
        ne, me = float(pi_x.sum()), float(pi_y.sum())
        return min(1.0, me / ne), min(1.0, ne / me)
    return 1.0, 1.0


def _initialise(
    x, y, bidirectional, density_prior, density_k, density_ratio, density_power, init_scale, balance_counts
):
    """Inlier priors, softassign masses and the initial affine warps.

    Parameters
    ----------
    x : ndarray, shape (n, 3)
        Source cloud (m).
    y : ndarray, shape (m, 3)
        Target cloud (m).
    bidirectional : bool
        Also set up the backward warp ``g``.
    density_prior : bool
        Use :func:`_density_prior` (with ``density_k``, ``density_ratio``, ``density_power``) as
        the inlier priors; otherwise every prior is 1.
    density_k : int
    density_ratio, density_power : float
    init_scale : bool
        Estimate an isotropic in-plane scale (:func:`_init_affine`).
    balance_counts : bool
        See :func:`_count_masses`.

    Returns
    -------
    problem : _Problem
        The fixed quantities.
    state : _State
        ``f(x) = x B_0 + t_0`` from density-weighted medians and spreads, ``g = f^{-1}`` (if
        bidirectional), ``corr`` ``None``, targets at the initial images, weights 0.
    """
    n, m = x.shape[0], y.shape[0]
    if density_prior:
        pi_x = _density_prior(x, density_k, density_ratio, density_power)
        pi_y = _density_prior(y, density_k, density_ratio, density_power)
    else:
        pi_x = np.ones(n)
        pi_y = np.ones(m)

    B0, t0 = _init_affine(x, y, pi_x, pi_y, init_scale)
    fx = x @ B0 + t0
    Binv = np.linalg.inv(B0)
    gy = (y - t0) @ Binv

    prior = pi_x[:, None] * pi_y[None, :]
    row_mass, col_mass = _count_masses(pi_x, pi_y, balance_counts)
    problem = _Problem(x=x, y=y, log_prior=np.log(np.maximum(prior, 1e-300)), row_mass=row_mass, col_mass=col_mass)
    state = _State(
        f=TPS.affine(B0, t0),
        g=TPS.affine(Binv, -t0 @ Binv) if bidirectional else None,
        fx=fx,
        gy=gy,
        corr=None,
        xt=fx,
        yt=gy,
        wf=np.zeros(n),
        wg=np.zeros(m),
    )
    return problem, state


# ------------------------------------------------------------ annealing loop
def _anneal(problem, state, rads, regs, floor, kernel, bidirectional, outlier_prior, n_sinkhorn, rot, callback):
    """Run the correspondence (E) and fit (M) steps of every iteration, updating ``state``.

    Parameters
    ----------
    problem : _Problem
        Clouds, inlier priors and softassign masses.
    state : _State
        Initial warps; updated in place.
    rads, regs : ndarray, shape (K,)
        Temperature ``r`` (m) and bending coefficient ``lambda`` per iteration
        (:func:`_schedule`).
    floor : float
        Lower bound of ``r`` (m; :func:`_temperature_floor`).
    kernel : {"laplace", "gaussian"}
        Affinity kernel (:func:`_log_affinity`).
    bidirectional : bool
        Also fit the backward warp ``g``.
    outlier_prior : float
        Slack entry of the softassign.
    n_sinkhorn : int
        Sinkhorn sweeps per iteration.
    rot : ndarray, shape (3,)
        Per-axis penalty on ``B - I``.
    callback : callable or None
        Called as ``callback(iteration, f, g, correspondence)`` after every iteration.

    Raises
    ------
    RegistrationError
        A warp became non-finite.
    """
    x, y = problem.x, problem.y
    fit_f = TPSFitter(x)
    fit_g = TPSFitter(y) if bidirectional else None
    for it, (rad, reg) in enumerate(zip(rads, regs)):
        rad = max(rad, floor)
        aff = _log_affinity(x, y, state.fx, state.gy, rad, kernel, bidirectional)
        aff += problem.log_prior
        aff = np.exp(aff, out=aff)
        corr = sinkhorn(aff, outlier_prior, n_sinkhorn, row_mass=problem.row_mass, col_mass=problem.col_mass)
        state.corr = corr
        state.f, state.fx, state.xt, state.wf = _fit_step(fit_f, corr, y, state.fx, problem.row_mass, reg, rot)
        if bidirectional:
            state.g, state.gy, state.yt, state.wg = _fit_step(
                fit_g, corr, x, state.gy, problem.col_mass, reg, rot, backward=True
            )
        if callback is not None:
            callback(it, state.f, state.g, corr)
        if not (np.all(np.isfinite(state.fx)) and (not bidirectional or np.all(np.isfinite(state.gy)))):
            raise RegistrationError(f"TPS-RPM diverged (non-finite warp) at iteration {it}")


def _log_affinity(x, y, fx, gy, rad, kernel, bidirectional):
    """Logarithm of the correspondence affinities, before the inlier priors (E-step).

    Parameters
    ----------
    x : ndarray, shape (n, 3)
        Source cloud (m).
    y : ndarray, shape (m, 3)
        Target cloud (m).
    fx : ndarray, shape (n, 3)
        Forward warp of the source (m).
    gy : ndarray, shape (m, 3)
        Backward warp of the target (m); unused if not ``bidirectional``.
    rad : float
        Temperature ``r`` (m).
    kernel : {"laplace", "gaussian"}
        ``"laplace"``: ``-(||f(x_i) - y_j|| + ||x_i - g(y_j)||) / (2 r)`` (forward only:
        ``-||f(x_i) - y_j|| / r``); ``"gaussian"``: squared distances over ``4 r^2`` (``2 r^2``).
    bidirectional : bool
        Use both warps.

    Returns
    -------
    ndarray, shape (n, m)
        Dimensionless log-affinities (<= 0), a new array.
    """
    if kernel == "laplace":
        d = np.sqrt(_sqdist(fx, y), out=None)
        if bidirectional:
            d += np.sqrt(_sqdist(x, gy))
            d *= -1.0 / (2.0 * rad)
        else:
            d *= -1.0 / rad
    else:
        d = _sqdist(fx, y)
        if bidirectional:
            d += _sqdist(x, gy)
            d *= -1.0 / (4.0 * rad * rad)
        else:
            d *= -1.0 / (2.0 * rad * rad)
    return d


def _fit_step(fitter, corr, other, current, point_mass, reg, rot, backward=False):
    """Virtual targets from the softassign and the weighted TPS fit to them (M-step).

    Parameters
    ----------
    fitter : TPSFitter
        Fitter on this warp's centres (``n'`` points: the source for ``f``, the target for ``g``).
    corr : ndarray, shape (n, m)
        Softassign; its rows are the source points.
    other : ndarray, shape (m, 3) or (n, 3)
        The other cloud (m): the target for ``f``, the source for ``g``.
    current : ndarray, shape (n', 3)
        Current images of the centres (m), the target of a centre without matched mass.
    point_mass : float
        Mass of every real row (``f``) or column (``g``) of ``corr``.
    reg : float
        Bending coefficient ``lambda``.
    rot : ndarray, shape (3,)
        Per-axis penalty on ``B - I``.
    backward : bool, default False
        Fit ``g`` (columns of ``corr``) instead of ``f`` (rows).

    Returns
    -------
    tps : TPS
        The fitted warp.
    values : ndarray, shape (n', 3)
        ``tps`` at its centres (m).
    targets : ndarray, shape (n', 3)
        Virtual targets (m): the mean of ``other`` weighted by the centre's row (column) of
        ``corr``, e.g. ``sum_j p_ij y_j / sum_j p_ij`` for ``f``; ``current`` where that mass is 0.
    weights : ndarray, shape (n',)
        Matched mass of each centre divided by ``point_mass``: below 1 for ``f``, about so for ``g``.
    """
    if backward:
        s = corr.sum(axis=0)
        moved = corr.T @ other
    else:
        s = corr.sum(axis=1)
        moved = corr @ other
    targets = np.where(s[:, None] > 1e-300, moved / np.maximum(s, 1e-300)[:, None], current)
    weights = s / point_mass
    tps = fitter.fit(targets, weights, regularization=reg, rot_reg=rot)
    return tps, fitter.last_values, targets, weights


# ------------------------------------------------------------ final result
def _fit_cost(tps, fitted, targets, w, lam):
    """Eq. (1) of one warp at its last targets, normalised by the matched weight.

    Parameters
    ----------
    tps : TPS
        The warp.
    fitted : ndarray, shape (n', 3)
        ``tps`` at its centres (m).
    targets : ndarray, shape (n', 3)
        Virtual targets (m).
    w : ndarray, shape (n',)
        Weights of the fit.
    lam : float
        Bending coefficient ``lambda`` of the last iteration.

    Returns
    -------
    cost : float
        ``(sum_i w_i ||targets_i - fitted_i||^2 + lam E) / sum_i w_i`` (m^2-like).
    residual : float
        The residual term alone divided by ``sum_i w_i`` (m^2).
    bending : float
        ``E`` (:meth:`TPS.bending_energy`).
    """
    sw = max(float(w.sum()), 1e-300)
    res = float(np.sum(w * np.sum((targets - fitted) ** 2, axis=1)))
    be = tps.bending_energy()
    return (res + lam * be) / sw, res / sw, be


def _result(problem, state, lam, n_iter, bidirectional, min_matched_fraction):
    """Check the matched mass and assemble the :class:`TPSRPMResult`.

    Parameters
    ----------
    problem : _Problem
        The clouds.
    state : _State
        State after the last iteration.
    lam : float
        Bending coefficient ``lambda`` of the last iteration.
    n_iter : int
        Number of iterations run.
    bidirectional : bool
        Whether ``g`` was fitted (its cost then enters the average).
    min_matched_fraction : float
        Smallest acceptable matched mass as a fraction of ``min(n, m)``.

    Returns
    -------
    TPSRPMResult

    Raises
    ------
    RegistrationError
        Matched mass below ``min_matched_fraction * min(n, m)``.
    """
    corr = state.corr
    n, m = problem.x.shape[0], problem.y.shape[0]
    mass = float(corr.sum())
    frac_x = mass / n
    frac_y = mass / m
    if mass / min(n, m) < min_matched_fraction:
        raise RegistrationError(
            f"TPS-RPM matched only {mass:.1f} of min(n, m) = {min(n, m)} points "
            f"(< min_matched_fraction={min_matched_fraction}); the clouds may show different "
            "objects, be far apart, or rad_final/outlier_prior may be too small"
        )
    c_f, r_f, b_f = _fit_cost(state.f, state.fx, state.xt, state.wf, lam)
    terms = {"residual_f": r_f, "bending_f": b_f, "matched_fraction_source": frac_x, "matched_fraction_target": frac_y}
    cost = c_f
    if bidirectional:
        c_g, r_g, b_g = _fit_cost(state.g, state.gy, state.yt, state.wg, lam)
        terms.update(residual_g=r_g, bending_g=b_g)
        cost = 0.5 * (c_f + c_g)
    log.debug("tps_rpm: n=%d m=%d iterations=%d cost=%.3g matched=%.2f/%.2f", n, m, n_iter, cost, frac_x, frac_y)
    return TPSRPMResult(
        forward=state.f, backward=state.g, correspondence=corr, cost=float(cost), cost_terms=terms, n_iter=n_iter
    )


def _is_default(name: str, value) -> bool:
    import inspect

    default = inspect.signature(tps_rpm).parameters[name].default
    if value is default:
        return True
    try:
        return bool(np.array_equal(np.asarray(value, dtype=float), np.asarray(default, dtype=float)))
    except (TypeError, ValueError):
        return value == default
