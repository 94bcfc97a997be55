"""Plots of lockstep runs (matplotlib, imported lazily; ``pip install cpsnav[plot]``).

- :func:`plot_run`: the world (obstacles, bounds, goal), the true path with the robot disc at
  the start, the end and any collision, and time series of v/ω (commanded, desired, true),
  tracking errors (xe, ye, θe) and clearance, with lost packets marked.
- :func:`plot_grid`: a grid of paths (rows: worlds, columns: mode × loss setting) for the suite.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from cpsnav.errors import CpsnavError

__all__ = ["plot_run", "plot_grid", "draw_world"]


def _mpl():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib import patches
    except ImportError as exc:  # pragma: no cover - optional dependency
        raise CpsnavError("plotting needs matplotlib: pip install 'cpsnav[plot]'") from exc
    return plt, patches


def draw_world(ax: Any, world: Any, patches: Any = None) -> None:
    """Obstacles (grey), bounds (dashed) and goal (green circle) of ``world`` on ``ax``."""
    if patches is None:
        _, patches = _mpl()
    for b in world.solid_boxes():
        ax.add_patch(patches.Polygon(b.corners(), closed=True, fc="0.55", ec="0.2", lw=0.6))
    for c in world.cylinders:
        ax.add_patch(patches.Circle((c.x_m, c.y_m), c.radius_m, fc="0.55", ec="0.2", lw=0.6))
    if world.bounds is not None:
        b = world.bounds
        ax.add_patch(patches.Rectangle((b.x_min_m, b.y_min_m), b.x_max_m - b.x_min_m, b.y_max_m - b.y_min_m,
                                       fill=False, ls="--", ec="0.5", lw=0.6))
    if world.goal is not None:
        g = world.goal
        ax.add_patch(patches.Circle((g.x_m, g.y_m), g.radius_m, fill=False, ec="tab:green", lw=1.2))


def _path(ax: Any, result: Any, patches: Any, color: str = "tab:blue", discs: bool = True) -> None:
    tr = result.trace
    s = result.summary
    r = result.config.sim.robot_radius_m
    if tr.x.size:
        ax.plot(tr.x, tr.y, color=color, lw=1.2)
        if discs:
            ax.add_patch(patches.Circle((tr.x[0], tr.y[0]), r, fill=False, ec=color, lw=0.8, ls=":"))
            th = tr.theta[-1]
            ax.add_patch(patches.Circle((tr.x[-1], tr.y[-1]), r, fill=False,
                                        ec="tab:red" if s.collided else color, lw=1.0))
            ax.plot([tr.x[-1], tr.x[-1] + r * math.cos(th)], [tr.y[-1], tr.y[-1] + r * math.sin(th)],
                    color="tab:red" if s.collided else color, lw=1.0)
        if s.collided and s.collision_time_s is not None:
            i = int(np.searchsorted(tr.t, s.collision_time_s))
            i = min(i, tr.x.size - 1)
            ax.plot(tr.x[i], tr.y[i], "x", color="tab:red", ms=8, mew=2)


def _limits(ax: Any, world: Any, result: Any | None = None) -> None:
    xs, ys = world.obstacle_extent_points()
    if world.goal is not None:
        xs.append(world.goal.x_m)
        ys.append(world.goal.y_m)
    if result is not None and result.trace.x.size:
        xs += [float(np.nanmin(result.trace.x)), float(np.nanmax(result.trace.x))]
        ys += [float(np.nanmin(result.trace.y)), float(np.nanmax(result.trace.y))]
    if xs:
        m = 0.5
        ax.set_xlim(min(xs) - m, max(xs) + m)
        ax.set_ylim(min(ys) - m, max(ys) + m)
    ax.set_aspect("equal", adjustable="box")


def plot_run(result: Any, path: str | Path, title: str | None = None) -> Path:
    """World + path (left), v/ω, errors and clearance over time (right). Returns the path."""
    plt, patches = _mpl()
    s = result.summary
    tr = result.trace
    fig = plt.figure(figsize=(13, 7.5))
    gs = fig.add_gridspec(3, 2, width_ratios=(1.25, 1.0), hspace=0.35, wspace=0.2)
    ax = fig.add_subplot(gs[:, 0])
    draw_world(ax, result.world, patches)
    _path(ax, result, patches)
    _limits(ax, result.world, result)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, lw=0.3)
    status = "COLLISION" if s.collided else ("goal" if s.reached_goal else s.end_reason)
    ax.set_title(title or f"{s.world}: {s.guidance_mode} guidance, law {s.control_law}, seed {s.seed} — {status}\n"
                 f"min clearance {s.min_clearance_m:.3f} m, distance {s.distance_m:.2f} m, "
                 f"{s.sim_time_s:.1f} s simulated", fontsize=9)

    t = tr.t
    a1 = fig.add_subplot(gs[0, 1])
    a1.plot(t, tr.v_cmd, label="v cmd", color="tab:blue", lw=0.9)
    a1.plot(t, tr.v_true, label="v true", color="tab:blue", lw=0.6, alpha=0.6, ls="--")
    a1.plot(t, tr.v_d, label="v_d", color="tab:cyan", lw=0.6)
    a1b = a1.twinx()
    a1b.plot(t, tr.omega_cmd, label="ω cmd", color="tab:orange", lw=0.9)
    a1b.plot(t, tr.omega_true, label="ω true", color="tab:orange", lw=0.6, alpha=0.6, ls="--")
    a1b.plot(t, tr.omega_d, label="ω_d", color="tab:red", lw=0.6)
    a1.set_ylabel("v [m/s]")
    a1b.set_ylabel("ω [rad/s]")
    h1, l1 = a1.get_legend_handles_labels()
    h2, l2 = a1b.get_legend_handles_labels()
    a1.legend(h1 + h2, l1 + l2, fontsize=7, ncol=3, loc="upper right")
    lost = tr.command_lost
    if lost.any():
        a1.plot(t[lost], np.zeros(int(lost.sum())), "|", color="k", ms=6, label="cmd lost")
    a1.grid(True, lw=0.3)

    a2 = fig.add_subplot(gs[1, 1], sharex=a1)
    a2.plot(t, tr.xe, label="xe [m]", lw=0.8)
    a2.plot(t, tr.ye, label="ye [m]", lw=0.8)
    a2.plot(t, tr.theta_e, label="θe [rad]", lw=0.8)
    a2.legend(fontsize=7, ncol=3, loc="upper right")
    a2.set_ylabel("tracking error")
    a2.grid(True, lw=0.3)

    a3 = fig.add_subplot(gs[2, 1], sharex=a1)
    a3.plot(t, tr.clearance, color="tab:green", lw=0.9, label="clearance [m]")
    a3.axhline(0.0, color="tab:red", lw=0.6)
    fl = tr.frame_lost
    if fl.any():
        a3.plot(t[fl], np.zeros(int(fl.sum())), "|", color="tab:purple", ms=6, label="frame lost")
    a3.set_ylabel("clearance [m]")
    a3.set_xlabel("t [s]")
    a3.legend(fontsize=7, loc="upper right")
    a3.grid(True, lw=0.3)
    out = Path(path)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_grid(results: Sequence[Sequence[Any]], path: str | Path, row_labels: Sequence[str],
              col_labels: Sequence[str]) -> Path:
    """``results[i][j]`` is a SimResult (or None) for row i (world) and column j (setting)."""
    plt, patches = _mpl()
    nr, nc = len(results), max(len(r) for r in results)
    fig, axes = plt.subplots(nr, nc, figsize=(2.3 * nc, 2.0 * nr), squeeze=False)
    for i, row in enumerate(results):
        for j in range(nc):
            ax = axes[i][j]
            ax.set_xticks([])
            ax.set_yticks([])
            res = row[j] if j < len(row) else None
            if res is None:
                ax.axis("off")
                continue
            draw_world(ax, res.world, patches)
            _path(ax, res, patches, color="tab:red" if res.summary.collided else "tab:blue", discs=False)
            _limits(ax, res.world, res)
            if i == 0:
                ax.set_title(col_labels[j], fontsize=7)
            if j == 0:
                ax.set_ylabel(row_labels[i], fontsize=7)
            s = res.summary
            ax.text(0.02, 0.02, ("X " if s.collided else "") + f"{s.min_clearance_m:.2f}", transform=ax.transAxes,
                    fontsize=6, color="tab:red" if s.collided else "k")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
