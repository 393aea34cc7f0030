"""Soft fingers and a rigid ellipse: springs plus position-based dynamics contacts.

The model (paper section "Manipulation"; reference design in
``../shared/spec/manipulation.md``):

* each finger is a ladder of ``nb`` blocks hanging from a fixed mount rung;
  block ``b`` joins rungs ``b`` and ``b + 1`` with two side springs, two
  diagonals and rung ``b + 1`` (rung 0 is the mount, fixed);
* explicit springs ``F = k (l - l_rest) d / l`` (unit particle masses), gravity,
  semi-implicit Euler with velocity damping ``gamma``;
* curvature actuation: a block of length ``l0``, mean width ``w`` and curvature
  ``kappa`` has rest lengths of its exact circular-sector shape: sides
  ``l0 (1 -+ kappa w / 2) sinc(kappa l0 / 2)`` (inner side shorter; the spec's
  arc lengths ``l0 (1 -+ kappa w / 2)`` differ by under 0.1% in range) and
  diagonals ``sqrt(w^2 + (1 - kappa^2 w^2 / 4) l0^2 sinc^2(kappa l0 / 2))``
  (the diagonals follow the curl, or they resist it); ``kappa > 0`` curls a
  finger towards the object (the centre line x = 0);
* after the explicit step, one PBD pass projects the predicted positions:
  finger particles out of the ellipse (approximate signed distance, exact on
  the boundary; correction shared by inverse mass and inverse inertia, the
  object's share divided by its number of active contacts, Coulomb-like
  friction capped at ``mu`` x penetration), out of each other (distal blocks
  only), above the ground and inside the walls (with friction); the ellipse
  above the ground and inside the walls (rigid contact at its support point,
  with friction); then ``buckling_passes`` Jacobi passes keep the signed area
  of each block's two triangles above ``buckling`` x its rest area;
  velocities are ``(x_new - x_old) / dt``.

Layout: batch trailing (``(n_particles, 2, N)``) with ``N`` = designs x
environments.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["Ladder", "PBDConfig", "Scene", "ObjectState", "PBDState", "ellipse_sdf", "support_point", "step", "torque_at"]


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

    def distal(self, n_blocks: int) -> np.ndarray:
        """Particles of each finger's lowest ``n_blocks`` blocks: ``(2, m)``."""
        rungs = range(max(self.nb + 1 - n_blocks - 1, 1), self.nb + 1)
        return np.array([[self.pid(f, r, s) for r in rungs for s in (0, 1)] for f in range(2)])


def rot(theta):
    c, s = jnp.cos(theta), jnp.sin(theta)
    return c, s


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
    co, si = rot(theta)
    dx, dy = p[..., 0, :] - c[0], p[..., 1, :] - c[1]
    qx, qy = co * dx + si * dy, -si * dx + co * dy
    ux, uy = qx / a, qy / b
    rho = jnp.sqrt(ux**2 + uy**2 + 1e-12)
    gx, gy = qx / a**2, qy / b**2
    gn = jnp.sqrt(gx**2 + gy**2 + 1e-12)
    d = (rho - 1.0) * rho / gn
    nx_l, ny_l = gx / gn, gy / gn
    n = jnp.stack([co * nx_l - si * ny_l, si * nx_l + co * ny_l], axis=-2)
    return d, n


def support_point(c, theta, a, b, dx, dy):
    """The ellipse's extreme point in world direction ``(dx, dy)`` (unit), ``(2, N)``."""
    co, si = rot(theta)
    lx, ly = co * dx + si * dy, -si * dx + co * dy  # direction in the ellipse frame
    ex, ey = a * lx, b * ly
    norm = jnp.sqrt(ex**2 + ey**2 + 1e-12)
    px, py = a * ex / norm, b * ey / norm  # A (A d) / |A d|
    return jnp.stack([c[0] + co * px - si * py, c[1] + si * px + co * py])


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ObjectState:
    """Rigid ellipse: centre ``c`` (2, N), angle ``theta`` (N, unwrapped), velocities."""

    c: jax.Array
    theta: jax.Array
    v: jax.Array
    omega: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PBDState:
    """Fingers ``x``, ``v``: ``(n_particles, 2, N)``; the object."""

    x: jax.Array
    v: jax.Array
    obj: ObjectState


def cross2(ax, ay, bx, by):
    return ax * by - ay * bx


@dataclass(frozen=True)
class PBDConfig:
    """Static physics settings (units: the nominal block width = 1; seconds).

    Attributes:
      dt, damping, gravity: integration (gravity 2.0 units/s^2: at 9.81 the
        fingers' curl falls short, spec).
      radius: particle contact radius.
      friction: Coulomb-like coefficient (tangential correction <= mu x penetration).
      buckling: minimum block-triangle area as a fraction of its rest area.
      buckling_passes: Jacobi passes of the buckling projection (one is not strict).
      wall: side walls at x = +-wall.
      distal_blocks: blocks per finger tested for finger-finger contact.
      object_mass: ellipse mass (inertia M (a^2 + b^2) / 4).
    """

    dt: float = 0.004
    damping: float = 0.98
    gravity: float = -2.0
    radius: float = 0.05
    friction: float = 0.8
    buckling: float = 0.2
    buckling_passes: int = 2
    wall: float = 6.5
    distal_blocks: int = 4
    object_mass: float = 20.0


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Scene:
    """Per-sample (trailing axis N) parameters of one simulation.

    Attributes:
      k: ``(S, N)`` stiffness, simulation order.
      rest: ``(S, N)`` straight rest lengths, simulation order.
      l0, w: ``(2, nb, N)`` block lengths and mean widths.
      kappa: ``(2, 2, K, N)`` keyframe curvatures (finger, half, keyframe).
      a, b: ``(N,)`` ellipse semi-axes.
      torque: ``(n_seg, N)`` torque of each 100-step segment after ``torque_start``.
      rest_area: ``(4 nb, N)`` signed rest areas of the block triangles.
    """

    k: jax.Array
    rest: jax.Array
    l0: jax.Array
    w: jax.Array
    kappa: jax.Array
    a: jax.Array
    b: jax.Array
    torque: jax.Array
    rest_area: jax.Array


def _sinc(u):
    u2 = u * u
    return 1 - u2 / 6 + u2 * u2 / 120 - u2 * u2 * u2 / 5040  # |u| <= 0.3 here: error < 1e-9


def curvature(scene: Scene, t, keyframe_steps: np.ndarray, upper: int):
    """Per-block target curvature ``(2, nb, N)`` at step ``t`` (piecewise linear from 0 at t = 0)."""
    K = keyframe_steps.shape[0]
    knots = np.concatenate([[0.0], keyframe_steps.astype(np.float64)])
    tt = jnp.clip(jnp.asarray(t, scene.k.dtype), 0.0, float(knots[-1]))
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
    half_kappa = jnp.einsum("k,fhkn->fhn", w, scene.kappa)  # (2, 2, N)
    nb = scene.l0.shape[1]
    return jnp.concatenate(
        [jnp.repeat(half_kappa[:, :1], upper, axis=1), jnp.repeat(half_kappa[:, 1:], nb - upper, axis=1)], axis=1
    )


def rest_lengths(scene: Scene, kappa):
    """Simulation-order rest lengths ``(S, N)`` for block curvatures ``kappa`` ``(2, nb, N)``."""
    l0, w = scene.l0, scene.w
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
    return scene.rest * factors


def torque_at(table, t, start: int, every: int):
    """Torque ``(N,)`` on the object at step ``t``: zero before ``start``, then the
    row of ``table`` ``(n_seg, N)`` for the current ``every``-step segment (the last held)."""
    seg = jnp.clip((jnp.asarray(t) - start) // every, 0, table.shape[0] - 1)
    return jnp.where(jnp.asarray(t) >= start, jax.lax.dynamic_index_in_dim(table, seg, keepdims=False), 0.0)


def step(ladder: Ladder, cfg: PBDConfig, scene: Scene, state: PBDState, t, *, keyframe_steps, upper,
         torque_start, torque_every) -> PBDState:
    """One explicit step plus one PBD projection; ``t`` is the integer step index."""
    dt, r = cfg.dt, cfg.radius
    x, v, o = state.x, state.v, state.obj
    dtype = x.dtype
    a_idx, b_idx = ladder.sim_endpoints()
    fixed = jnp.asarray(ladder.fixed())[:, None, None]
    free = (~fixed).astype(dtype)

    # ---- explicit springs, gravity, damping
    kappa = curvature(scene, t, keyframe_steps, upper)
    target = rest_lengths(scene, kappa)
    ends = x[np.concatenate([a_idx, b_idx])]
    S = a_idx.shape[0]
    d = ends[:S] - ends[S:]
    length = jnp.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2) + 1e-6
    f = scene.k * (length - target) / length
    force = f[:, None, :] * d
    node_f = jax.ops.segment_sum(jnp.concatenate([-force, force]), np.concatenate([a_idx, b_idx]),
                                 num_segments=ladder.n_particles)
    g = jnp.asarray([0.0, cfg.gravity], dtype)[None, :, None]
    v_new = (cfg.damping * v + dt * (g + node_f)) * free
    p = x + dt * v_new

    # ---- object prediction
    M = cfg.object_mass
    inertia = M * (scene.a**2 + scene.b**2) / 4
    tau = torque_at(scene.torque, t, torque_start, torque_every)
    ov = cfg.damping * o.v + dt * jnp.asarray([0.0, cfg.gravity], dtype)[:, None]
    oom = cfg.damping * o.omega + dt * tau / inertia
    c = o.c + dt * ov
    th = o.theta + dt * oom

    # ---- particles vs the ellipse (Jacobi, object share averaged over contacts)
    dist, n = ellipse_sdf(p, c, th, scene.a, scene.b)  # (P, N), (P, 2, N)
    pen = jnp.maximum(r - dist, 0.0) * (1 - fixed[:, 0, 0].astype(dtype))[:, None]
    active = pen > 0
    cp = p - dist[:, None, :] * n  # contact point on the surface
    rx, ry = cp[:, 0] - c[0], cp[:, 1] - c[1]
    rn = cross2(rx, ry, n[:, 0], n[:, 1])
    w_obj = 1.0 / M + rn**2 / inertia
    lam = pen / (1.0 + w_obj)
    # friction: tangential motion of the particle relative to the surface point
    rel = (p - x) - ((c - o.c)[None] + (th - o.theta)[None, None] * jnp.stack([-ry, rx], axis=1))
    reln = jnp.sum(rel * n, axis=1)
    tang = rel - reln[:, None] * n
    tnorm = jnp.sqrt(jnp.sum(tang**2, axis=1) + 1e-12)
    tdir = tang / tnorm[:, None]
    rt = cross2(rx, ry, tdir[:, 0], tdir[:, 1])
    w_obj_t = 1.0 / M + rt**2 / inertia
    lam_t = jnp.where(active, jnp.minimum(tnorm, cfg.friction * pen) / (1.0 + w_obj_t), 0.0)
    p = p + lam[:, None] * n - lam_t[:, None] * tdir
    count = jnp.maximum(jnp.sum(active, axis=0), 1).astype(dtype)
    dc = (-jnp.sum(lam[:, None] * n, axis=0) + jnp.sum(lam_t[:, None] * tdir, axis=0)) / M / count
    dth = (-jnp.sum(lam * rn, axis=0) + jnp.sum(lam_t * rt, axis=0)) / inertia / count
    c, th = c + dc, th + dth

    # ---- finger-finger (distal particles only)
    dist_idx = ladder.distal(cfg.distal_blocks)
    i_idx = np.repeat(dist_idx[0], dist_idx.shape[1])
    j_idx = np.tile(dist_idx[1], dist_idx.shape[1])
    dd = p[i_idx] - p[j_idx]
    dl = jnp.sqrt(jnp.sum(dd**2, axis=1) + 1e-12)
    ppen = jnp.maximum(2 * r - dl, 0.0)
    corr = (0.5 * ppen / dl)[:, None, :] * dd
    p = p + jax.ops.segment_sum(jnp.concatenate([corr, -corr]), np.concatenate([i_idx, j_idx]),
                                num_segments=ladder.n_particles)

    # ---- particles vs ground and walls (with ground friction)
    below = jnp.maximum(r - p[:, 1], 0.0)
    dxg = p[:, 0] - x[:, 0]
    fr = jnp.where(below > 0, jnp.clip(dxg, -cfg.friction * below, cfg.friction * below), 0.0)
    px = jnp.clip(p[:, 0] - fr, -cfg.wall + r, cfg.wall - r)
    py = p[:, 1] + below
    p = jnp.stack([px, py], axis=1)
    p = jnp.where(fixed, x, p)

    # ---- the ellipse vs ground and walls (rigid contact at its support point)
    for dx_, dy_, lim in ((0.0, -1.0, 0.0), (1.0, 0.0, cfg.wall), (-1.0, 0.0, cfg.wall)):
        s = support_point(c, th, scene.a, scene.b, dx_, dy_)
        depth = jnp.maximum(s[0] * dx_ + s[1] * dy_ - lim, 0.0)  # beyond the plane
        nx, ny = -dx_, -dy_  # push back
        rx, ry = s[0] - c[0], s[1] - c[1]
        rn = cross2(rx, ry, nx, ny)
        w_o = 1.0 / M + rn**2 / inertia
        lam = depth / w_o
        # friction along the plane
        tx, ty = -ny, nx
        mot = (c[0] - o.c[0] - (th - o.theta) * ry) * tx + (c[1] - o.c[1] + (th - o.theta) * rx) * ty
        rt = cross2(rx, ry, tx, ty)
        w_t = 1.0 / M + rt**2 / inertia
        lam_t = jnp.where(depth > 0, jnp.clip(mot, -cfg.friction * depth, cfg.friction * depth) / w_t, 0.0)
        c = c + jnp.stack([lam * nx - lam_t * tx, lam * ny - lam_t * ty]) / M
        th = th + (lam * rn - lam_t * rt) / inertia

    # ---- buckling: keep each block triangle's signed area above a fraction of its rest area
    tri = ladder.triangles()
    A0 = scene.rest_area  # (n_tri, N), signed
    sgn = jnp.sign(A0)
    w_tri = free[tri[:, 0]][:, 0], free[tri[:, 1]][:, 0], free[tri[:, 2]][:, 0]
    for _ in range(cfg.buckling_passes):
        p1, p2, p3 = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
        area = 0.5 * cross2(p2[:, 0] - p1[:, 0], p2[:, 1] - p1[:, 1], p3[:, 0] - p1[:, 0], p3[:, 1] - p1[:, 1])
        C = sgn * area - cfg.buckling * jnp.abs(A0)
        g1 = 0.5 * jnp.stack([p2[:, 1] - p3[:, 1], p3[:, 0] - p2[:, 0]], axis=1) * sgn[:, None]
        g2 = 0.5 * jnp.stack([p3[:, 1] - p1[:, 1], p1[:, 0] - p3[:, 0]], axis=1) * sgn[:, None]
        g3 = 0.5 * jnp.stack([p1[:, 1] - p2[:, 1], p2[:, 0] - p1[:, 0]], axis=1) * sgn[:, None]
        denom = sum(w * jnp.sum(gi**2, axis=1) for w, gi in zip(w_tri, (g1, g2, g3))) + 1e-12
        lam = jnp.where(C < 0, -C / denom, 0.0)
        corr = jnp.concatenate([(w * lam)[:, None] * gi for w, gi in zip(w_tri, (g1, g2, g3))])
        p = p + jax.ops.segment_sum(corr, tri.T.reshape(-1), num_segments=ladder.n_particles)

    v_out = (p - x) / dt
    obj = ObjectState(c=c, theta=th, v=(c - o.c) / dt, omega=(th - o.theta) / dt)
    return PBDState(x=p, v=v_out, obj=obj)
