"""Figures of the deformable-object studies (paper 001): Fig. 2 and Fig. 5 look-alikes, sweeps, images."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = [
    "plot_gains",
    "plot_warped",
    "plot_metric_sweep",
    "plot_variant_sweep",
    "plot_before_after",
    "placeholder",
    "plot_demos",
]

AXES = "xyz"


def plot_gains(arrays: dict, stage: str, title: str = ""):
    """Fig. 5 look-alike: learned stiffness Kp over time per axis and arm, stages shaded.

    ``arrays`` holds ``<stage>.t_s`` (T,), ``<stage>.Kp`` (T, 3 n_arms) N/m (the
    diagonal of the learned gains) and ``<stage>.stage`` (T,) (an ``execute`` cell's ``plan.npz``).
    """
    t = np.asarray(arrays[f"{stage}.t_s"])
    t = t - t[0]
    kp = np.asarray(arrays[f"{stage}.Kp"])
    st = np.asarray(arrays[f"{stage}.stage"])
    n_arms = kp.shape[1] // 3
    fig, axes = plt.subplots(n_arms, 1, figsize=(8, 2.6 * n_arms), sharex=True, squeeze=False)
    for a in range(n_arms):
        ax = axes[a, 0]
        for j in range(3):
            ax.plot(t, kp[:, 3 * a + j], label=f"Kp {AXES[j]}")
        edges = np.flatnonzero(np.diff(st)) + 1
        for e in edges:
            ax.axvline(t[e], color="k", ls="--", lw=0.8)
        for s in np.unique(st):
            idx = np.flatnonzero(st == s)
            ax.text(
                t[idx].mean(),
                ax.get_ylim()[1] * 0.92 if ax.get_ylim()[1] > 0 else 1,
                f"stage {s}",
                ha="center",
                fontsize=8,
            )
        ax.set_ylabel(f"arm {a}: Kp (N/m)")
        ax.legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(title or "learned stiffness over time")
    fig.tight_layout()
    return fig


def plot_warped(arrays: dict, title: str = ""):
    """Fig. 2 look-alike: demo clouds and trajectories, and the same warped into the test scene (top view).

    ``arrays`` is a ``warp`` output (``test_cloud_m``, ``demo_cloud_k``,
    ``warped_demo_cloud_k``, ``demo_pos_k``, ``q_m`` (D, T, 3 n_arms), ``order``).
    """
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(12, 5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    k = 0
    while f"demo_cloud_{k}" in arrays:
        c = arrays[f"demo_cloud_{k}"]
        a0.scatter(c[:, 0], c[:, 1], s=1, color=colors[k % len(colors)], alpha=0.4)
        pos = arrays[f"demo_pos_{k}"]
        for arm in range(pos.shape[1]):
            a0.plot(pos[:, arm, 0], pos[:, arm, 1], color=colors[k % len(colors)], lw=1, ls="-" if arm == 0 else "--")
        if f"warped_demo_cloud_{k}" in arrays:
            wc = arrays[f"warped_demo_cloud_{k}"]
            a1.scatter(wc[:, 0], wc[:, 1], s=1, color=colors[k % len(colors)], alpha=0.25)
        k += 1
    tc = arrays["test_cloud_m"]
    a1.scatter(tc[:, 0], tc[:, 1], s=2, color="0.2", label="test scene cloud")
    q = arrays["q_m"]
    order = arrays["order"]
    n_arms = q.shape[2] // 3
    for d in range(q.shape[0]):
        col = colors[int(order[d]) % len(colors)]
        for arm in range(n_arms):
            a1.plot(
                q[d, :, 3 * arm],
                q[d, :, 3 * arm + 1],
                color=col,
                lw=1,
                ls="-" if arm == 0 else "--",
                label=f"demo {int(order[d])} warped" if arm == 0 else None,
            )
    for ax, ttl in ((a0, "demonstrations (their own scenes)"), (a1, "warped into the test scene")):
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(ttl)
    a1.legend(fontsize=7, loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_metric_sweep(summary, column: str, title: str = "", scale: float = 1.0, unit: str = "", variant_order=None):
    """Metric (mean ± sd over seeds) against the scene, one line per method variant.

    A point averaged over fewer seeds than the study ran (the others diverged) is labelled
    with the count, e.g. "3/5"; a scene where a variant failed in every seed has no point.
    """
    fig, ax = plt.subplots(figsize=(7, 4))
    variants = variant_order or list(dict.fromkeys(summary.variant))
    scenes = list(dict.fromkeys(summary.scene))

    def _x(sc):
        vals = [float(p.split("=")[1]) for p in sc.split(",") if "=" in p]
        return vals[0] if vals else 0.0

    xs = np.array([_x(s) for s in scenes])
    for v in variants:
        sub = summary[summary.variant == v].set_index("scene").reindex(scenes)
        m = sub[f"{column}.mean"].to_numpy(float) * scale
        sd = sub[f"{column}.sd"].to_numpy(float) * scale
        line = ax.errorbar(xs, m, yerr=sd, marker="o", capsize=3, label=v.replace("method=", ""))
        n_ok_col, n_col = f"{column.split('.')[0]}.n_ok", "n_seeds"
        if n_ok_col in sub and n_col in sub:  # how many seeds a partial point averages ("3/5")
            for x, y, k, n in zip(xs, m, sub[n_ok_col].to_numpy(float), sub[n_col].to_numpy(float)):
                if np.isfinite(y) and k < n:
                    ax.annotate(
                        f"{int(k)}/{int(n)}",
                        (x, y),
                        xytext=(5, 4),
                        textcoords="offset points",
                        fontsize=7,
                        color=line[0].get_color(),
                    )
    ax.set_xlabel(scenes[0].split("=")[0] if scenes and "=" in scenes[0] else "scene")
    ax.set_ylabel(f"{column} ({unit})")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_variant_sweep(summary, column: str, labels: dict, title: str = "", scale: float = 1.0, unit: str = ""):
    """Metric (mean ± sd over seeds) per method variant of a one-scene study (a parameter sweep).

    ``labels`` maps each variant (in plot order) to its axis label; variants with no finished
    cell are marked "failed" at the axis.
    """
    fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(labels) + 2), 4))
    sub = summary.set_index("variant")
    for i, (v, lab) in enumerate(labels.items()):
        m = float(sub.at[v, f"{column}.mean"]) * scale if v in sub.index else np.nan
        sd = float(sub.at[v, f"{column}.sd"]) * scale if v in sub.index else np.nan
        if np.isfinite(m):
            ax.errorbar([i], [m], yerr=[0.0 if not np.isfinite(sd) else sd], marker="o", capsize=4, color="C0")
        else:
            ax.annotate(
                "failed",
                (i, 0),
                xycoords=("data", "axes fraction"),
                xytext=(0, 4),
                textcoords="offset points",
                ha="center",
                color="C3",
            )
    ax.set_xticks(range(len(labels)), list(labels.values()), rotation=20, ha="right", fontsize=8)
    ax.set_xlim(-0.5, len(labels) - 0.5)
    ax.set_ylabel(f"{column} ({unit})")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def plot_before_after(before: np.ndarray, after: np.ndarray, title: str = ""):
    """Two rendered RGB images side by side."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for ax, img, ttl in zip(axes, (before, after), ("before", "after")):
        ax.imshow(img)
        ax.set_title(ttl)
        ax.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def placeholder(text: str):
    fig = plt.figure(figsize=(4, 2))
    fig.text(0.5, 0.5, text, ha="center", va="center")
    return fig


def plot_rope_scenes(scenes: dict, footprint: tuple | None = None, title: str = ""):
    """Top-down view of rope test scenes: ``{label: nodes (N+1, 3) m}``, with the camera footprint.

    ``footprint`` is ``(x0, x1, y0, y1)`` in m (the table area the camera sees); the ends of
    each rope are marked, so the shared end layout is visible.
    """
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    for label, nodes in scenes.items():
        nodes = np.asarray(nodes, float)
        (line,) = ax.plot(nodes[:, 0], nodes[:, 1], lw=2, label=label)
        ax.plot(nodes[[0, -1], 0], nodes[[0, -1], 1], "o", color=line.get_color(), ms=6)
    if footprint is not None:
        x0, x1, y0, y1 = footprint
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], "k--", lw=1, label="camera view")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or "test ropes: the demo rope's end layout, the extra length in the knot")
    fig.tight_layout()
    return fig


def plot_demos(paths, out_png) -> Path:
    """Figure of recorded demos: trajectories over the initial cloud, forces over time.

    One row per task kind found in ``paths``: (a) top-down view of the first
    demo's initial cloud with every demo's end-effector paths, (b) force
    magnitude per arm over time, (c) stage over time. Written atomically.
    """
    from lfd.data import atomic_path, load_demo

    demos = [load_demo(pth) for pth in paths]
    if not demos:
        raise ValueError("plot_demos needs at least one demo path")
    kinds = sorted({d.kind for d in demos})
    fig, axes = plt.subplots(len(kinds), 3, figsize=(15, 4.2 * len(kinds)), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for r, kind in enumerate(kinds):
        ds = [d for d in demos if d.kind == kind]
        ax0, ax1, ax2 = axes[r]
        cloud = ds[0]["cloud_m"]
        ax0.scatter(cloud[:, 0], cloud[:, 1], s=1, c="0.6", label="initial cloud (demo 0)")
        for i, d in enumerate(ds):
            pos = d["pos_m"]
            for a in range(pos.shape[1]):
                ax0.plot(
                    pos[:, a, 0],
                    pos[:, a, 1],
                    color=colors[i % len(colors)],
                    lw=1,
                    ls="-" if a == 0 else "--",
                    label=f"demo {d.meta.get('demo_index', i)}" if a == 0 else None,
                )
            f = np.linalg.norm(d["force_N"], axis=-1)
            for a in range(f.shape[1]):
                ax1.plot(d.t, f[:, a], color=colors[i % len(colors)], lw=1, ls="-" if a == 0 else "--")
            ax2.step(d.t, d["stage"], color=colors[i % len(colors)], where="post")
        ax0.set_aspect("equal", adjustable="datalim")
        ax0.set_xlabel("x (m)")
        ax0.set_ylabel("y (m)")
        ax0.set_title(f"{kind}: end-effector paths (arm 0 solid, arm 1 dashed)")
        ax0.legend(fontsize=7, loc="best")
        ax1.set_xlabel("t (s)")
        ax1.set_ylabel("|force| (N)")
        ax1.set_title(f"{kind}: end-effector force")
        ax2.set_xlabel("t (s)")
        ax2.set_ylabel("stage")
        ax2.set_title(f"{kind}: stage")
    fig.tight_layout()
    out_png = Path(out_png)
    with atomic_path(out_png, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return out_png
