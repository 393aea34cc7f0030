"""Rendering a design's rollout: an animated GIF or a PNG still (matplotlib)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["render", "render_locomotion"]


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

    if isinstance(task, LocomotionTask):
        return render_locomotion(task, x, out, fps=fps, frames=frames, **kw)
    raise ValueError(f"task {task.name!r} has no renderer (supported: locomotion tasks)")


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
