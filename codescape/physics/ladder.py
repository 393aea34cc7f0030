"""Ladder fingers and the ellipse: topology, geometry and curvature actuation.

The static pieces of the PBD engine (:mod:`codescape.physics.pbd`); the physics
they encode is in ``docs/physics-manipulation.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from .xla import materialise

__all__ = ["Ladder", "ellipse_sdf", "ellipse_sdf_xy", "support_point", "cross2", "curvature", "rest_lengths",
           "rung_rows", "onto_rungs", "ellipse_inertia"]


@dataclass(frozen=True, eq=False)
class Ladder:
    """Static topology of two ladder fingers of ``nb`` blocks each.

    Particle ``f * 2 (nb + 1) + 2 r + s`` is rung ``r`` (0 = mount), side ``s``
    (0: -x side, 1: +x side) of finger ``f`` (0: left, 1: right).

    Springs, in *design* (creation) order per finger: the base rung, then per
    block: side -x, side +x, diagonal (-x top to +x bottom), diagonal (+x top
    to -x bottom), rung. ``sim_order`` permutes them into the simulation order
    [rungs, sides -x, sides +x, diagonals a, diagonals b], each finger-major.
    """

    nb: int

    @property
    def n_particles(self) -> int:
        return 4 * (self.nb + 1)

    @property
    def springs_per_finger(self) -> int:
        return 5 * self.nb + 1

    @property
    def n_springs(self) -> int:
        return 2 * self.springs_per_finger

    def pid(self, f, r, s):
        return f * 2 * (self.nb + 1) + 2 * r + s

    def creation_springs(self):
        """``[(a, b, kind, finger, block)]`` in creation order; kind in rung/side0/side1/diag_a/diag_b."""
        out = []
        for f in range(2):
            out.append((self.pid(f, 0, 0), self.pid(f, 0, 1), "rung", f, -1))
            for b in range(self.nb):
                out.append((self.pid(f, b, 0), self.pid(f, b + 1, 0), "side0", f, b))
                out.append((self.pid(f, b, 1), self.pid(f, b + 1, 1), "side1", f, b))
                out.append((self.pid(f, b, 0), self.pid(f, b + 1, 1), "diag_a", f, b))
                out.append((self.pid(f, b, 1), self.pid(f, b + 1, 0), "diag_b", f, b))
                out.append((self.pid(f, b + 1, 0), self.pid(f, b + 1, 1), "rung", f, b))
        return out

    def sim_order(self) -> np.ndarray:
        """Permutation: simulation spring ``i`` is creation spring ``perm[i]``."""
        sp = self.creation_springs()
        perm = []
        for kind in ("rung", "side0", "side1", "diag_a", "diag_b"):
            perm += [i for i, s in enumerate(sp) if s[2] == kind]
        return np.asarray(perm, np.int32)

    def sim_endpoints(self):
        sp = self.creation_springs()
        perm = self.sim_order()
        return np.array([sp[i][0] for i in perm]), np.array([sp[i][1] for i in perm])

    def triangles(self) -> np.ndarray:
        """``(2 * 2 nb, 3)`` particle indices of each block's two triangles."""
        tri = []
        for f in range(2):
            for b in range(self.nb):
                l0, r0, l1, r1 = self.pid(f, b, 0), self.pid(f, b, 1), self.pid(f, b + 1, 0), self.pid(f, b + 1, 1)
                tri += [(l0, r0, l1), (r0, r1, l1)]
        return np.asarray(tri)

    def fixed(self) -> np.ndarray:
        """``(n_particles,)`` True for the mount rungs."""
        m = np.zeros(self.n_particles, bool)
        for f in range(2):
            m[[self.pid(f, 0, 0), self.pid(f, 0, 1)]] = True
        return m

    def boundary(self) -> np.ndarray:
        """``(2, 2 (nb + 1))`` each finger's boundary loop, counter-clockwise: its
        -x side from the mount down to the tip, then its +x side back up (the
        segment from the last to the first is the mount rung). A segment's
        outward normal is its direction turned clockwise, ``(t_y, -t_x)``."""
        return np.array([[self.pid(f, r, 0) for r in range(self.nb + 1)]
                         + [self.pid(f, r, 1) for r in range(self.nb, -1, -1)] for f in range(2)])


def rot(theta):
    """``(cos theta, sin theta)``, materialised (:func:`codescape.physics.xla.materialise`):
    their consumers are ``(P, N)`` and would otherwise evaluate them ``P`` times over
    (measured: 132 against 10 us for one ``(88, 500)`` consumer)."""
    return materialise(lambda th: (jnp.cos(th), jnp.sin(th)), theta)


def ellipse_sdf(p, c, theta, a, b):
    """Approximate signed distance of points to an ellipse, and the outward normal.

    ``d = (rho - 1) rho / |A^-2 q|`` with ``q`` the point in the ellipse frame
    and ``rho = |A^-1 q|``: the first-order distance of the implicit function,
    exact on the boundary.

    Args:
      p: ``(..., 2, N)`` points; c: ``(2, N)`` centre; theta, a, b: ``(N,)``.
    Returns:
      ``(d, n)``: ``(..., N)`` distances and ``(..., 2, N)`` unit normals (world).
    """
    d, nx, ny = ellipse_sdf_xy(p[..., 0, :], p[..., 1, :], c, theta, a, b)
    return d, jnp.stack([nx, ny], axis=-2)


def ellipse_sdf_xy(px, py, c, theta, a, b):
    """:func:`ellipse_sdf` of points given by their coordinates ``px``, ``py``
    ``(..., N)``; returns ``(d, nx, ny)``, each ``(..., N)``."""
    co, si = rot(theta)
    dx, dy = px - c[0], py - c[1]
    qx, qy = co * dx + si * dy, -si * dx + co * dy
    ux, uy = qx / a, qy / b
    rho = jnp.sqrt(ux**2 + uy**2 + 1e-12)
    gx, gy = qx / a**2, qy / b**2
    gn = jnp.sqrt(gx**2 + gy**2 + 1e-12)
    d = (rho - 1.0) * rho / gn
    nx_l, ny_l = gx / gn, gy / gn
    return d, co * nx_l - si * ny_l, si * nx_l + co * ny_l


def ellipse_inertia(mass, a, b):
    """Moment of inertia of a uniform ellipse of ``mass`` with semi-axes ``a``, ``b``."""
    return mass * (a**2 + b**2) / 4


def support_point(c, theta, a, b, dx, dy):
    """The ellipse's extreme point in world direction ``(dx, dy)`` (unit), ``(2, N)``."""
    co, si = rot(theta)
    lx, ly = co * dx + si * dy, -si * dx + co * dy  # direction in the ellipse frame
    ex, ey = a * lx, b * ly
    norm = jnp.sqrt(ex**2 + ey**2 + 1e-12)
    px, py = a * ex / norm, b * ey / norm  # A (A d) / |A d|
    return jnp.stack([c[0] + co * px - si * py, c[1] + si * px + co * py])


def cross2(ax, ay, bx, by):
    return ax * by - ay * bx


def _sinc(u):
    u2 = u * u
    return 1 - u2 / 6 + u2 * u2 / 120 - u2 * u2 * u2 / 5040  # |u| <= 0.3 here: error < 1e-9


def curvature(params, t, keyframe_steps: np.ndarray, upper: int):
    """Per-block target curvature ``(2, nb, N)`` at step ``t`` (piecewise linear from 0 at t = 0)."""
    K = keyframe_steps.shape[0]
    knots = np.concatenate([[0.0], keyframe_steps.astype(np.float64)])
    tt = jnp.clip(jnp.asarray(t, params.k.dtype), 0.0, float(knots[-1]))
    # hat weights of the K keyframes (the t = 0 knot has value 0)
    w = []
    for k in range(1, K + 1):
        left = (tt - knots[k - 1]) / (knots[k] - knots[k - 1])
        if k < K:
            right = (knots[k + 1] - tt) / (knots[k + 1] - knots[k])
            w.append(jnp.clip(jnp.minimum(left, right), 0.0, 1.0))
        else:
            w.append(jnp.clip(left, 0.0, 1.0))
    w = jnp.stack(w)  # (K,)
    half_kappa = jnp.einsum("k,fhkn->fhn", w, params.kappa)  # (2, 2, N)
    nb = params.l0.shape[1]
    return jnp.concatenate(
        [jnp.repeat(half_kappa[:, :1], upper, axis=1), jnp.repeat(half_kappa[:, 1:], nb - upper, axis=1)], axis=1
    )


def rest_lengths(params, kappa):
    """Simulation-order rest lengths ``(S, N)`` for block curvatures ``kappa`` ``(2, nb, N)``."""
    l0, w = params.l0, params.w
    s = _sinc(kappa * l0 / 2)
    shrink = (1 - kappa * w / 2) * s
    grow = (1 + kappa * w / 2) * s
    diag = jnp.sqrt((w**2 + (1 - kappa**2 * w**2 / 4) * l0**2 * s**2) / (w**2 + l0**2))
    # finger 0 (left) curls towards +x: its +x side is inner; finger 1: its -x side
    side0 = jnp.stack([grow[0], shrink[1]])  # (2, nb, N)
    side1 = jnp.stack([shrink[0], grow[1]])
    nb = l0.shape[1]
    n_rungs = 2 * (nb + 1)
    N = l0.shape[-1]
    factors = jnp.concatenate(
        [jnp.ones((n_rungs, N), l0.dtype), side0.reshape(-1, N), side1.reshape(-1, N),
         diag.reshape(-1, N), diag.reshape(-1, N)], axis=0
    )
    return params.rest * factors


def rung_rows(ladder: Ladder, a):
    """``(P, ...)`` particle-major -> ``(2 fingers, nb + 1 rungs, 2 sides, ...)``."""
    return a.reshape((2, ladder.nb + 1, 2) + a.shape[1:])


def onto_rungs(a, near: bool):
    """Per-block ``(2, nb, ...)`` onto the rungs ``(2, nb + 1, ...)``: onto each block's
    rung nearer the mount (``near``: rung ``b`` of block ``b``) or farther from it (``b + 1``)."""
    pad = [(0, 0)] * a.ndim
    pad[1] = (0, 1) if near else (1, 0)
    return jnp.pad(a, pad)
