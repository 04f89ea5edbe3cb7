"""Warp several demonstrations into a test scene and align them in time (paper 001, Sec. V).

For each demonstration ``d`` (Sec. V-B):

1. register its initial scene cloud ``P^d`` to the test cloud ``P^0`` with
   TPS-RPM, giving ``f^d`` and a registration cost;
2. warp its trajectory: positions ``q~ = f^d(q^)``, forces ``u~ = J_f(q^) u^``
   (Sec. V-A; the Jacobian at the *demonstrated* position);
3. order the demos by registration cost; the closest one (``D_1``) is the time
   reference;
4. DTW-align every warped demo to ``D_1`` on the features ``dtw_features`` (default: positions
   and forces, z-normalised; see :func:`warp_and_align`);
5. velocities by finite differences of the aligned, warped positions
   (``np.gradient`` over the reference time axis), "which has the advantage
   that no additional bookkeeping is necessary to compensate for the time warp".

The result feeds :func:`lfd.impedance.fit_variable_impedance`. Numpy/scipy
only (through :mod:`lfd.registration` and :mod:`lfd.align`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .align import align_demos
from .registration import tps_rpm, warp_trajectory

__all__ = ["WarpedDemos", "warp_and_align"]

#: Channels the DTW of :func:`warp_and_align` can match on.
_DTW_FEATURES = ("q", "u", "qd")


@dataclass
class WarpedDemos:
    """Demonstrations warped into the test scene and aligned in time.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Reference time axis (s): the closest demo's.
    q : ndarray, shape (D, T, d)
        Warped positions (m), ``d = 3 * n_arms``, demos in order of cost.
    qd : ndarray, shape (D, T, d)
        Finite-difference velocities (m/s).
    u : ndarray, shape (D, T, d)
        Warped forces (N).
    order : ndarray of int, shape (D,)
        Original index of each row (closest demo first).
    costs : ndarray, shape (D,)
        Registration cost of each demo, in input order.
    warps : list
        The TPS-RPM results, in input order.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    order: np.ndarray
    costs: np.ndarray
    warps: list = field(default_factory=list)

    def as_mapping(self) -> dict[str, np.ndarray]:
        """``{"q", "u", "t"}`` for :func:`lfd.impedance.fit_variable_impedance`."""
        return {"q": self.q, "u": self.u, "t": self.t}


def _get(demo, key):
    if isinstance(demo, Mapping):
        if key not in demo:
            raise ValueError(f"demonstration has no {key!r}; it has {sorted(demo)}")
        return np.asarray(demo[key], float)
    try:
        return np.asarray(demo[key], float)
    except KeyError as exc:
        raise ValueError(str(exc)) from None


def warp_and_align(
    demos: Sequence,
    test_cloud: np.ndarray,
    *,
    cloud_key: str = "cloud_m",
    pos_key: str = "pos_m",
    force_key: str = "force_N",
    window: int | None = None,
    registration: dict | None = None,
    dtw_features: Sequence[str] = ("q", "u"),
    dtw_znormalize: bool = True,
) -> WarpedDemos:
    """Register, warp, order and DTW-align demonstrations (see module docstring).

    Parameters
    ----------
    demos : sequence of mappings or :class:`lfd.data.Demo`
        Each with ``t_s`` (T_d,), the initial cloud ``cloud_key`` (P_d, 3),
        positions ``pos_key`` (T_d, 3) or (T_d, n_arms, 3) and forces
        ``force_key`` of the same shape.
    test_cloud : ndarray, shape (P0, 3)
        The test scene (m).
    window : int, optional
        Sakoe-Chiba band of the DTW.
    registration : dict, optional
        Keyword arguments of :func:`lfd.registration.tps_rpm`.
    dtw_features : sequence of {"q", "u", "qd"}, default ("q", "u")
        Channels of the warped demos the DTW matches: ``"q"`` positions (m), ``"u"`` forces (N),
        ``"qd"`` velocities (m/s, finite differences of the warped positions on each demo's own
        time axis). Paper 001, Sec. V-B, says only that DTW time-aligns "the trajectories"; the
        authors' code (rll/lfd, ``lfd/lfmd/analyze_data.py``, ``dof_val_cost``) matches
        positions, rotations, forces and torques with the weights 1, 0.1, 1, 1 (m, rad, N, N m;
        velocities 0), so the default aligns on positions and forces.
    dtw_znormalize : bool, default True
        Scale each feature column by its pooled mean and sd before matching, so that metres and
        newtons weigh equally (:func:`lfd.align.align_demos`). ``False`` matches raw values (m,
        N, m/s), where a force difference of 1 N weighs as much as a position difference of 1 m
        and the forces decide the alignment, as with the authors' unit weights.

    Raises
    ------
    ValueError
        Fewer than 2 demos, mismatched shapes, NaN, an unknown DTW feature.
    """
    if len(demos) < 2:
        raise ValueError(f"need at least 2 demonstrations to learn gains, got {len(demos)}")
    feats = [dtw_features] if isinstance(dtw_features, str) else list(dtw_features)
    bad = [f for f in feats if f not in _DTW_FEATURES]
    if bad or not feats:
        raise ValueError(f"dtw_features must name one or more of {list(_DTW_FEATURES)}, got {dtw_features!r}")
    test_cloud = np.asarray(test_cloud, float)
    warped, results = [], []
    for k, demo in enumerate(demos):
        t = _get(demo, "t_s")
        pos = _get(demo, pos_key)
        force = _get(demo, force_key)
        if pos.shape != force.shape or pos.shape[-1] != 3 or pos.shape[0] != t.shape[0]:
            raise ValueError(
                f"demo {k}: {pos_key} {pos.shape}, {force_key} {force.shape} and t_s {t.shape} do not match (T, "
                "[n_arms,] 3)"
            )
        res = tps_rpm(_get(demo, cloud_key), test_cloud, **(registration or {}))
        arms = pos.reshape(t.shape[0], -1, 3)
        fr = force.reshape(t.shape[0], -1, 3)
        q_w = np.empty_like(arms)
        u_w = np.empty_like(fr)
        for a in range(arms.shape[1]):
            w = warp_trajectory(res.forward, arms[:, a], forces=fr[:, a])
            q_w[:, a], u_w[:, a] = w.positions, w.forces
        q_flat = q_w.reshape(t.shape[0], -1)
        warped.append(
            {
                "t_s": t,
                "q": q_flat,
                "u": u_w.reshape(t.shape[0], -1),
                "qd": np.gradient(q_flat, t, axis=0) if t.shape[0] > 1 else np.zeros_like(q_flat),
            }
        )
        results.append(res)
    costs = np.array([r.cost for r in results], float)
    order = np.argsort(costs, kind="stable")
    ordered = [warped[i] for i in order]
    al = align_demos(
        ordered, reference=0, features=feats, channels=["q", "u"], window=window, znormalize=bool(dtw_znormalize)
    )
    q = al.channels["q"]
    qd = np.gradient(q, al.t, axis=1)
    return WarpedDemos(t=al.t, q=q, qd=qd, u=al.channels["u"], order=order, costs=costs, warps=results)
