"""Figures: flights in 3-D with the platform drawn, and reward curves (the paper's Figs. 5-7)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # headless: files and arrays, never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uavland.task.landing import LandingParams  # noqa: E402


def draw_platform(ax, task: LandingParams) -> None:
    """The 4 m x 4 m green top and the 0.5 m red square, in platform-relative coordinates."""
    for half, color in ((task.platform_half_size, "tab:green"), (task.red_half_size, "tab:red")):
        xs = np.array([-half, half, half, -half, -half])
        ys = np.array([-half, -half, half, half, -half])
        ax.plot(xs, ys, np.zeros_like(xs), color=color)
        ax.plot_trisurf(xs[:4], ys[:4], np.zeros(4), color=color, alpha=0.3)


def flight_figure(trajectories: list[np.ndarray] | np.ndarray, task: LandingParams, title: str = ""):
    """3-D plot of flights; each trajectory is (steps, 6) observations (platform-relative)."""
    if isinstance(trajectories, np.ndarray) and trajectories.ndim == 2:
        trajectories = [trajectories]
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    draw_platform(ax, task)
    for traj in trajectories:
        traj = np.asarray(traj)
        ax.plot(traj[:, 0], traj[:, 1], traj[:, 2], color="tab:blue", lw=1)
        ax.scatter(*traj[-1, :3], color="black", s=8)
    lim = task.start_half_width + 0.5
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(0, task.start_altitude - task.platform_center[2] + 0.5))
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="height above platform (m)", title=title)
    return fig


def figure_rgb(fig) -> np.ndarray:
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image


def flight_rgb(trajectory: np.ndarray, task: LandingParams) -> np.ndarray:
    return figure_rgb(flight_figure(trajectory, task))
