"""Rendering a design's rollout: an animated GIF or a PNG still (matplotlib)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["render", "render_locomotion", "render_manipulation"]


def _mpl():
    import matplotlib

    if os.environ.get("MPLBACKEND") is None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    return plt, LineCollection


def render(task, x, out, fps: int = 30, frames: int = 120, **kw) -> Path:
    """Render design ``x`` (normalised, shape ``(dim,)``) of ``task`` to ``out``.

    The suffix picks the format: ``.gif`` (animation) or ``.png`` / ``.pdf``
    (a still of the last frame with the whole reference path).
    """
    from .tasks.locomotion import LocomotionTask
    from .tasks.manipulation import ManipulationTask

    if isinstance(task, LocomotionTask):
        return render_locomotion(task, x, out, fps=fps, frames=frames, **kw)
    if isinstance(task, ManipulationTask):
        return render_manipulation(task, x, out, fps=fps, frames=frames, **kw)
    raise ValueError(f"task {task.name!r} has no renderer (supported: locomotion and manipulation tasks)")


def render_locomotion(task, x, out, fps: int = 30, frames: int = 120, strain_range: float = 0.3) -> Path:
    """Springs coloured by strain (actuators drawn thick), masses, ground, and the
    reference mass (node 0) with its path."""
    plt, LineCollection = _mpl()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    ro = task.rollout(x)
    robot = task.robot  # creation order (rollout positions are per node, order-free)
    pos = ro.positions  # (T, N, 2)
    T = pos.shape[0]
    l0 = np.asarray(ro.design.l0)[:, 0]
    # design.l0 is in simulation order; map back to creation order for display.
    inv = np.empty_like(task._perm)
    inv[task._perm] = np.arange(len(task._perm))
    l0 = l0[inv]
    act = robot.actuated
    ref = pos[:, 0]

    lo = pos.reshape(-1, 2).min(0)
    hi = pos.reshape(-1, 2).max(0)
    pad = 0.1
    fig, ax = plt.subplots(figsize=(max(4.0, 2.5 * (hi[0] - lo[0] + 2 * pad) / max(hi[1] - lo[1] + 2 * pad, 0.3)), 3.2))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(task.sim.ground - 0.05, max(hi[1] + pad, task.sim.ground + 0.4))
    ax.set_aspect("equal")
    ax.axhspan(task.sim.ground - 1, task.sim.ground, color="0.85", zorder=0)
    ax.axhline(task.sim.ground, color="0.3", lw=1)
    cmap = plt.get_cmap("coolwarm")
    lc = LineCollection([], cmap=cmap, linewidths=np.where(act, 3.5, 1.2), zorder=2)
    lc.set_clim(-strain_range, strain_range)
    ax.add_collection(lc)
    masses = ax.scatter([], [], s=10, c="k", zorder=3)
    (path,) = ax.plot([], [], color="tab:green", lw=1, zorder=1)
    refdot = ax.scatter([], [], s=40, c="tab:green", edgecolors="k", zorder=4)
    title = ax.set_title("")
    fig.colorbar(lc, ax=ax, label="strain (l - l0) / l0", fraction=0.03)

    def draw(t):
        p = pos[t]
        seg = np.stack([p[robot.a], p[robot.b]], axis=1)
        length = np.linalg.norm(seg[:, 0] - seg[:, 1], axis=1)
        lc.set_segments(seg)
        lc.set_array((length - l0) / l0)
        masses.set_offsets(p)
        path.set_data(ref[: t + 1, 0], ref[: t + 1, 1])
        refdot.set_offsets(p[:1])
        state = "DIVERGED  " if ro.diverged else ""
        title.set_text(f"{task.name}  {state}t = {t * ro.dt:.2f} s  x_ref = {p[0, 0]:.3f}  loss = {ro.loss:.4f}")
        return lc, masses, path, refdot, title

    suffix = out.suffix.lower()
    if suffix == ".gif":
        from matplotlib.animation import FuncAnimation, PillowWriter

        idx = np.unique(np.linspace(0, T - 1, max(2, frames)).astype(int))
        anim = FuncAnimation(fig, draw, frames=idx, blit=False)
        tmp = out.with_name(out.name + ".tmp.gif")
        anim.save(tmp, writer=PillowWriter(fps=fps))
        os.replace(tmp, out)
    elif suffix in (".png", ".pdf", ".svg"):
        draw(T - 1)
        tmp = out.with_name(out.stem + ".tmp" + out.suffix)
        fig.savefig(tmp, dpi=150, bbox_inches="tight")
        os.replace(tmp, out)
    else:
        plt.close(fig)
        raise ValueError(f"unsupported output format {out.suffix!r}; use .gif, .png, .pdf or .svg")
    plt.close(fig)
    return out


def render_manipulation(task, x, out, fps: int = 30, frames: int = 120, env: int | None = 0, strip: int = 6) -> Path:
    """Fingers (upper and lower, actuated, halves in two colours; mount rungs black),
    the ellipse with an orientation mark, the target orientation (dashed), ground,
    walls and the torque as an arc arrow.

    ``.gif``: an animation of environment ``env``. ``.png`` / ``.pdf``: a strip of
    ``strip`` frames of ``env``, or with ``env=None`` the final frame of every
    environment.
    """
    import math

    from matplotlib.patches import Ellipse, FancyArrowPatch

    plt, LineCollection = _mpl()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    T = task.config.steps
    every = max(1, (T - 1) // max(frames, 2))
    ro = task.rollout(x, every=every)
    lad = task.ladder
    creation = lad.creation_springs()
    a = np.array([s[0] for s in creation])
    b = np.array([s[1] for s in creation])
    block = np.array([s[4] for s in creation])
    upper = block < task.upper
    wall = task.phys.wall
    tmax = max(float(np.abs(task.env_torque).max()), 1e-9)

    def draw(ax, k, e):
        ax.clear()
        f = ro.fingers[k, :, :, e]
        ax.axhspan(-1, 0, color="0.85")
        ax.axvline(-wall, color="0.3", lw=2)
        ax.axvline(wall, color="0.3", lw=2)
        seg = np.stack([f[a], f[b]], axis=1)
        colours = np.where(upper[:, None], np.array([[0.12, 0.47, 0.71, 1]]), np.array([[1.0, 0.5, 0.05, 1]]))
        ax.add_collection(LineCollection(seg, colors=colours, linewidths=1.0))
        ax.scatter(f[lad.fixed(), 0], f[lad.fixed(), 1], c="k", s=12, zorder=3)
        c, th = ro.centre[k, :, e], float(ro.theta[k, e])
        ax.add_patch(Ellipse(c, 2 * ro.a[e], 2 * ro.b[e], angle=math.degrees(th), fc="0.75", ec="k", zorder=2))
        ax.plot([c[0], c[0] + ro.a[e] * math.cos(th)], [c[1], c[1] + ro.a[e] * math.sin(th)], "r-", lw=2, zorder=4)
        tt = task.theta_target
        ax.plot([c[0], c[0] + ro.a[e] * math.cos(tt)], [c[1], c[1] + ro.a[e] * math.sin(tt)], "g--", lw=1.5, zorder=4)
        tau = float(ro.torque[k, e])
        if abs(tau) > 0:
            rad = 0.6 * ro.b[e]
            span = 2.5 * abs(tau) / tmax
            start = np.array([c[0] + rad, c[1]])
            end = np.array([c[0] + rad * math.cos(math.copysign(span, tau)), c[1] + rad * math.sin(math.copysign(span, tau))])
            ax.add_patch(FancyArrowPatch(start, end, connectionstyle=f"arc3,rad={0.4 * math.copysign(1, tau)}",
                                         arrowstyle="->", mutation_scale=12, color="purple", lw=1.5, zorder=5))
        ax.set_xlim(-wall - 0.3, wall + 0.3)
        ax.set_ylim(-0.3, float(ro.fingers[..., 1, :].max()) + 0.5)
        ax.set_aspect("equal")
        ax.set_title(f"env {e}  t = {k * ro.dt:.2f} s  theta = {math.degrees(th):.0f} deg", fontsize=8)

    suffix = out.suffix.lower()
    if suffix == ".gif":
        from matplotlib.animation import FuncAnimation, PillowWriter

        fig, ax = plt.subplots(figsize=(5, 4.5))
        e = 0 if env is None else env
        anim = FuncAnimation(fig, lambda k: draw(ax, k, e), frames=range(ro.fingers.shape[0]))
        tmp = out.with_name(out.name + ".tmp.gif")
        anim.save(tmp, writer=PillowWriter(fps=fps))
        os.replace(tmp, out)
    elif suffix in (".png", ".pdf", ".svg"):
        if env is None:
            envs = list(range(ro.fingers.shape[-1]))
            ks = [ro.fingers.shape[0] - 1] * len(envs)
        else:
            ks = np.linspace(0, ro.fingers.shape[0] - 1, strip).astype(int).tolist()
            envs = [env] * len(ks)
        fig, axes = plt.subplots(1, len(ks), figsize=(2.6 * len(ks), 2.8), squeeze=False)
        for ax, k, e in zip(axes[0], ks, envs):
            draw(ax, k, e)
            ax.set_xticks([])
            ax.set_yticks([])
        fig.suptitle(f"{task.name}  loss = {ro.loss:.4f}", fontsize=9)
        tmp = out.with_name(out.stem + ".tmp" + out.suffix)
        fig.savefig(tmp, dpi=120, bbox_inches="tight")
        os.replace(tmp, out)
    else:
        raise ValueError(f"unsupported output format {out.suffix!r}; use .gif, .png, .pdf or .svg")
    plt.close("all")
    return out
