"""The data's own gain along the pull, step by step through the transfer chain (paper 001, Sec. V-VI).

Sec. VI-A fits, per time step, a Gaussian to the aligned demos' poses ``q`` and forces ``u``
and takes ``Kp = -Σ_uq Σ_qq^-1``. Along one axis ``n`` (unit vector, per arm) the data's own
regression gain is

    K̂ = -Σ̂_uq / Σ̂_qq,      q = q · n,  u = u · n,

and the plan's raw gain is the convex combination ``w K̂ + (1 - w) K0p`` with the data weight
``w = D Σ̂_qq / (D Σ̂_qq + Ψ_qq)`` (:func:`lfd.impedance.fit_gains`). K̂ > 0 means "a demo that
is further out along ``n`` exerts less outward force" (a spring pulling it back); K̂ < 0 means
"further out, more outward force", which the paper's clipping turns into a zero gain (Fig. 5:
"the lateral gains drop to zero during tightening, when the behavior is dominated by the pulling
force").

This module measures K̂, the demos' pose spread along ``n`` and the spread of their outward
force, in the force-driven window, at each step of the chain from the recorded demos to the
plan's input:

``own``      the demos in their own scenes, each resampled onto the reference demo's time base
             stage by stage (:func:`stage_time_base`), positions in the world frame (the scenes
             share the table and the robot); ``own rel``: positions from each demo's own grasp
             point (its position at the first sample of the pull stage) along its own pull axis;
``warped``   the same demos warped into the test scene by TPS-RPM (positions ``f(q)``, forces
             ``J_f(q) u``, Sec. V-A), on the same time base, before DTW; ``warped rel``: from each
             demo's warped grasp point;
``aligned``  warped and DTW-aligned to the reference demo (:func:`lfd.warped_demos.warp_and_align`,
             the plan's input), and the same warps aligned on other features (:data:`DTW_VARIANTS`).

:func:`warp_end_diagnostics` says what each warp does at the object's ends and beyond them,
:func:`plot_warped_ends` draws it, and :func:`gains_table` is the "Learned gains in the
force-driven window" table of a study's cells.

Definitions (every function below documents its own):

* **pull axis** per arm: the horizontal direction of the arm's mean outward force over the pull
  stage (:func:`pull_axes`; "outward" is the sign of that mean force, i.e. the direction the arm
  pulls the object);
* **force-driven window** per arm (:func:`force_window`): from the first sample of the pull stage
  at which the mean force along the pull axis exceeds ``threshold_N`` (1 N) to the last sample of
  that stage.  Rope (stage ``tighten``) and pipe (``wrap``): the pull stage is label 1 (``tighten``
  / ``pull``, the force-driven tightening that ends with the hold).  Towel (stage ``straighten``):
  label 1, ``lift``, the phase in which the teacher spreads the lifted edge with its outward
  stretching force; the lay (label 2) draws the edge away from the robot and is not a stretch;
* K̂ from **raw** per-step covariances (the deviations of each demo from the step mean, no
  temporal window) and from **windowed** ones (Sec. VI-C, Gaussian window ``sigma_s`` = 1 s, as
  the plan's fit), each as the ratio of the window's mean covariances
  ``-<Σ̂_uq>_W / <Σ̂_qq>_W`` (a mean of per-step ratios is dominated by the steps where the poses
  happen to agree), with a jackknife standard error over the demos; the spreads are
  ``sqrt(<Σ̂_qq>_W)`` and ``sqrt(<Σ̂_uu>_W)`` of the raw covariances.

The numbers are numpy only; :func:`chain_for_seed` calls the project's registration, warping and
alignment (:mod:`lfd.registration`, :mod:`lfd.warped_demos`, :mod:`lfd.align`), the figure
matplotlib and the table pandas.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "THRESHOLD_N",
    "PULL_STAGE",
    "data_gain",
    "GainStats",
    "pull_axes",
    "force_window",
    "stage_time_base",
    "chain_stats",
    "chain_for_seed",
    "ChainResult",
    "chain_table",
    "DTW_VARIANTS",
    "FIG5_SENTENCE",
    "warp_end_diagnostics",
    "plot_warped_ends",
    "gains_table",
    "gains_table_lines",
]

#: Force threshold of the force-driven window (N): the mean outward force of the demos above it.
THRESHOLD_N = 1.0
#: Stage label of the force-driven phase, per task (see the module docstring).
PULL_STAGE = {"rope": 1, "pipe": 1, "towel": 1}


def _sign_text(khat, prior: bool = True) -> str:
    """The sign of the data gains K̂ (N/m) of one row's seeds and arms, in words (``prior``: the
    method's gain is w K̂ + (1 - w) K0p, as ours'; GMR's is not)."""
    k = np.asarray(khat, float)
    if (k > 0).all():
        return "> 0 on every seed and arm: the demos further out pull less; the data add stiffness"
    if (k < 0).all():
        return (
            "< 0 on every seed and arm: further out, more force; the data lower the gain "
            "(to 0 as in Fig. 5 where w K̂ outweighs the prior)"
        )
    mixed = (
        f"mixed ({int((k > 0).sum())} of {k.size} seed-arms > 0): "
        "the data neither add nor remove stiffness on the whole"
    )
    return mixed + ("; the prior's share (1 - w) K0p remains" if prior else "")


#: Paper 001, Fig. 5 caption.
FIG5_SENTENCE = "the lateral gains drop to zero during tightening, when the behavior is dominated by the pulling force"


# --------------------------------------------------------------------------------- the numbers
@dataclass(frozen=True)
class GainStats:
    """K̂ and spreads of one arm in one window (see :func:`data_gain`).

    Attributes
    ----------
    K_raw_N_m : float
        ``-<Σ̂_uq>_W / <Σ̂_qq>_W`` of the raw per-step covariances, N/m.
    K_win_N_m : float
        The same of the temporally windowed covariances (Sec. VI-C), N/m (NaN without times).
    pos_sd_m : float
        ``sqrt(<Σ̂_qq>_W)``: the demos' spread along the axis, m.
    force_sd_N : float
        ``sqrt(<Σ̂_uu>_W)``: the spread of their force along the axis, N.
    u_mean_N : float
        Mean force along the axis over the window, N.
    n_steps : int
        Steps in the window.
    K_raw_se_N_m : float
        Jackknife standard error of ``K_raw_N_m`` over the demos (leave one demo out), N/m; NaN
        with fewer than 3 demos. Five demos make K̂ a regression on five points: its sign is only
        as sure as this says.
    """

    K_raw_N_m: float
    K_win_N_m: float
    pos_sd_m: float
    force_sd_N: float
    u_mean_N: float
    n_steps: int
    K_raw_se_N_m: float = float("nan")


def _moments(q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Per-step population moments (T, 3) = (Σ̂_qq, Σ̂_uq, Σ̂_uu) of q, u of shape (D, T)."""
    dq = q - q.mean(axis=0)
    du = u - u.mean(axis=0)
    return np.stack([(dq * dq).mean(0), (du * dq).mean(0), (du * du).mean(0)], axis=1)


def data_gain(q, u, window, t=None, sigma_s: float | None = 1.0) -> GainStats:
    """The data's own gain ``K̂ = -Σ̂_uq / Σ̂_qq`` of aligned scalar samples in a window.

    Parameters
    ----------
    q : array_like, shape (D, T)
        Poses along the axis, m, of ``D >= 2`` demos on a common time base.
    u : array_like, shape (D, T)
        Forces along the axis, N.
    window : array_like of bool, shape (T,)
        The steps to average over (at least one).
    t : array_like, shape (T,), optional
        Strictly increasing times, s; needed for the windowed estimate.
    sigma_s : float or None, default 1.0
        Width of the Gaussian temporal window of Sec. VI-C, s (the plan's ``sigma``); ``None``
        skips the windowed estimate.

    Returns
    -------
    GainStats

    Raises
    ------
    ValueError
        Mismatched shapes, fewer than 2 demos, an empty window, non-finite values.
    """
    q = np.asarray(q, float)
    u = np.asarray(u, float)
    W = np.asarray(window, bool)
    if q.ndim != 2 or q.shape != u.shape:
        raise ValueError(f"q and u must both have shape (D, T); got {q.shape} and {u.shape}")
    if q.shape[0] < 2:
        raise ValueError(f"need at least 2 demos for a covariance, got {q.shape[0]}")
    if W.shape != (q.shape[1],):
        raise ValueError(f"window must have shape ({q.shape[1]},) like the time axis of q, got {W.shape}")
    if not W.any():
        raise ValueError(
            "the window is empty: no step has the mean force above the threshold; lower threshold_N "
            "or check the pull stage label"
        )
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(u))):
        raise ValueError("q or u contains NaN or infinite values")
    m = _moments(q, u)
    raw = m[W].mean(axis=0)
    K_raw = -raw[1] / raw[0] if raw[0] > 0 else np.nan
    D = q.shape[0]
    se = np.nan
    if D >= 3:
        keep = ~np.eye(D, dtype=bool)
        jk = np.array(
            [(lambda r: -r[1] / r[0] if r[0] > 0 else np.nan)(_moments(q[k], u[k])[W].mean(axis=0)) for k in keep]
        )
        se = float(np.sqrt((D - 1) / D * np.sum((jk - jk.mean()) ** 2)))
    K_win = np.nan
    if t is not None and sigma_s is not None:
        from ..impedance import windowed_covariance

        mw = windowed_covariance(np.asarray(t, float), m, sigma_s)[W].mean(axis=0)  # Sec. VI-C
        K_win = -mw[1] / mw[0] if mw[0] > 0 else np.nan
    return GainStats(
        float(K_raw),
        float(K_win),
        float(np.sqrt(raw[0])),
        float(np.sqrt(raw[2])),
        float(u.mean(axis=0)[W].mean()),
        int(W.sum()),
        se,
    )


def pull_axes(u, stage, pull_stage: int) -> np.ndarray:
    """Per-arm pull axis: the horizontal direction of the mean force over the pull stage.

    Parameters
    ----------
    u : array_like, shape (D, T, n_arms, 3) or (T, n_arms, 3)
        Forces the arms exert (N), on a common time base if several demos.
    stage : array_like of int, shape (T,)
        Stage labels.
    pull_stage : int
        Label of the force-driven stage.

    Returns
    -------
    ndarray, shape (n_arms, 3)
        Unit vectors with zero z component, pointing the way the arm pulls.
    """
    u = np.asarray(u, float)
    if u.ndim == 4:
        u = u.mean(axis=0)
    st = np.asarray(stage)
    if u.ndim != 3 or u.shape[-1] != 3 or st.shape != (u.shape[0],):
        raise ValueError(f"u must be (T, n_arms, 3) (or (D, T, n_arms, 3)) and stage (T,); got {u.shape}, {st.shape}")
    sel = st == pull_stage
    if not sel.any():
        raise ValueError(f"no sample has stage label {pull_stage}; labels present: {sorted(set(st.tolist()))}")
    m = u[sel].mean(axis=0)
    m[:, 2] = 0.0
    nrm = np.linalg.norm(m, axis=1, keepdims=True)
    if np.any(nrm[:, 0] <= 0):
        raise ValueError("an arm's mean horizontal force over the pull stage is zero: no pull axis")
    return m / nrm


def force_window(u_axis_mean, stage, pull_stage: int, threshold_N: float = THRESHOLD_N) -> np.ndarray:
    """The force-driven window of one arm: first step of the pull stage with ``ū > threshold`` to its end.

    Parameters
    ----------
    u_axis_mean : array_like, shape (T,)
        Mean force of the demos along the arm's pull axis, N.
    stage : array_like of int, shape (T,)
    pull_stage : int
    threshold_N : float, default :data:`THRESHOLD_N`

    Returns
    -------
    ndarray of bool, shape (T,)
        ``True`` from the first step of stage ``pull_stage`` with ``ū > threshold_N`` to the last
        step of that stage (all ``False`` if ``ū`` never exceeds it there).
    """
    ua = np.asarray(u_axis_mean, float)
    st = np.asarray(stage)
    idx = np.flatnonzero(st == pull_stage)
    out = np.zeros(ua.shape, bool)
    if idx.size == 0:
        return out
    above = idx[ua[idx] > threshold_N]
    if above.size:
        out[above[0] : idx[-1] + 1] = True
        out &= st == pull_stage
    return out


def stage_time_base(channels: Sequence[Mapping[str, np.ndarray]], reference: int, names: Sequence[str]):
    """Resample demos onto the reference demo's time base, stage by stage (linear in time).

    Demo ``k``'s samples of stage ``s`` are mapped linearly onto the reference's samples of stage
    ``s``, so every stage boundary (the grasp, the start of the pull) falls on the same common
    sample. No DTW: within a stage, time is stretched uniformly.

    Parameters
    ----------
    channels : sequence of mappings
        Each with ``t_s`` (T_k,), ``stage`` (T_k,) int and the channels ``names`` (T_k, ...).
    reference : int
        Index of the demo whose time axis is kept.
    names : sequence of str
        Channels to resample.

    Returns
    -------
    t : ndarray, shape (T,)
        The reference's times, s.
    stage : ndarray, shape (T,)
        The reference's stage labels.
    out : dict of str to ndarray, shape (D, T, ...)

    Raises
    ------
    ValueError
        A demo lacks a stage the reference has.
    """
    ref = channels[reference]
    st_ref = np.asarray(ref["stage"])
    labels = list(dict.fromkeys(st_ref.tolist()))

    def phase(st):
        ph = np.empty(st.shape[0])
        for s in labels:
            i = np.flatnonzero(st == s)
            if i.size == 0:
                raise ValueError(
                    f"a demo has no sample of stage {s} (the reference has {i.size}); the demos must share their stages"
                )
            ph[i] = s + (np.arange(i.size) / max(i.size, 1))
        return ph

    ph_ref = phase(st_ref)
    out = {n: [] for n in names}
    for ch in channels:
        ph = phase(np.asarray(ch["stage"]))
        order = np.argsort(ph, kind="stable")
        for n in names:
            a = np.asarray(ch[n], float)
            flat = a.reshape(a.shape[0], -1)[order]
            res = np.stack([np.interp(ph_ref, ph[order], flat[:, j]) for j in range(flat.shape[1])], axis=1)
            out[n].append(res.reshape((ph_ref.size,) + a.shape[1:]))
    return np.asarray(ref["t_s"], float), st_ref, {n: np.stack(v) for n, v in out.items()}


def _arm_stats(q, u, axes, stage, pull_stage, t, sigma_s, threshold_N, relative_to=None) -> list[GainStats]:
    """GainStats per arm of q, u (D, T, n_arms, 3) along ``axes`` (n_arms, 3) or (D, n_arms, 3)."""
    q = np.asarray(q, float)
    u = np.asarray(u, float)
    ax = np.asarray(axes, float)
    if ax.ndim == 2:
        ax = np.broadcast_to(ax, (q.shape[0],) + ax.shape)
    if relative_to is not None:
        q = q - np.asarray(relative_to, float)[:, None]
    qa = np.einsum("dtac,dac->dta", q, ax)
    ua = np.einsum("dtac,dac->dta", u, ax)
    out = []
    for a in range(q.shape[2]):
        W = force_window(ua[:, :, a].mean(0), stage, pull_stage, threshold_N)
        out.append(data_gain(qa[:, :, a], ua[:, :, a], W, t=t, sigma_s=sigma_s))
    return out


def chain_stats(
    q,
    u,
    stage,
    t,
    pull_stage: int,
    *,
    axes=None,
    relative: bool = False,
    per_demo_axes=False,
    sigma_s: float | None = 1.0,
    threshold_N: float = THRESHOLD_N,
) -> list[GainStats]:
    """GainStats per arm of demos on a common time base (one step of the chain).

    Parameters
    ----------
    q, u : array_like, shape (D, T, n_arms, 3)
        Positions (m) and forces (N) of the demos on a common time base.
    stage : array_like of int, shape (T,)
    t : array_like, shape (T,)
    pull_stage : int
    axes : array_like, shape (n_arms, 3), optional
        Pull axes; default :func:`pull_axes` of the demos' mean force.
    relative : bool, default False
        Measure positions from each demo's position at the first sample of the pull stage (its
        grasp point) instead of absolutely.
    per_demo_axes : bool, default False
        Use each demo's own pull axis (its own mean force over the pull stage): for demos in
        their own, different scenes.
    sigma_s, threshold_N
        See :func:`data_gain` and :func:`force_window`.
    """
    q = np.asarray(q, float)
    u = np.asarray(u, float)
    st = np.asarray(stage)
    if per_demo_axes:
        ax = np.stack([pull_axes(u[d], st, pull_stage) for d in range(u.shape[0])])
    else:
        ax = pull_axes(u, st, pull_stage) if axes is None else np.asarray(axes, float)
    rel = None
    if relative:
        i0 = int(np.flatnonzero(st == pull_stage)[0])
        rel = q[:, i0]
    return _arm_stats(q, u, ax, st, pull_stage, t, sigma_s, threshold_N, relative_to=rel)


# ------------------------------------------------------------------------ the chain of one seed
#: DTW feature choices measured by :func:`chain_for_seed`: label -> (features, znormalize).
DTW_VARIANTS: dict[str, tuple[tuple[str, ...], bool]] = {
    "q+u": (("q", "u"), True),
    "q": (("q",), True),
    "u": (("u",), True),
    "q+qd": (("q", "qd"), True),
    "q+u raw": (("q", "u"), False),
}


@dataclass
class ChainResult:
    """The chain of one test scene and seed (see :func:`chain_for_seed`).

    Attributes
    ----------
    steps : dict of str to list of GainStats
        One GainStats per arm for each step (``own``, ``own rel``, ``warped``, ``warped rel``,
        ``aligned``, ``aligned[<variant>]``; see :func:`chain_for_seed`).
    axes : ndarray, shape (n_arms, 3)
        The pull axes in the test scene (of the aligned demos' mean force).
    info : dict
        Registration costs, order, timings (s).
    arrays : dict
        The arrays behind the numbers (for figures): ``t``, ``stage``, ``own_q``, ``own_u``,
        ``warped_q``, ``warped_u``, ``aligned_q``, ``aligned_u``, ``test_cloud``, ``demo_clouds``,
        ``warped_clouds``, ``demo_pos`` (raw), ``warped_pos``, ``warps`` (the forward TPS of each demo).
    """

    steps: dict[str, list[GainStats]]
    axes: np.ndarray
    info: dict = field(default_factory=dict)
    arrays: dict = field(default_factory=dict)


def _downsample(cloud, voxel_m):
    if not voxel_m:
        return np.asarray(cloud, float)
    from ..registration.pointcloud import voxel_downsample

    return voxel_downsample(np.asarray(cloud, float), voxel_m)


def chain_for_seed(
    demos: Sequence,
    test_cloud: np.ndarray,
    task: str,
    *,
    registration: dict | None = None,
    voxel_m: float | None = None,
    sigma_s: float = 1.0,
    threshold_N: float = THRESHOLD_N,
    dtw_variants: Mapping[str, tuple[tuple[str, ...], bool]] | None = None,
) -> ChainResult:
    """K̂ at each step of the chain for one set of demos and one test cloud.

    The steps (keys of :attr:`ChainResult.steps`):

    ``own``          the demos in their own scenes, absolute positions in the world frame (the scenes
                     share the table and the robot), along the arm's common pull axis;
    ``own rel``      the same, positions measured from each demo's own grasp point (its position at
                     the first sample of the pull stage) along its own pull axis;
    ``warped``       warped into the test scene (TPS-RPM, positions and forces), before DTW, absolute
                     positions along the test scene's pull axes;
    ``warped rel``   the same, from each demo's warped grasp point;
    ``aligned``      warped and DTW-aligned by :func:`lfd.warped_demos.warp_and_align` with its
                     defaults: the plan's input;
    ``aligned[v]``   the same warps aligned with the DTW variant ``v`` (:data:`DTW_VARIANTS`).

    ``own`` and ``warped`` share the stage-by-stage time base of the reference demo (the one
    closest to the test scene, :func:`stage_time_base`); ``warped`` and ``aligned`` share the pull
    axes (of the aligned demos' mean force), so consecutive steps differ by one operation.

    Parameters
    ----------
    demos : sequence of :class:`lfd.data.Demo` or mappings
        One stage's demos (``t_s``, ``pos_m`` (T, n_arms, 3), ``force_N``, ``stage``,
        ``cloud_m``), as ``python -m lfd synth`` writes them.
    test_cloud : ndarray, shape (P, 3)
        The test scene's cloud (m), as the warp stage renders it.
    task : {"rope", "pipe", "towel"}
    registration : dict, optional
        Keyword arguments of :func:`lfd.registration.tps_rpm` (the study's ``params.registration``).
    voxel_m : float, optional
        Voxel size of the clouds before registration (the study's ``voxel_m``).
    sigma_s : float, default 1.0
        Temporal window of Sec. VI-C (s).
    threshold_N : float
    dtw_variants : mapping, optional
        Label -> (features, znormalize) of the alignments to measure (default :data:`DTW_VARIANTS`);
        each reuses the registrations of the plan's input.

    Returns
    -------
    ChainResult
    """
    if task not in PULL_STAGE:
        raise ValueError(f"task must be one of {sorted(PULL_STAGE)}, got {task!r}")
    ps = PULL_STAGE[task]
    D = len(demos)
    if D < 2:
        raise ValueError(f"need at least 2 demos, got {D}")
    t0 = time.perf_counter()
    wa = _warp_and_align(demos, test_cloud, voxel_m, registration)  # the plan's input (registers every demo)
    t_reg = time.perf_counter() - t0
    raw, warped, wclouds = _warp_demos(demos, wa)
    ref = int(wa.order[0])
    t, st, own = stage_time_base(raw, ref, ["q", "u"])
    _, _, wb = stage_time_base(warped, ref, ["q", "u"])
    n = own["q"].shape[2]
    T = wa.t.shape[0]
    aq, au = wa.q.reshape(D, T, n, 3), wa.u.reshape(D, T, n, 3)
    st_a = np.asarray(demos[ref]["stage"], int)
    axes = pull_axes(au, st_a, ps)
    kw = dict(sigma_s=sigma_s, threshold_N=threshold_N)
    steps = _chain_steps(own, wb, st, t, (aq, au, st_a, wa.t), ps, axes, kw)
    t1 = time.perf_counter()
    variants = DTW_VARIANTS if dtw_variants is None else dtw_variants
    steps.update(_dtw_steps(warped, wa.order, aq, au, st_a, ps, axes, variants, kw))
    info = {
        "costs": wa.costs.tolist(),
        "order": wa.order.tolist(),
        "reference": ref,
        "warp_and_align_s": t_reg,
        "dtw_variants_s": time.perf_counter() - t1,
    }
    arrays = {
        "t": t,
        "stage": st,
        "own_q": own["q"],
        "own_u": own["u"],
        "warped_q": wb["q"],
        "warped_u": wb["u"],
        "aligned_t": wa.t,
        "aligned_stage": st_a,
        "aligned_q": aq,
        "aligned_u": au,
        **_cloud_arrays(test_cloud, demos, wclouds, raw, warped),
        "axes": axes,
        "warps": [w.forward for w in wa.warps],
    }
    return ChainResult(steps=steps, axes=axes, info=info, arrays=arrays)


def _warp_and_align(demos: Sequence, test_cloud, voxel_m, registration):
    """:func:`lfd.warped_demos.warp_and_align` of the demos into the test scene, the clouds downsampled
    to ``voxel_m`` first."""
    from ..warped_demos import warp_and_align

    tc = _downsample(test_cloud, voxel_m)
    small = [
        {"t_s": d["t_s"], "pos_m": d["pos_m"], "force_N": d["force_N"], "cloud_m": _downsample(d["cloud_m"], voxel_m)}
        for d in demos
    ]
    return warp_and_align(small, tc, registration=registration)


def _chain_steps(own, wb, st, t, aligned, ps, axes, kw) -> dict[str, list[GainStats]]:
    """The steps ``own``, ``own rel``, ``warped``, ``warped rel`` (the demos on the reference's stage
    time base ``t``, ``st``: ``own`` and warped ``wb``) and ``aligned`` (``(q, u, stage, t)`` of
    warp_and_align), along the test scene's pull ``axes`` but for the demos' own scenes."""
    aq, au, st_a, t_a = aligned
    return {
        "own": chain_stats(own["q"], own["u"], st, t, ps, **kw),
        "own rel": chain_stats(own["q"], own["u"], st, t, ps, relative=True, per_demo_axes=True, **kw),
        # the test scene's axes for the warped demos before DTW: the two steps differ by the alignment only
        "warped": chain_stats(wb["q"], wb["u"], st, t, ps, axes=axes, **kw),
        "warped rel": chain_stats(wb["q"], wb["u"], st, t, ps, axes=axes, relative=True, **kw),
        "aligned": chain_stats(aq, au, st_a, t_a, ps, axes=axes, **kw),
    }


def _warp_demos(demos: Sequence, wa) -> tuple[list[dict], list[dict], list[np.ndarray]]:
    """Each demo in its own scene (``t_s``, ``stage``, positions ``q``, forces ``u``), the same warped by
    its forward TPS of ``wa`` (positions ``f(q)``, forces ``J_f(q) u``, Sec. V-A), and its warped cloud."""
    raw, warped, wclouds = [], [], []
    for k, d in enumerate(demos):
        pos = np.asarray(d["pos_m"], float)
        force = np.asarray(d["force_N"], float)
        f = wa.warps[k].forward
        J = f.jacobian(pos.reshape(-1, 3))
        qw = f(pos.reshape(-1, 3)).reshape(pos.shape)
        uw = np.einsum("mga,ma->mg", J, force.reshape(-1, 3)).reshape(force.shape)  # Sec. V-A
        base = {"t_s": np.asarray(d["t_s"], float), "stage": np.asarray(d["stage"], int)}
        raw.append({**base, "q": pos, "u": force})
        warped.append({**base, "q": qw, "u": uw})
        wclouds.append(f(np.asarray(d["cloud_m"], float)))
    return raw, warped, wclouds


def _dtw_steps(warped, order, aq, au, st_a, ps, axes, variants, kw) -> dict[str, list[GainStats]]:
    """The steps ``aligned[<label>]``: the warped demos (in the plan's ``order``) aligned again with each
    DTW feature choice of ``variants``; the one of the plan (``q+u``, z-normalised) must give ``aq``, ``au``."""
    from ..align import align_demos

    D, T, n = aq.shape[:3]
    ordered = []
    for i in order:
        w = warped[int(i)]
        qf = w["q"].reshape(w["q"].shape[0], -1)
        ordered.append(
            {"t_s": w["t_s"], "q": qf, "u": w["u"].reshape(qf.shape), "qd": np.gradient(qf, w["t_s"], axis=0)}
        )
    steps = {}
    for label, (feats, zn) in variants.items():
        al = align_demos(ordered, reference=0, features=list(feats), channels=["q", "u"], znormalize=zn)
        vq, vu = al.channels["q"].reshape(D, T, n, 3), al.channels["u"].reshape(D, T, n, 3)
        if tuple(feats) == ("q", "u") and zn and not (np.allclose(vq, aq) and np.allclose(vu, au)):
            raise RuntimeError(
                "the re-alignment of the warped demos does not reproduce warp_and_align's; "
                "gain_chain.chain_for_seed is out of step with lfd.warped_demos"
            )
        steps[f"aligned[{label}]"] = chain_stats(vq, vu, st_a, al.t, ps, axes=axes, **kw)
    return steps


def _cloud_arrays(test_cloud, demos, wclouds, raw, warped) -> dict:
    """The clouds and end-effector paths of a chain's arrays (for its figures)."""
    return {
        "test_cloud": np.asarray(test_cloud, float),
        "demo_clouds": [np.asarray(d["cloud_m"], float) for d in demos],
        "warped_clouds": wclouds,
        "demo_pos": [r["q"] for r in raw],
        "warped_pos": [w["q"] for w in warped],
    }


def _cell(stats: list[GainStats], windowed: bool = False) -> str:
    if windowed:
        K = " / ".join(f"{s.K_win_N_m:+.0f}" for s in stats)
    else:
        K = " / ".join(
            f"{s.K_raw_N_m:+.0f}" + (f" ± {s.K_raw_se_N_m:.0f}" if np.isfinite(s.K_raw_se_N_m) else "") for s in stats
        )
    return f"{K}; {1000 * np.mean([s.pos_sd_m for s in stats]):.0f} mm; {np.mean([s.force_sd_N for s in stats]):.1f} N"


def chain_table(
    results: Mapping[int, ChainResult], steps: Sequence[str] = ("own", "warped", "aligned"), windowed: bool = False
) -> str:
    """Markdown table: per seed, ``K̂ arm 0 / arm 1 (N/m) ± se; pos sd (mm); force sd (N)`` per step.

    The spreads are the means over the arms.

    Parameters
    ----------
    results : mapping seed -> ChainResult
    steps : sequence of str
        Keys of :attr:`ChainResult.steps` to show, in order.
    windowed : bool
        Show K̂ of the windowed covariances instead of the raw ones.
    """
    names = {
        "own": "demos in their own scenes",
        "own rel": "own scenes, from the grasp",
        "warped": "warped, no DTW",
        "warped rel": "warped, from the grasp",
        "aligned": "warped + DTW (plan's input)",
    }
    head = ["seed"] + [names.get(s, s.replace("aligned[", "DTW on ").rstrip("]")) for s in steps]
    rows = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    for seed, r in results.items():
        rows.append(
            "| "
            + " | ".join([str(seed)] + [_cell(r.steps[s], windowed) if s in r.steps else "-" for s in steps])
            + " |"
        )
    return "\n".join(rows)


# ------------------------------------------------------------------ the warp at the rope's ends
def _window_means(q, u, axes, stage, pull_stage, threshold_N, relative=False, per_demo_axes=False):
    """Per demo and arm: window-mean position and force along the pull axis, (D, n_arms) each."""
    q = np.asarray(q, float)
    u = np.asarray(u, float)
    st = np.asarray(stage)
    if per_demo_axes:
        ax = np.stack([pull_axes(u[d], st, pull_stage) for d in range(u.shape[0])])
    else:
        ax = np.broadcast_to(np.asarray(axes, float), (q.shape[0],) + np.shape(axes))
    if relative:
        q = q - q[:, int(np.flatnonzero(st == pull_stage)[0])][:, None]
    qa = np.einsum("dtac,dac->dta", q, ax)
    ua = np.einsum("dtac,dac->dta", u, ax)
    Q, U = np.empty(qa.shape[::2]), np.empty(qa.shape[::2])
    for a in range(q.shape[2]):
        W = force_window(ua[:, :, a].mean(0), st, pull_stage, threshold_N)
        Q[:, a], U[:, a] = qa[:, W, a].mean(1), ua[:, W, a].mean(1)
    return Q, U


def warp_end_diagnostics(
    result: ChainResult, task: str, test_ends=None, beyond_m: float = 0.25, threshold_N: float = THRESHOLD_N
) -> list[dict]:
    """What each demo's warp does at the object's ends and beyond them.

    Per demo ``d`` and arm ``a`` (rows in input order), with ``e`` the demo's grasp point (its
    position at the first sample of the pull stage), ``n`` its own pull axis and ``f`` its
    TPS-RPM warp ``f(x) = x B + t + Σ_j W_j k(|x - c_j|)``:

    ``end_error_mm``       ``|f(e) - e0|`` in the table plane, ``e0`` the test scene's end the arm
                           grasps (``test_ends``; NaN without them): how well the correspondence
                           holds at the end;
    ``stretch_end``        ``n0 · J_f(e) n``: the warp's stretch along the pull at the end (``n0``
                           the test scene's pull axis);
    ``stretch_beyond``     the same ``beyond_m`` (25 cm) further out, ``e + beyond_m n``: where the
                           pulled-out ends are, outside the cloud;
    ``radial_beyond_mm``   ``|K(e + beyond_m n) W - K(e) W|``: how far the non-affine (radial) part
                           of the warp moves that point relative to the end;
    ``pull_own_mm``        the demo's window-mean pull distance from its grasp, own scene;
    ``pos_own_mm``         its window-mean position along the common world axis, own scene;
    ``pos_warped_mm``      its window-mean position along the test scene's axis after the warp;
    ``u_own_N``            its window-mean outward force, own scene;
    ``end_distance_m``     the distance between the demo's two grasp points (both arms).

    Parameters
    ----------
    result : ChainResult
    task : str
    test_ends : array_like, shape (n_arms, 3), optional
        The test scene's ends (m), arm order.
    beyond_m : float, default 0.25
        How far beyond the end the warp is probed (m; the rope teacher's ``pull_distance_m``).
    threshold_N : float

    Returns
    -------
    list of dict
    """
    A = result.arrays
    ps = PULL_STAGE[task]
    st, D = A["stage"], len(A["demo_pos"])
    i0 = int(np.flatnonzero(st == ps)[0])
    own_q, own_u = A["own_q"], A["own_u"]
    Q_rel, U_own = _window_means(own_q, own_u, None, st, ps, threshold_N, relative=True, per_demo_axes=True)
    ax_own = pull_axes(own_u, st, ps)
    Q_abs, _ = _window_means(own_q, own_u, ax_own, st, ps, threshold_N)
    Q_w, _ = _window_means(A["warped_q"], A["warped_u"], result.axes, st, ps, threshold_N)
    rows = []
    for d in range(D):
        f = A["warps"][d]
        e = own_q[d, i0]  # (n_arms, 3)
        nd = pull_axes(own_u[d], st, ps)
        for a in range(e.shape[0]):
            p = e[a] + beyond_m * nd[a]
            n0 = result.axes[a]
            Je, Jp = f.jacobian(np.stack([e[a], p]))
            kern = lambda x: f(x[None])[0] - (x @ f.lin_ + f.trans_)  # noqa: E731  (the radial part K(x) W)
            err = np.nan
            if test_ends is not None:
                err = 1000 * float(np.linalg.norm((f(e[a][None])[0] - np.asarray(test_ends, float)[a])[:2]))
            rows.append(
                {
                    "demo": d,
                    "arm": a,
                    "end_error_mm": err,
                    "stretch_end": float(n0 @ Je @ nd[a]),
                    "stretch_beyond": float(n0 @ Jp @ nd[a]),
                    "radial_beyond_mm": 1000 * float(np.linalg.norm(kern(p) - kern(e[a]))),
                    "pull_own_mm": 1000 * float(Q_rel[d, a]),
                    "pos_own_mm": 1000 * float(Q_abs[d, a]),
                    "pos_warped_mm": 1000 * float(Q_w[d, a]),
                    "u_own_N": float(U_own[d, a]),
                    "end_distance_m": float(np.linalg.norm(e[0] - e[-1])),
                }
            )
    return rows


def plot_warped_ends(result: ChainResult, task: str, title: str = "", test_ends=None, threshold_N: float = THRESHOLD_N):
    """Figure: the warped paths and ends over the test cloud, and position vs force per demo.

    Left: top-down view of the test cloud, every demo's warped end-effector paths (one colour per
    demo), its warped grasp point (circle) and the window-mean warped position (square), the test
    scene's ends (black crosses), and each demo's own grasp point in its own scene (triangle). Right, one panel per
    arm: each demo's window-mean position
    along the pull (relative to the demos' mean) against its window-mean outward force, in its own
    scene (world frame), warped (no DTW) and warped + DTW, with the slope ``-K̂`` of each step.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    A = result.arrays
    ps = PULL_STAGE[task]
    st = A["stage"]
    n_arms = A["own_q"].shape[2]
    fig = plt.figure(figsize=(6.5 + 4.2 * n_arms, 5.4))
    gs = fig.add_gridspec(1, 1 + n_arms, width_ratios=[1.6] + [1.0] * n_arms)
    ax0 = fig.add_subplot(gs[0])
    c = A["test_cloud"]
    ax0.scatter(c[:, 0], c[:, 1], s=1.5, c="0.7", label="test cloud")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    i0 = int(np.flatnonzero(st == ps)[0])
    Qw_all = A["warped_q"]
    own = A["own_q"]
    for d in range(own.shape[0]):  # the demos' own grasp points, each in its own scene (world frame)
        ax0.plot(
            own[d, i0, :, 0],
            own[d, i0, :, 1],
            "^",
            color=colors[d % len(colors)],
            ms=5,
            mfc="none",
            label="own scenes' grasp points" if d == 0 else None,
        )
    for d, wp in enumerate(A["warped_pos"]):
        col = colors[d % len(colors)]
        for a in range(n_arms):
            ax0.plot(wp[:, a, 0], wp[:, a, 1], color=col, lw=0.9, label=f"demo {d} (warped)" if a == 0 else None)
            ax0.plot(*Qw_all[d, i0, a, :2], "o", color=col, ms=5, mfc="none")
            W = force_window(
                (np.einsum("dtc,c->dt", A["warped_u"][:, :, a], result.axes[a])).mean(0), st, ps, threshold_N
            )
            ax0.plot(*Qw_all[d, W, a, :2].mean(0), "s", color=col, ms=5)
    if test_ends is not None:
        te = np.asarray(test_ends, float)
        ax0.plot(te[:, 0], te[:, 1], "kx", ms=9, mew=2, label="test rope's ends")
    ax0.set_aspect("equal", adjustable="datalim")
    ax0.set_xlabel("x (m)")
    ax0.set_ylabel("y (m)")
    ax0.set_title("warped paths (o: warped grasp, ■: mean in the force window; △: grasp in its own scene)", fontsize=9)
    ax0.legend(fontsize=7, loc="lower center", ncol=3)
    steps = [
        ("own", "own scene (world frame)", A["own_q"], A["own_u"], st, pull_axes(A["own_u"], st, ps)),
        ("warped", "warped, no DTW", A["warped_q"], A["warped_u"], st, result.axes),
        ("aligned", "warped + DTW (plan's input)", A["aligned_q"], A["aligned_u"], A["aligned_stage"], result.axes),
    ]
    marks = {"own": "^", "warped": "o", "aligned": "s"}
    for a in range(n_arms):
        ax = fig.add_subplot(gs[1 + a])
        for key, lab, q, u, s_, axes in steps:
            Q, U = _window_means(q, u, axes, s_, ps, threshold_N)
            x = 1000 * (Q[:, a] - Q[:, a].mean())
            K = result.steps[key][a].K_raw_N_m
            ax.scatter(x, U[:, a], marker=marks[key], label=f"{lab}: K̂ {K:+.0f} N/m")
            if np.ptp(x) > 0:
                xs = np.linspace(x.min(), x.max(), 2)
                ax.plot(xs, U[:, a].mean() - K * xs / 1000, lw=0.8, color=ax.collections[-1].get_facecolor()[0])
        ax.set_xlabel("position along the pull − mean of demos (mm)")
        ax.set_ylabel("outward force, mean in the window (N)")
        ax.set_title(f"arm {a}: one point per demo", fontsize=9)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


# -------------------------------------------------------- the gains table of a study's report
def _axis_gain(kp_diag: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """``n^T diag(Kp) n`` per step: (T, 3) diagonal gains and a unit axis (3,) -> (T,)."""
    return kp_diag @ (np.asarray(axis, float) ** 2)


def gains_table(study, files, stage: str | None = None) -> str | None:
    """Markdown table "Learned gains in the force-driven window" of a rope study's cells.

    Per scene and method variant that learns its gains (``ours*``, ``gmr``), averaged over the seeds whose cell ran
    (and over the
    arms): the plan's pull-axis position gain ``n^T Kp n`` (the learned, clipped gains of
    ``plan.npz``, ``<stage>.Kp``, diagonal per axis) averaged over the force-driven window, its
    fraction of the prior ``K0p`` (the cell's settings), and the data's own gain
    ``K̂ = -<Σ̂_uq>_W / <Σ̂_qq>_W`` of the warped, aligned demos the plan was fitted to (the warp
    stage's ``<stage>.npz``; windowed covariances of Sec. VI-C with the method's ``sigma``), with
    its sign. The pull axis and the window are those of :func:`pull_axes` and
    :func:`force_window` on the aligned demos' mean force.

    Parameters
    ----------
    study : lfd.config.StudyConfig
    files : lfd.experiments.deformable_report.StudyFiles
    stage : str, optional
        Default: the study's first stage.

    Returns
    -------
    str or None
        The markdown (heading, the paper's Fig. 5 sentence, the table), or None when the study's
        task has no pull stage or no ``ours`` cell has run.
    """
    task = study.task
    if task not in PULL_STAGE:
        return None
    if stage is None:
        from lfd.tasks import get_task

        stage = (study.stages or get_task(task).stages)[0]
    rows = []
    for sc in study.scenes:
        for v in study.variants:
            row = _gains_row(study, files, stage, sc, v)
            if row is not None:
                rows.append(row)
    if not rows:
        return None
    return _gains_markdown(rows)


def _seed_gains(P, meta, Wd, stage: str, ps: int, gmr: bool) -> list[tuple[float, float, float, float]] | None:
    """Per arm with a force-driven window: the plan's pull-axis gain ``n^T Kp n`` averaged over the
    window, its fraction of ``K0p``, the data gain K̂ (windowed) and the data weight ``w`` (NaN for
    GMR, ``gmr``), of one seed's ``plan.npz`` (``P``, ``meta``) and warped demos (``Wd``); None
    when the plan has no gains of ``stage`` or not on the demos' time base."""
    if f"{stage}.Kp" not in P:
        return None
    settings = (meta or {}).get("settings", {})
    K0p = float(settings.get("K0p", np.nan))
    sigma = float(settings.get("sigma", 1.0))
    q, u, t, st_w = Wd["q_m"], Wd["u_N"], Wd["t_s"], Wd["stage"]
    D, T, d3 = q.shape
    na = d3 // 3
    qa, ua = q.reshape(D, T, na, 3), u.reshape(D, T, na, 3)
    axes = pull_axes(ua, st_w, ps)
    Kd = np.asarray(P[f"{stage}.Kp"], float).reshape(-1, na, 3)
    if Kd.shape[0] != T:
        return None
    out = []
    for a in range(na):
        um = np.einsum("dtc,c->dt", ua[:, :, a], axes[a])
        W = force_window(um.mean(0), st_w, ps)
        if not W.any():
            continue
        g = data_gain(np.einsum("dtc,c->dt", qa[:, :, a], axes[a]), um, W, t=t, sigma_s=sigma)
        k = float(_axis_gain(Kd[:, a], axes[a])[W].mean())
        # Kp = w K̂ + (1 - w) K0p where no gain is clipped: the data's weight w back
        w = (K0p - k) / (K0p - g.K_win_N_m) if not gmr and k > 0 and K0p != g.K_win_N_m else np.nan
        # (GMR has no prior: its gain is the spread's, not w K̂ + (1 - w) K0p)
        out.append((k, k / K0p if K0p > 0 else np.nan, g.K_win_N_m, w))
    return out


def _gains_row(study, files, stage: str, sc: str, v: str) -> dict | None:
    """The row of :func:`gains_table` of one scene and variant: over the seeds whose cell ran; None
    for a method that does not learn its gains or without a seed to show."""
    from ..data import load_arrays
    from ..paths import parse_scene, parse_variant, scene_label

    label = scene_label(parse_scene(sc))
    name = parse_variant(v)[0].split("=", 1)[1]
    if not (name.startswith("ours") or name == "gmr"):  # the methods that learn their gains
        return None
    per_arm, n = [], 0
    for s in study.seeds:
        pfile = files.cell(label, v, s) / "plan.npz"
        wfile = files.warped(label, s) / f"{stage}.npz"
        if not (pfile.exists() and wfile.exists()):
            continue
        P, meta = load_arrays(pfile)
        Wd, _ = load_arrays(wfile)
        got = _seed_gains(P, meta, Wd, stage, PULL_STAGE[study.task], gmr=name == "gmr")
        if got is None:
            continue
        per_arm += got
        n += 1
    if not per_arm:
        return None
    kp, frac, khat, wts = (list(x) for x in zip(*per_arm))
    kh = float(np.mean(khat))
    return {
        "scene": label,
        "method": v,
        "n seeds": n,
        "pull-axis Kp [N/m]": f"{np.mean(kp):.0f} ({min(kp):.0f}–{max(kp):.0f})",
        "Kp / K0p": f"{np.nanmean(frac):.2f}",
        "data weight w": f"{np.nanmean(wts):.2f}" if np.isfinite(wts).any() else "-",
        "data gain K̂ [N/m]": f"{kh:+.0f} ({min(khat):+.0f} to {max(khat):+.0f})",
        "sign of K̂": _sign_text(khat, prior=name != "gmr"),
    }


def _gains_markdown(rows: list[dict]) -> str:
    """The section of :func:`gains_table`: heading, what the columns are, the table of ``rows``."""
    import pandas as pd

    tab = pd.DataFrame(rows)
    return "\n".join(
        [
            "## Learned gains in the force-driven window",
            "",
            f'Paper 001, Fig. 5: "{FIG5_SENTENCE}". The window: from the first step of the pull stage at '
            f"which the demos' mean outward force exceeds {THRESHOLD_N:g} N to the end of that stage; the pull "
            "axis: the horizontal direction of each arm's mean force. Kp: the learned gain along that axis "
            "(mean over the window, seeds and arms; range over seeds and arms in brackets), a fraction of the "
            "prior K0p; K̂ = -Σ̂uq/Σ̂qq of the warped, aligned demos (windowed covariances, Sec. VI-C). The raw "
            "gain is w K̂ + (1 - w) K0p with the data weight w = D Σ̂qq / (D Σ̂qq + Ψqq) (the column gives "
            "(K0p - Kp) / (K0p - K̂)); it drops to zero only where K̂ < 0 outweighs the prior.",
            "",
            tab.to_markdown(index=False),
        ]
    )


def gains_table_lines(study, files) -> list[str]:
    """:func:`gains_table` as report lines (``[]`` when there is nothing to show)."""
    md = gains_table(study, files)
    return ["", *md.split("\n")] if md else []
