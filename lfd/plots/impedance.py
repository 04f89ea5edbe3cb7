"""Figures for variable-impedance plans (paper 001, Fig. 5)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt  # lfd.plots (imported first) selects Agg
import numpy as np
from matplotlib.figure import Figure

from lfd.impedance import ImpedancePlan

__all__ = ["plot_gains"]

DEFAULT_LABELS = ("x (side to side)", "y (in and out)", "z (up and down)")


def _spans(stage_bounds, t0: float, t1: float) -> list[tuple[float, float]]:
    """Normalise ``stage_bounds`` to a list of (start, end) pairs in s."""
    a = np.asarray(stage_bounds, dtype=float)
    if a.size == 0:
        return []
    if a.ndim == 1:  # boundaries between consecutive stages
        if np.any(np.diff(a) <= 0):
            raise ValueError(f"stage_bounds as boundaries must be strictly increasing, got {a}")
        edges = np.concatenate([[t0] if a[0] > t0 else [], a, [t1] if a[-1] < t1 else []])
        return [(float(edges[i]), float(edges[i + 1])) for i in range(len(edges) - 1)]
    if a.ndim == 2 and a.shape[1] == 2:
        if np.any(a[:, 1] <= a[:, 0]):
            raise ValueError(f"stage_bounds spans must have start < end, got {a.tolist()}")
        return [(float(s), float(e)) for s, e in a]
    raise ValueError(
        "stage_bounds must be a sequence of (start, end) pairs in s or a 1-D sequence of "
        f"stage boundaries, got shape {a.shape}"
    )


def plot_gains(
    plan: ImpedancePlan,
    ax=None,
    stage_bounds=None,
    labels: Sequence[str] = DEFAULT_LABELS,
    title: str = "position gains",
    *,
    which: str = "Kp",
    stage_names: Sequence[str] | None = None,
) -> Figure:
    """Plot the diagonal gains over time, one line per axis (like Fig. 5).

    Parameters
    ----------
    plan : ImpedancePlan
        Plan from :func:`lfd.impedance.fit_gains`.
    ax : matplotlib Axes, optional
        Axes to draw in; a new figure is made if omitted.
    stage_bounds : sequence, optional
        Task stages to shade, in s: either ``(start, end)`` pairs, or a 1-D
        increasing sequence of boundaries (stages between consecutive ones and
        the plan's ends). Alternate stages are shaded.
    labels : sequence of str
        Legend label of each axis; axes beyond the labels are named ``dof k``.
    title : str
        Axes title.
    which : {"Kp", "Kv"}, default "Kp"
        Plot position gains (N/m) or velocity gains (N s/m).
    stage_names : sequence of str, optional
        Text written at the top of each shaded stage.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(plan, ImpedancePlan):
        raise ValueError(f"plan must be an ImpedancePlan, got {type(plan).__name__}")
    if which not in ("Kp", "Kv"):
        raise ValueError(f"which must be 'Kp' or 'Kv', got {which!r}")
    K = plan.Kp if which == "Kp" else plan.Kv
    unit = "N/m" if which == "Kp" else "N s/m"
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(7.0, 3.2))
    else:
        fig = ax.figure
    t = plan.t
    if stage_bounds is not None:
        spans = _spans(stage_bounds, float(t[0]), float(t[-1]))
        if stage_names is not None and len(stage_names) != len(spans):
            raise ValueError(f"stage_names has {len(stage_names)} names for {len(spans)} stages")
        for i, (s, e) in enumerate(spans):
            ax.axvspan(s, e, color="0.85" if i % 2 == 0 else "0.93", zorder=0, lw=0)
            if stage_names is not None:
                ax.text(
                    0.5 * (s + e),
                    1.0,
                    stage_names[i],
                    transform=ax.get_xaxis_transform(),
                    ha="center",
                    va="bottom",
                    fontsize=8,
                )
    for k in range(plan.n_dims):
        name = labels[k] if k < len(labels) else f"dof {k}"
        ax.plot(t, K[:, k, k], label=name, lw=1.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{which} ({unit})")
    ax.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
    ax.set_ylim(bottom=0.0)
    ax.set_title(title, pad=14 if stage_names is not None else None)
    ax.legend(loc="best", fontsize=8)
    if own:
        fig.tight_layout()
    return fig
