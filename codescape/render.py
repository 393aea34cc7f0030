"""Rendering a design's rollout: an animated GIF or a PNG still (matplotlib)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

import numpy as np

from .tasks.locomotion import LocomotionRollout
from .tasks.manipulation import ManipulationRollout

__all__ = ["render", "register_renderer", "render_locomotion", "render_manipulation"]


def _mpl():
    import matplotlib

    if os.environ.get("MPLBACKEND") is None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    return plt, LineCollection


#: rollout type -> renderer ``fn(rollout, out, fps=...) -> Path``; see :func:`register_renderer`
_RENDERERS: dict[type, Callable] = {}


def register_renderer(rollout_type: type):
    """Register ``fn(rollout, out, fps=30, **kw) -> Path`` for rollouts of ``rollout_type``."""

    def deco(fn):
        _RENDERERS[rollout_type] = fn
        return fn

    return deco


def render(task, x, out, fps: int = 30, frames: int = 120, **kw) -> Path:
    """Render design ``x`` (normalised, shape ``(dim,)``) of ``task`` to ``out``.

    The task's rollout (about ``frames`` frames) picks the renderer by its type.
    The suffix picks the format: ``.gif`` (animation) or ``.png`` / ``.pdf`` /
    ``.svg`` (a still).
    """
    suffix = Path(out).suffix.lower()
    if suffix not in (".gif", ".png", ".pdf", ".svg"):
        raise ValueError(f"unsupported output format {suffix!r}; use .gif, .png, .pdf or .svg")
    try:
        ro = task.rollout(x, frames=frames)
    except NotImplementedError:
        raise ValueError(f"task {task.name!r} has no rollout to render") from None
    fn = _RENDERERS.get(type(ro))
    if fn is None:
        raise ValueError(f"no renderer for {type(ro).__name__}; registered: {', '.join(t.__name__ for t in _RENDERERS)}")
    return fn(ro, out, fps=fps, **kw)


def _save_anim(fig, draw, frame_ids, out: Path, fps: int):
    from matplotlib.animation import FuncAnimation, PillowWriter

    anim = FuncAnimation(fig, draw, frames=frame_ids, blit=False)
    tmp = out.with_name(out.name + ".tmp.gif")
    anim.save(tmp, writer=PillowWriter(fps=fps))
    os.replace(tmp, out)


def _save_still(fig, out: Path, dpi: int):
    tmp = out.with_name(out.stem + ".tmp" + out.suffix)
    fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
    os.replace(tmp, out)


@register_renderer(LocomotionRollout)
def render_locomotion(ro: LocomotionRollout, out, fps: int = 30, strain_range: float = 0.3) -> Path:
    """Springs coloured by strain (actuators drawn thick), masses, ground, and the
    reference mass (node 0) with its path. A still shows the last frame."""
    plt, LineCollection = _mpl()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    pos = ro.positions  # (F, N, 2)
    T = pos.shape[0]
    a, b = ro.springs[:, 0], ro.springs[:, 1]
    l0, act, ground = ro.rest_length, ro.actuated, ro.ground
    ref = pos[:, 0]

    lo = pos.reshape(-1, 2).min(0)
    hi = pos.reshape(-1, 2).max(0)
    pad = 0.1
    fig, ax = plt.subplots(figsize=(max(4.0, 2.5 * (hi[0] - lo[0] + 2 * pad) / max(hi[1] - lo[1] + 2 * pad, 0.3)), 3.2))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(ground - 0.05, max(hi[1] + pad, ground + 0.4))
    ax.set_aspect("equal")
    ax.axhspan(ground - 1, ground, color="0.85", zorder=0)
    ax.axhline(ground, color="0.3", lw=1)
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
        seg = np.stack([p[a], p[b]], axis=1)
        length = np.linalg.norm(seg[:, 0] - seg[:, 1], axis=1)
        lc.set_segments(seg)
        lc.set_array((length - l0) / l0)
        masses.set_offsets(p)
        path.set_data(ref[: t + 1, 0], ref[: t + 1, 1])
        refdot.set_offsets(p[:1])
        state = "DIVERGED  " if ro.diverged else ""
        title.set_text(f"{ro.name}  {state}t = {ro.times[t]:.2f} s  x_ref = {p[0, 0]:.3f}  loss = {ro.loss:.4f}")
        return lc, masses, path, refdot, title

    if out.suffix.lower() == ".gif":
        _save_anim(fig, draw, range(T), out, fps)
    else:
        draw(T - 1)
        _save_still(fig, out, 150)
    plt.close(fig)
    return out


@register_renderer(ManipulationRollout)
def render_manipulation(ro: ManipulationRollout, out, fps: int = 30, env: int | None = 0, strip: int = 6) -> Path:
    """Fingers (upper and lower, actuated, halves in two colours; mount rungs black),
    the ellipse with an orientation mark, the target orientation (dashed), ground,
    walls and the torque as an arc arrow.

    ``.gif``: an animation of environment ``env``. ``.png`` / ``.pdf``: a strip of
    ``strip`` frames of ``env``, or with ``env=None`` the final frame of every
    environment.
    """
    plt, _ = _mpl()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)

    suffix = out.suffix.lower()
    if suffix == ".gif":
        fig, ax = plt.subplots(figsize=(5, 4.5))
        e = 0 if env is None else env
        _save_anim(fig, lambda k: _draw_hand(ax, ro, k, e), range(ro.fingers.shape[0]), out, fps)
    elif suffix in (".png", ".pdf", ".svg"):
        if env is None:
            envs = list(range(ro.fingers.shape[-1]))
            ks = [ro.fingers.shape[0] - 1] * len(envs)
        else:
            ks = np.linspace(0, ro.fingers.shape[0] - 1, strip).astype(int).tolist()
            envs = [env] * len(ks)
        fig, axes = plt.subplots(1, len(ks), figsize=(2.6 * len(ks), 2.8), squeeze=False)
        for ax, k, e in zip(axes[0], ks, envs):
            _draw_hand(ax, ro, k, e)
            ax.set_xticks([])
            ax.set_yticks([])
        fig.suptitle(f"{ro.name}  loss = {ro.loss:.4f}", fontsize=9)
        _save_still(fig, out, 120)
    plt.close("all")
    return out


def _draw_hand(ax, ro: ManipulationRollout, k: int, e: int):
    """Frame ``k`` of environment ``e``: ground, walls, the fingers, the ellipse with its
    orientation (red) and the target's (dashed green), and the torque's arc."""
    import math

    from matplotlib.patches import Ellipse

    _, LineCollection = _mpl()
    ax.clear()
    f = ro.fingers[k, :, :, e]
    wall = ro.wall
    ax.axhspan(-1, 0, color="0.85")
    ax.axvline(-wall, color="0.3", lw=2)
    ax.axvline(wall, color="0.3", lw=2)
    a, b = ro.springs[:, 0], ro.springs[:, 1]
    seg = np.stack([f[a], f[b]], axis=1)
    colours = np.where(ro.upper[:, None], np.array([[0.12, 0.47, 0.71, 1]]), np.array([[1.0, 0.5, 0.05, 1]]))
    ax.add_collection(LineCollection(seg, colors=colours, linewidths=1.0))
    ax.scatter(f[ro.fixed, 0], f[ro.fixed, 1], c="k", s=12, zorder=3)
    c, th = ro.centre[k, :, e], float(ro.theta[k, e])
    ax.add_patch(Ellipse(c, 2 * ro.a[e], 2 * ro.b[e], angle=math.degrees(th), fc="0.75", ec="k", zorder=2))
    ax.plot([c[0], c[0] + ro.a[e] * math.cos(th)], [c[1], c[1] + ro.a[e] * math.sin(th)], "r-", lw=2, zorder=4)
    tt = ro.theta_target
    ax.plot([c[0], c[0] + ro.a[e] * math.cos(tt)], [c[1], c[1] + ro.a[e] * math.sin(tt)], "g--", lw=1.5, zorder=4)
    _torque_arc(ax, ro, c, float(ro.torque[k, e]), e)
    ax.set_xlim(-wall - 0.3, wall + 0.3)
    ax.set_ylim(-0.3, float(ro.fingers[..., 1, :].max()) + 0.5)
    ax.set_aspect("equal")
    ax.set_title(f"env {e}  t = {ro.times[k]:.2f} s  theta = {math.degrees(th):.0f} deg", fontsize=8)


def _torque_arc(ax, ro: ManipulationRollout, c, tau: float, e: int):
    """The torque on the ellipse as an arc arrow around ``c``, its length in proportion to
    ``|tau|`` against the task's largest torque (none for no torque)."""
    import math

    from matplotlib.patches import FancyArrowPatch

    if not abs(tau) > 0:
        return
    rad = 0.6 * ro.b[e]
    span = 2.5 * abs(tau) / max(ro.torque_max, 1e-9)
    start = np.array([c[0] + rad, c[1]])
    end = np.array([c[0] + rad * math.cos(math.copysign(span, tau)), c[1] + rad * math.sin(math.copysign(span, tau))])
    ax.add_patch(FancyArrowPatch(start, end, connectionstyle=f"arc3,rad={0.4 * math.copysign(1, tau)}",
                                 arrowstyle="->", mutation_scale=12, color="purple", lw=1.5, zorder=5))
