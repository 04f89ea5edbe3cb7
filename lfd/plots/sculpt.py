"""Figures of the sculpting study (look-alikes of paper 000, Figs. 2b and 3)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..data import atomic_path  # noqa: E402

__all__ = [
    "plot_demos",
    "plot_aligned",
    "plot_force_estimation",
    "plot_generalization",
    "plot_sweep_heatmaps",
    "plot_media_errors",
    "variant_style",
    "VARIANT_STYLES",
    "save_figure",
]


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Save a figure atomically and close it."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
    return path


def plot_demos(demos, title: str = "Sculpting demonstrations"):
    """Fig. 2(b) look-alike: depth, parallel position and forces of each demo over time."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for k, d in enumerate(demos):
        t = d["t_s"]
        lab = f"Demo{k + 1}"
        axes[0, 0].plot(t, 1e3 * d["x_m"][:, 0], label=lab)
        axes[0, 1].plot(t, 1e3 * d["x_m"][:, 1], label=lab)
        axes[1, 0].plot(t, d["f_N"][:, 0], lw=0.6, label=lab)
        axes[1, 1].plot(t, d["f_N"][:, 1], lw=0.6, label=lab)
    axes[0, 0].set_ylabel("normal depth x_n [mm]")
    axes[0, 1].set_ylabel("parallel position x_p [mm]")
    axes[1, 0].set_ylabel("normal force f_n [N]")
    axes[1, 1].set_ylabel("parallel force f_p [N]")
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    axes[0, 0].legend()
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_aligned(t, channels, title: str = "Demonstrations after multidimensional DTW"):
    """Aligned positions and forces of all demos on the reference time axis."""
    x, f = channels["x_m"], channels["f_N"]
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for k in range(x.shape[0]):
        lab = f"Demo{k + 1}"
        axes[0, 0].plot(t, 1e3 * x[k, :, 0], label=lab)
        axes[0, 1].plot(t, 1e3 * x[k, :, 1], label=lab)
        axes[1, 0].plot(t, f[k, :, 0], lw=0.6)
        axes[1, 1].plot(t, f[k, :, 1], lw=0.6)
    for ax, lab in zip(axes.flat, ["x_n [mm]", "x_p [mm]", "f_n [N]", "f_p [N]"]):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("reference time [s]")
    axes[0, 0].legend()
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_force_estimation(t, targets, predictions, title: str = "Force estimation by LR on training data"):
    """Fig. 3 look-alike: demonstrated (blue dashed) vs estimated (red) force per demo."""
    K = targets["normal"].shape[0]
    fig, axes = plt.subplots(2, K, figsize=(3.6 * K, 5.5), sharex=True, squeeze=False)
    for j, direction in enumerate(("normal", "parallel")):
        for k in range(K):
            ax = axes[j, k]
            ax.plot(t, targets[direction][k], "b--", lw=0.8, label="demonstrated")
            ax.plot(t, predictions[direction][k], "r-", lw=1.0, label="estimated")
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_title(f"Demo{k + 1}")
            if k == 0:
                ax.set_ylabel(f"{direction} force [N]")
            if j == 1:
                ax.set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


METHOD_COLORS = {"lr": "tab:green", "lwr": "tab:cyan", "lwpr": "tab:red", "gwdl": "tab:purple"}

#: One colour and line style per method variant, the same in every sculpting figure. The
#: paper's colours (Figs. 4-6: LR green, LWR turquoise, LWPR red, GWDL magenta) for the
#: methods; each GWDL order its own shade and dash, so the curve that fails can be told apart.
VARIANT_STYLES = {
    "LR": {"color": "tab:green", "linestyle": "-"},
    "LWR": {"color": "tab:cyan", "linestyle": "-"},
    "LWPR": {"color": "tab:red", "linestyle": "-"},
    "GWDL-1": {"color": "#e377c2", "linestyle": ":"},
    "GWDL-2": {"color": "#b000b0", "linestyle": "--"},
    "GWDL-3": {"color": "#4b0082", "linestyle": "-."},
}
_EXTRA = ["tab:olive", "tab:brown", "tab:gray", "tab:blue", "tab:orange"]


def variant_style(label: str) -> dict:
    """Colour and line style of a variant label (``GWDL-2``); unknown labels get a stable fallback."""
    if label in VARIANT_STYLES:
        return dict(VARIANT_STYLES[label])
    import zlib

    return {"color": _EXTRA[zlib.crc32(label.encode()) % len(_EXTRA)], "linestyle": (0, (5, 1, 1, 1))}


def plot_generalization(plan, executions: dict, demo_forces=None, demo_t=None, title: str = ""):
    """Figs. 4-6 look-alike: forces (top) and realised positions (bottom) per method.

    Parameters
    ----------
    plan : Plan
        The desired plan (drawn in black).
    executions : dict
        label -> Execution.
    demo_forces : ndarray, shape (K, T, 2), optional
        Demonstrated forces (blue dashed).
    """
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    if demo_forces is not None:
        for k in range(demo_forces.shape[0]):
            for j in range(2):
                axes[0, j].plot(
                    demo_t, demo_forces[k, :, j], "b--", lw=0.6, alpha=0.6, label="demonstrated" if k == 0 else None
                )
    for label, ex in executions.items():
        st = variant_style(label)
        for j in range(2):
            axes[0, j].plot(plan.t, ex.f_pred[:, j], lw=1.0, label=label, **st)
            axes[1, j].plot(plan.t, 1e3 * ex.x_hat[:, j], lw=1.2, label=label, **st)
    for j in range(2):
        axes[1, j].plot(plan.t, 1e3 * plan.x[:, j], "k-", lw=1.4, label="desired")
    axes[0, 0].set_ylabel("normal force [N]")
    axes[0, 1].set_ylabel("parallel force [N]")
    axes[1, 0].set_ylabel("normal position [mm]")
    axes[1, 1].set_ylabel("parallel position [mm]")
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_sweep_heatmaps(df, value: str = "E_n_mean", title: str = ""):
    """One heat map per method variant of ``value`` over (scale_n, scale_p)."""
    variants = list(dict.fromkeys(df["variant"]))
    n = len(variants)
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    vals = np.log10(df[value].clip(lower=1e-12))
    vmin, vmax = float(vals.min()), float(vals.max())
    for ax, v in zip(axes.flat, variants):
        s = df[df.variant == v].pivot(index="scale_p", columns="scale_n", values=value)
        im = ax.imshow(
            np.log10(s.to_numpy().clip(1e-12)), origin="lower", aspect="auto", vmin=vmin, vmax=vmax, cmap="viridis"
        )
        ax.set_xticks(range(len(s.columns)), [f"{c:g}" for c in s.columns], fontsize=7)
        ax.set_yticks(range(len(s.index)), [f"{c:g}" for c in s.index], fontsize=7)
        ax.set_xlabel("scale_n")
        ax.set_ylabel("scale_p")
        ax.set_title(v, fontsize=9)
        fig.colorbar(im, ax=ax, label=f"log10 {value} [m^2]")
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_media_errors(summary, tables: dict, media: list, title: str = ""):
    """Tracking errors per medium: one panel per (table, E_n/E_p), a bar per variant in its colour
    (hatched: some seed diverged, the bar is the mean of the others; a cross: every seed diverged).

    Parameters
    ----------
    summary : pandas.DataFrame
        Columns medium, label, scale_n, scale_p, E_*_mean, E_*_sd, n_ok, n_seeds.
    tables : dict
        Panel name -> plan ``(scale_n, scale_p)``.
    media : list of str
    """
    labels = list(dict.fromkeys(summary["label"]))
    fig, axes = plt.subplots(len(tables), 2, figsize=(11, 3.3 * len(tables)), squeeze=False)
    width = 0.8 / max(len(labels), 1)
    for i, (tname, (sn, sp)) in enumerate(tables.items()):
        s = summary[np.isclose(summary.scale_n, sn) & np.isclose(summary.scale_p, sp)]
        for j, e in enumerate(("E_n", "E_p")):
            ax = axes[i, j]
            for k, lab in enumerate(labels):
                st = variant_style(lab)
                for mi, m in enumerate(media):
                    r = s[(s.medium == m) & (s.label == lab)]
                    if not len(r):
                        continue
                    r = r.iloc[0]
                    x = mi + (k - (len(labels) - 1) / 2) * width
                    mean, sd = float(r[f"{e}_mean"]), float(r[f"{e}_sd"]) if np.isfinite(r[f"{e}_sd"]) else 0.0
                    if not np.isfinite(mean):
                        ax.annotate("×", (x, 0.02), xycoords=("data", "axes fraction"), ha="center", color=st["color"])
                        continue
                    ax.bar(
                        x,
                        mean,
                        width,
                        color=st["color"],
                        edgecolor="k",
                        lw=0.4,
                        hatch="//" if r.n_ok < r.n_seeds else None,
                        label=lab if mi == 0 else None,
                    )
                    ax.errorbar(x, mean, yerr=[[min(sd, 0.9 * mean)], [sd]], color="k", lw=0.6, capsize=1.5)
            ax.set_yscale("log")
            ax.set_xticks(range(len(media)), media)
            ax.set_ylabel(f"{e} [m^2]")
            ax.set_title(f"{tname} (scale_n={sn:g}, scale_p={sp:g}): {e}", fontsize=9)
            ax.grid(alpha=0.3, axis="y")
    axes[0, 0].legend(fontsize=7, ncol=2)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
