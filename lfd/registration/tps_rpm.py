"""TPS-RPM: thin plate spline robust point matching (paper 001, Sec. IV-A; Chui & Rangarajan).

Alternates between a soft correspondence matrix and weighted TPS fits while
a temperature (the correspondence length scale ``sigma``) and the bending
coefficient ``lambda`` are annealed geometrically (deterministic annealing).

Per annealing level ``k`` (``r_k``, ``lambda_k``):

1. affinities (default ``kernel="laplace"``, Euclidean distances as in
   rapprentice's ``tps_rpm_bij``)
   ``A_ij = pi_i rho_j exp(-(||f(x_i) - y_j|| + ||x_i - g(y_j)||) / (2 r_k))``
   (unidirectional: ``exp(-||f(x_i) - y_j|| / r_k)``; ``kernel="gaussian"``:
   squared distances over ``4 r_k^2`` / ``2 r_k^2``), where ``pi``, ``rho`` are
   per-point inlier priors from local density (see ``density_prior``);
2. softassign with an outlier (slack) column and row of value ``outlier_prior``,
   balanced by Sinkhorn iterations (:func:`sinkhorn`): every real row and
   column is normalised to its mass *including* its slack entry; the slack
   row/column themselves are not normalised (each real point may be
   unmatched: RPM's partial matching).  The masses are 1 when both clouds
   have the same (density-weighted) point count ``N = M``; otherwise rows get
   ``min(1, M/N)`` and columns ``min(1, N/M)`` (``balance_counts``);
3. virtual targets ``x'_i = sum_j m_ij y_j / sum_j m_ij`` with weight
   ``w_i = sum_j m_ij / row_mass`` (and the mirror image for the backward warp
   ``g``);
4. exact weighted TPS refits, eq. (1) with weights (:class:`TPSFitter`).

Differences from the Berkeley reference (rapprentice / rll-lfd), on purpose:

* everything in float64, no epsilon added to the matrix; zero-mass rows and
  columns simply get weight 0 (no index bug, no tuple returns);
* a density prior (``density_prior=True``): a point whose ``density_k``-th
  nearest neighbour is farther than ``density_ratio`` (1.8) times the cloud's
  median such distance gets the prior ``1 / (1 + (d_k / (ratio * median))^8)``,
  so isolated clutter cannot pull the warp during the early, wide levels;
* the point-count balance above (the reference gives every real row and
  column mass 1, so a cloud with twice the points is matched *partially*);
* when the target is sparser than the source, the temperature stays above
  the difference of their point spacings (``rad_floor``);
* initialisation by a robust translation and isotropic in-plane scale
  (density-weighted medians and spreads) instead of bounding boxes;
* 30 levels plus ``polish_iter`` (5) extra iterations at the final level,
  final ``r`` 3 mm (rapprentice: 20 levels, 5 mm), final ``lambda`` 1e-3 as
  rapprentice, ``rot_reg`` (1e-4, 1e-4, 0.1) (rapprentice: 1e-3; that and
  final ``lambda`` 3e-3 are ``preset="accurate"``);
* the registration cost is eq. (1) at the final correspondences, normalised
  by the matched mass (see :class:`TPSRPMResult`).

Where the error came from (issue 19; ``benchmarks/registration.py
--ablation`` changes one thing against the defaults at a time; group means
of ``|f(x_i) - phi(x_i)|`` in mm over four warps; reference = rapprentice
``tps_rpm_bij``; "grids" = rope / towel resampled regularly at 0.5x and 2x
the points):

* other point counts: with every real row and column of mass 1 (the
  reference, and issue 4), the surplus side goes to the slack and the warp
  matches only part of the other cloud and slides: grids 15.0 / 10.5 mm
  (worst 33 / 12; with all issue-4 settings 22.3 / 16.6, worst 52 / 22);
  the count balance gives 2.0 / 6.4 (worst 3.5 / 8.2) and the benchmark's
  rope resampled group 3.0 -> 1.8 mm (towel 29.9 -> 28.3).  ``rad_floor``
  matters where the target is sparser: towel grids 10.0 -> 6.4 mm.
* the issue-4 density prior (ratio 1.5, power 4) down-weighted a grid's edge
  points (4th neighbour sqrt(2) spacings away) and the sparse parts of a
  random resampling: rope clean 1.08 -> 0.83, rope outliers 5.1 -> 4.1 mm,
  rope grids worst 6.4 -> 3.5 mm; towel outliers 1.58 -> 1.88 (reference
  5.67); no prior at all: outliers 30 / 8.9 mm.
* towel clean (0.19 mm, reference 0.10) and 2 mm noise (rope 2.93, ref.
  2.68): ``rot_reg`` (1e-4, 1e-4, 0.1) pins the input-z row of ``B``, so a
  few tilted, bumpy edge points of the drape miss by up to 26-33 mm (1.5 mm
  with a free row), and final ``lambda`` 1e-3 fits the noise.
  ``preset="accurate"`` (``rot_reg`` 1e-3, ``lambda`` 3e-3) gives 0.09 and
  2.44 mm and meets every goal of the benchmark, but
  the studies keep the defaults: on the simulator's rendered clouds the free
  vertical row shrinks heights (``B_zz`` 0.54 on the rope, -0.03 to 0.26 on
  the towel: their small, noisy height range cannot determine it, a
  regression dilution; ``--sim-check``), with the row pinned ``lambda`` 3e-3
  fits the crumpled towel looser (f(src) to target 4.3-4.7 instead of
  2.9-3.5 mm), and normal forces are transferred worse (10.1 instead of 7.7
  degrees on average over the 40 cases).
* the randomly resampled towel (28 mm, reference 27.5) stays high because
  the error is measured at the source grid while the target is another,
  random sample: its centroid is 6-8 mm off and its spread ~7 % narrower than
  the grid's, and the mass-transporting softassign makes ``f`` follow the
  sample (f's spread 0.93 of the truth); ``f(x_i)`` lies on the surface
  (0.15-0.65 mm).  No schedule, outlier prior or balance changes that.
* measured and left as they were: a longer schedule (45 levels, 10 polish)
  or rapprentice's (20 levels, 5 mm, no polish) slides more along the rope
  (rope clean 1.74 / 1.53 mm); 3 Sinkhorn sweeps instead of 10: rope clean
  4.9 mm; outlier prior 0.05: rope noise 3.3, towel outliers 2.5 mm; forward
  only (not bidirectional): rope clean 3.3, towel resampled 32.7 mm.

The defaults are in metres and were tuned on synthetic rope (1.3-2 m, ~200
points, ~7 mm spacing) and towel (0.68 x 0.42 to 0.9 x 0.45 m, ~400 points)
clouds; see ``benchmarks/registration.py``.  Known limitations: along a thin
object (rope) tangential sliding is nearly free; with sparse clouds (spacing
above ~1.5 cm) or clutter, f(x) may land on the right curve but shifted by
about one point spacing along it.  A regular grid rotated by ~0.2 rad or more
in its plane aliases by one lattice step (16 mm mean on the towel grid; the
initialisation estimates no rotation).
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
    d = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * (a @ b.T)
    np.maximum(d, 0.0, out=d)
    return d


def _density_prior(x: np.ndarray, k: int, ratio: float, power: float) -> np.ndarray:
    """Inlier prior in (0, 1] from the distance to the k-th nearest neighbour."""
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


def _params_only(d):
    return {k: v for k, v in d.items() if k != "threadpool_limits"}


#: Named parameter sets for :func:`tps_rpm` (``preset=``; in a study's config
#: ``params.registration.preset``).  ``"default"``: the defaults, which the
#: deformable studies use.  ``"accurate"``: ``rot_reg`` 1e-3 on every axis and
#: final ``lambda`` 3e-3, which put every group of ``benchmarks/registration.py``
#: within 5 % of the Berkeley reference or better (the defaults miss the rope's
#: 2 mm noise and the clean towel drape); but on the simulator's rendered rope
#: and towel clouds its free vertical row shrinks heights (``B_zz`` 0.5 and
#: about 0), so warped gripper heights would be squashed (see the module
#: docstring and ``benchmarks/registration.py --sim-check``).
PRESETS = {
    "default": {},
    "accurate": {"rot_reg": 1e-3, "reg_final": 3e-3},
}


def _weighted_median(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    out = np.empty(x.shape[1])
    for d in range(x.shape[1]):
        order = np.argsort(x[:, d])
        cw = np.cumsum(w[order])
        out[d] = x[order[np.searchsorted(cw, 0.5 * cw[-1])], d]
    return out


def _init_affine(x, y, wx, wy, init_scale: bool):
    """Robust initial linear part and translation mapping x -> y."""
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
    """Register ``source`` to ``target`` with (bidirectional) TPS-RPM.

    Parameters
    ----------
    source : ndarray, shape (n, 3)
        Demonstration-scene cloud (m).
    target : ndarray, shape (m, 3)
        Test-scene cloud (m).
    bidirectional : bool, default True
        Fit a forward warp f (source -> target) and a backward warp g
        (target -> source) sharing one correspondence matrix (rapprentice's
        ``tps_rpm_bij``); otherwise only f.
    n_iter : int, default 30
        Annealing levels.
    polish_iter : int, default 5
        Extra iterations at the final ``sigma`` and ``lambda``.
    rad_init, rad_final : float, default 0.1, 0.003
        Correspondence length scale (temperature) ``r`` (m) at the first /
        last level, geometric in between.
    reg_init, reg_final : float, default 0.1, 1e-3
        TPS bending coefficient lambda at the first / last level (sum-of-
        squares objective, see :meth:`TPS.fit`).
    rot_reg : float or sequence of 3, default (1e-4, 1e-4, 0.1)
        Per-axis penalty on ``B - I``; the default pins the vertical row, which
        a thin object on a table cannot determine (with rapprentice's 1e-3 on
        every axis, ``preset="accurate"``, the towel drape's edges fit better
        but the heights of rendered clouds shrink; see the module docstring).
    outlier_prior : float, default 0.1
        Slack entry of the softassign (relative to the affinity 1 of a perfect
        match): with the Laplace kernel a pair farther apart than about
        ``r ln(1 / outlier_prior)`` goes to the outlier row/column.
    n_sinkhorn : int, default 10
        Sinkhorn sweeps per iteration.
    density_prior : bool, default True
        Down-weight points whose ``density_k``-th neighbour (default 4) is more
        than ``density_ratio`` (default 1.8) times the cloud's median such
        distance (isolated clutter): prior ``1 / (1 + (d_k / (ratio median))^power)``.
    density_power : float, default 8
        Steepness of that prior (8: points of an irregular, randomly resampled
        surface keep a prior > 0.9, isolated clutter drops below 0.1).
    init_scale : bool, default True
        Initialise with an isotropic in-plane scale (clipped to [0.5, 2]).
    min_matched_fraction : float, default 0.25
        Raise :class:`RegistrationError` if less than this fraction of the
        smaller cloud is matched at the end (no silent bad warp).
    blas_threads : int or None, default 1
        BLAS threads used inside the call (``threadpoolctl``); one thread is
        fastest for clouds of a few hundred points, especially on a shared
        machine.  ``None`` keeps the process setting.
    callback : callable, optional
        Called as ``callback(iteration, f, g, correspondence)`` after every
        iteration (progress display, diagnostics).
    em_iter : int, default 1
        Correspondence/fit iterations per annealing level.
    coarse_iter : int, default 0
        Extra iterations at ``rad_init`` / ``reg_init`` before annealing.
    kernel : {"laplace", "gaussian"}, default "laplace"
        Affinity on Euclidean or squared distances (see module docstring).
    balance_counts : bool, default True
        Give the real rows and columns of the softassign the masses
        ``min(1, M/N)`` and ``min(1, N/M)`` with ``N = sum(pi_x)``, ``M =
        sum(pi_y)`` (the density-weighted point counts), and divide the TPS
        weights by them, so that clouds with different point counts are
        matched in proportion rather than partially (see the module docstring).
    rad_floor : float, default 1.0
        Keep the temperature at least ``rad_floor`` times by how much the
        target's median nearest-neighbour spacing exceeds the source's (0
        disables): when the target is sparser, the last levels then do not
        snap the source points onto the few target points (no effect for
        clouds of equal spacing).

    preset : {"default", "accurate"} or None, default None
        Named parameter set (:data:`PRESETS`); its values replace the
        parameters whose value is the default (an argument set to anything
        else wins).  ``None`` and ``"default"`` are the defaults.

    Returns
    -------
    TPSRPMResult
    """
    if preset is not None:
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
        here = _params_only(locals())
        over = {k: v for k, v in PRESETS[preset].items() if _is_default(k, here[k])}
        return tps_rpm(**{**here, **over, "preset": None})
    if blas_threads is not None:
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:  # pragma: no cover - optional
            threadpool_limits = None
        if threadpool_limits is not None:
            with threadpool_limits(limits=int(blas_threads), user_api="blas"):
                return tps_rpm(**{**_params_only(locals()), "blas_threads": None})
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
    rot = _rot_reg_vector(rot_reg)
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

    fit_f = TPSFitter(x)
    fit_g = TPSFitter(y) if bidirectional else None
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

    prior = pi_x[:, None] * pi_y[None, :]
    if balance_counts:
        ne, me = float(pi_x.sum()), float(pi_y.sum())
        row_mass, col_mass = min(1.0, me / ne), min(1.0, ne / me)
    else:
        row_mass = col_mass = 1.0

    f = TPS.affine(B0, t0)
    g = TPS.affine(Binv, -t0 @ Binv) if bidirectional else None
    corr = None
    wf = np.zeros(n)
    wg = np.zeros(m)
    xt = fx
    yt = gy
    log_prior = np.log(np.maximum(prior, 1e-300))
    floor = rad_floor * max(0.0, _spacing(y) - _spacing(x)) if rad_floor > 0 else 0.0
    for it, (rad, reg) in enumerate(zip(rads, regs)):
        rad = max(rad, floor)
        # eq. (1) correspondence step: affinity exp(-dist / temperature), then softassign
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
        d += log_prior
        aff = np.exp(d, out=d)
        corr = sinkhorn(aff, outlier_prior, n_sinkhorn, row_mass=row_mass, col_mass=col_mass)
        sf = corr.sum(axis=1)
        xt = np.where(sf[:, None] > 1e-300, corr @ y / np.maximum(sf, 1e-300)[:, None], fx)
        wf = sf / row_mass
        f = fit_f.fit(xt, wf, regularization=reg, rot_reg=rot)
        fx = fit_f.last_values
        if bidirectional:
            sg = corr.sum(axis=0)
            yt = np.where(sg[:, None] > 1e-300, corr.T @ x / np.maximum(sg, 1e-300)[:, None], gy)
            wg = sg / col_mass
            g = fit_g.fit(yt, wg, regularization=reg, rot_reg=rot)
            gy = fit_g.last_values
        if callback is not None:
            callback(it, f, g, corr)
        if not (np.all(np.isfinite(fx)) and (not bidirectional or np.all(np.isfinite(gy)))):
            raise RegistrationError(f"TPS-RPM diverged (non-finite warp) at iteration {it}")

    lam = float(regs[-1])
    mass = float(corr.sum())
    frac_x = mass / n
    frac_y = mass / m
    if mass / min(n, m) < min_matched_fraction:
        raise RegistrationError(
            f"TPS-RPM matched only {mass:.1f} of min(n, m) = {min(n, m)} points "
            f"(< min_matched_fraction={min_matched_fraction}); the clouds may show different "
            "objects, be far apart, or rad_final/outlier_prior may be too small"
        )

    def _cost(tps, fitted, targets, w):
        sw = max(float(w.sum()), 1e-300)
        res = float(np.sum(w * np.sum((targets - fitted) ** 2, axis=1)))
        be = tps.bending_energy()
        return (res + lam * be) / sw, res / sw, be

    c_f, r_f, b_f = _cost(f, fx, xt, wf)
    terms = {"residual_f": r_f, "bending_f": b_f, "matched_fraction_source": frac_x, "matched_fraction_target": frac_y}
    cost = c_f
    if bidirectional:
        c_g, r_g, b_g = _cost(g, gy, yt, wg)
        terms.update(residual_g=r_g, bending_g=b_g)
        cost = 0.5 * (c_f + c_g)
    log.debug("tps_rpm: n=%d m=%d iterations=%d cost=%.3g matched=%.2f/%.2f", n, m, len(rads), cost, frac_x, frac_y)
    return TPSRPMResult(
        forward=f, backward=g, correspondence=corr, cost=float(cost), cost_terms=terms, n_iter=len(rads)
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
