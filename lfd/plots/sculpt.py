"""Figures of the sculpting study (look-alikes of paper 000, Figs. 2b and 3)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..data import atomic_path  # noqa: E402

__all__ = ["plot_demos", "plot_aligned", "plot_force_estimation", "save_figure"]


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
