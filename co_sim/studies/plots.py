"""Figures in the style of the paper's: position versus time (figures 6, 11), trajectories (8, 12)."""

from __future__ import annotations

from pathlib import Path

from airjet_ctrl import AXIS_X, Layout
from co_sim.core.master import Episode

__all__ = ["plot_stabilization", "plot_trajectories"]


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path) -> None:
    tmp = path.with_name(path.stem + ".part.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)


def plot_stabilization(runs: dict[str, Episode], y_g: float, band: float, perturbation_times, path: Path,
                       title: str) -> None:
    """y of the part's centre versus time, the target dashed, the +/- band shaded."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.2))
    for k, (label, ep) in enumerate(runs.items()):
        ax.plot(ep.t, ep.state[:, 1], f"C{k}-", lw=1.3, label=label)
    t_end = max(ep.t[-1] for ep in runs.values())
    ax.axhline(y_g, color="k", ls="--", lw=1, label=f"target y_g = {y_g:g} mm")
    ax.axhspan(y_g - band, y_g + band, color="0.85", label=f"+/- {band:g} mm")
    for t in perturbation_times:
        ax.axvline(t, color="C3", ls=":", lw=1)
    if perturbation_times:
        ax.plot([], [], "C3:", label="perturbations")
    ax.set(xlim=(0, t_end), xlabel="time (s)", ylabel="y of the part's centre (mm)", title=title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def plot_trajectories(runs: dict[str, Episode], layout: Layout, path: Path, title: str,
                      x_target: float = 7.5, window: float = 2.5) -> None:
    """Trajectories of the part's centre over the surface, the target window on the north border."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 6.2))
    x0, x1, y0, y1 = layout.area
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="0.3"))
    xy = layout.nozzle_xy
    ax.plot(xy[layout.nozzle_axis == AXIS_X, 0], xy[layout.nozzle_axis == AXIS_X, 1], "s", ms=3, color="0.8",
            label="nozzles (x axis)")
    ax.plot(xy[layout.nozzle_axis != AXIS_X, 0], xy[layout.nozzle_axis != AXIS_X, 1], "D", ms=3, color="0.65",
            label="nozzles (y axis)")
    ax.plot([x_target - window, x_target + window], [y1, y1], color="C2", lw=5, alpha=0.6,
            label=f"target: north border, {x_target:g} +/- {window:g} mm")
    for k, (label, ep) in enumerate(runs.items()):
        ax.plot(ep.state[:, 0], ep.state[:, 1], f"C{k % 10}-", lw=1.4, label=label)
        ax.plot(ep.state[0, 0], ep.state[0, 1], f"C{k % 10}o", ms=4)
    ax.set(xlim=(x0 - 2, x1 + 2), ylim=(y0 - 2, y1 + 2), aspect="equal", xlabel="x (mm)", ylabel="y (mm)",
           title=title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def plot_figure15(paths, task, path: Path, layout_area=(0.0, 15.0, 0.0, 15.0)) -> None:
    """Figure 15: trajectories of one run's learning episodes, in four panels of a quarter each."""
    plt = pyplot()
    n = len(paths)
    quarters = [(k * n // 4, (k + 1) * n // 4) for k in range(4)]
    fig, axes = plt.subplots(1, 4, figsize=(16, 4.4), sharey=True)
    x0, x1, y0, y1 = layout_area
    for ax, (a, b) in zip(axes, quarters):
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="0.3"))
        ax.plot([7.5 - 2.5, 7.5 + 2.5], [y1, y1], color="C2", lw=5, alpha=0.6)
        for p in paths[a:b]:
            ax.plot(p[:, 0], p[:, 1], lw=0.6, alpha=0.5)
        ax.plot(task.x_start, task.y_start, "ko", ms=4)
        ax.set(xlim=(x0 - 1, x1 + 1), ylim=(y0 - 1, y1 + 1), aspect="equal", xlabel="x (mm)",
               title=f"episodes {a + 1}-{b}")
    axes[0].set_ylabel("y (mm)")
    fig.suptitle("Learning from scratch with SOaN, fully decentralized (cf. the paper's figure 15); "
                 "green: the target window on the north border")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
