"""Stages 5 and 6 of the PBD step (:mod:`codescape.physics.pbd`): the finger particles and
the ellipse against the ground and the two walls, each with friction along the surface.

They take the engine's ``Model``, ``Config``, ``Params`` and ``State`` (or ``ObjectState``).
"""

from __future__ import annotations

import jax.numpy as jnp

from .ladder import cross2, ellipse_inertia, support_point
from .xla import materialise

__all__ = ["project_particle_environment", "project_object_environment"]


def project_particle_environment(model, cfg, state, p):
    """Particles above the ground and inside the walls, each with friction along
    the surface capped at ``mu`` x depth; the mount rungs back to where they are fixed."""
    x, r, mu = state.x, cfg.radius, cfg.friction

    def project(px, py, x0, y0):
        below = jnp.maximum(r - py, 0.0)
        beyond = jnp.maximum(jnp.abs(px) - (cfg.wall - r), 0.0)
        fr_x = jnp.clip(px - x0, -mu * below, mu * below)  # ground friction: the x motion
        fr_y = jnp.clip(py - y0, -mu * beyond, mu * beyond)  # wall friction: the y motion
        return jnp.clip(px - fr_x, -cfg.wall + r, cfg.wall - r), py + below - fr_y

    # materialised (codescape.physics.xla): the coordinates are sliced and stacked outside
    p = jnp.stack(materialise(project, p[:, 0], p[:, 1], x[:, 0], x[:, 1]), axis=1)
    return jnp.where(jnp.asarray(model.ladder.fixed())[:, None, None], x, p)


def project_object_environment(cfg, params, obj, c, th):
    """The ellipse against the ground and both walls: rigid contact at its support point
    in each plane's outward direction, with friction along the plane. Returns ``(c, th)``."""
    M = cfg.object_mass
    inertia = ellipse_inertia(M, params.a, params.b)
    for dx_, dy_, lim in ((0.0, -1.0, 0.0), (1.0, 0.0, cfg.wall), (-1.0, 0.0, cfg.wall)):
        s = support_point(c, th, params.a, params.b, dx_, dy_)
        depth = jnp.maximum(s[0] * dx_ + s[1] * dy_ - lim, 0.0)  # beyond the plane
        nx, ny = -dx_, -dy_  # push back
        rx, ry = s[0] - c[0], s[1] - c[1]
        rn = cross2(rx, ry, nx, ny)
        w_normal = 1.0 / M + rn**2 / inertia
        lam = depth / w_normal
        # friction along the plane: the support point's motion this step
        tx, ty = -ny, nx
        motion = (c[0] - obj.c[0] - (th - obj.theta) * ry) * tx + (c[1] - obj.c[1] + (th - obj.theta) * rx) * ty
        rt = cross2(rx, ry, tx, ty)
        w_t = 1.0 / M + rt**2 / inertia
        lam_t = jnp.where(depth > 0, jnp.clip(motion, -cfg.friction * depth, cfg.friction * depth) / w_t, 0.0)
        c = c + jnp.stack([lam * nx - lam_t * tx, lam * ny - lam_t * ty]) / M
        th = th + (lam * rn - lam_t * rt) / inertia
    return c, th
