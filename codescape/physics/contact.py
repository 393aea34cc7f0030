"""Contact helpers of the PBD engine (:mod:`codescape.physics.pbd`): the smooth
contact count (mass splitting whose onset is continuous) and the finger-finger
contact, each particle against the other finger's boundary polyline.

``docs/physics-manipulation.md`` gives the account and the measured behaviour.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .ladder import cross2, ellipse_inertia, ellipse_sdf_xy
from .xla import chunk_size, on_chunks

__all__ = ["contact_count", "nearest_vertices", "fingers_near", "project_finger_contacts", "object_increments"]


def contact_count(pen):
    """The smooth number of simultaneous contacts of a body, ``(N,)`` from ``pen`` ``(C, N)``:
    each counts ``pen_i / max_j pen_j`` (at least 1). A contact that starts adds 0,
    so the share of the others does not jump."""
    return jnp.maximum(jnp.sum(pen, axis=0) / (jnp.max(pen, axis=0) + 1e-12), 1.0)


def _smoothstep(z):
    z = jnp.clip(z, 0.0, 1.0)
    return z * z * (3.0 - 2.0 * z)


def _onset(pen, eps):
    """C1 ramp of a penetration: ``pen^2 / (2 eps)`` below ``eps``, ``pen - eps / 2`` beyond."""
    if eps <= 0:
        return jnp.maximum(pen, 0.0)
    pen = jnp.maximum(pen, 0.0)
    return jnp.where(pen < eps, pen * pen / (2 * eps), pen - eps / 2)


def _take(arr, idx):
    """``arr`` ``(L, 2, N)`` at per-sample rows ``idx`` ``(..., N)`` -> ``(..., 2, N)``."""
    lead = idx.shape[:-1]
    flat = idx.reshape(-1, idx.shape[-1])
    out = jax.vmap(lambda a, i: a[i], in_axes=(2, 1), out_axes=2)(arr, flat)  # (M, 2, N)
    return out.reshape(lead + out.shape[1:])


def nearest_vertices(pa, pb, unroll: int = 4):
    """``(A, N)`` index of each particle ``pa`` ``(A, 2, N)`` nearest vertex of ``pb``
    ``(L, 2, N)`` (a running minimum over the vertices, ``unroll`` per loop iteration;
    no gradient flows through the choice)."""
    pa, pb = jax.lax.stop_gradient(pa), jax.lax.stop_gradient(pb)
    best = jnp.full((pa.shape[0], pa.shape[-1]), jnp.inf, pa.dtype)
    arg = jnp.zeros(best.shape, jnp.int32)

    def body(j, carry):
        best, arg = carry
        q = jax.lax.dynamic_index_in_dim(pb, j, keepdims=False)  # (2, N)
        d = (pa[:, 0] - q[0]) ** 2 + (pa[:, 1] - q[1]) ** 2
        closer = d < best
        return jnp.where(closer, d, best), jnp.where(closer, j, arg)

    # a loop, not unrolled: unrolled over the 2 (nb + 1) vertices it was 44% of the step's
    # program (compile time) and no faster at runtime
    _, arg = jax.lax.fori_loop(0, pb.shape[0], body, (best, arg), unroll=unroll)
    # a reduction is not fused into its consumers: without it XLA:CPU recomputed
    # the running minimum inside every gather that uses the index (4x slower)
    return jnp.max(jnp.stack([arg, jnp.zeros_like(arg)]), axis=0)


def _against_surface(cfg, pa, xa, wa, qb, xb, wb_loop, near):
    """Particles ``pa`` ``(A, 2, N)`` of one finger (old positions ``xa``, inverse
    masses ``wa`` ``(A, 1)``) against the other's boundary loop: positions ``qb``,
    ``xb`` ``(L, 2, N)`` in loop order, inverse masses ``wb_loop`` ``(L,)``.

    ``near`` ``(A, N)``: each particle's nearest loop vertex; the two segments
    that meet there are its candidates. Returns the corrections of ``pa``
    ``(A, 2, N)``, those of the loop vertices ``near - 1``, ``near``, ``near + 1``
    ``(3, A, 2, N)`` and those vertices ``(3, A, N)``.
    """
    L = qb.shape[0]
    r, dt = cfg.radius, cfg.dt
    alpha = cfg.contact_compliance / dt**2
    idx = jnp.stack([(near - 1) % L, near, (near + 1) % L])  # (3, A, N)
    V, VX = _take(qb, idx), _take(xb, idx)  # (3, A, 2, N)
    VW = jnp.asarray(wb_loop, pa.dtype)[idx]  # (3, A, N)
    hw = cfg.contact_window
    terms = []
    for k in (0, 1):  # segment (near - 1, near), then (near, near + 1)
        a, b = V[k], V[k + 1]
        t = b - a
        length = jnp.sqrt(jnp.sum(t**2, axis=1) + 1e-12)
        that = t / length[:, None]
        nout = jnp.stack([that[:, 1], -that[:, 0]], axis=1)
        rel = pa - a
        along = jnp.sum(rel * that, axis=1)  # distance along the segment from a
        sd = jnp.sum(rel * nout, axis=1)
        window = (_smoothstep((along + hw) / (2 * hw)) * _smoothstep((length - along + hw) / (2 * hw))
                  if hw > 0 else ((along >= 0) & (along <= length)).astype(pa.dtype))
        depth = _onset(r - sd, cfg.contact_onset) * window * (sd > -cfg.contact_depth)
        terms.append((depth, jnp.clip(along / length, 0.0, 1.0), that, nout, k))
    s = contact_count(jnp.stack([tm[0] for tm in terms]))  # (A, N): the particle's two candidates
    dp = jnp.zeros_like(pa)
    dv = [0.0, 0.0, 0.0]
    for depth, u, that, nout, k in terms:
        w_a, w_b = VW[k], VW[k + 1]
        denom = jnp.maximum(wa * s + (1 - u) ** 2 * w_a + u**2 * w_b + alpha, 1e-12)
        lam = depth / denom
        # friction: the particle's motion relative to the surface point under it, along the segment
        moved = (pa - xa) - ((1 - u)[:, None] * (V[k] - VX[k]) + u[:, None] * (V[k + 1] - VX[k + 1]))
        cap = cfg.friction * depth
        lam_t = jnp.clip(jnp.sum(moved * that, axis=1), -cap, cap) / denom
        imp = lam[:, None] * nout - lam_t[:, None] * that  # on the particle (unit masses)
        dp = dp + wa[:, None] * imp
        dv[k] = dv[k] - (w_a * (1 - u))[:, None] * imp
        dv[k + 1] = dv[k + 1] - (w_b * u)[:, None] * imp
    return dp, jnp.stack(dv), idx


def fingers_near(cfg, p, half: int):
    """``(N,)`` True where a sample's fingers come within ``radius + contact_window``
    (+ 1e-3) of a vertical line between them: only those samples get finger-finger
    corrections, a rule per sample that does not depend on the rest of the batch."""
    gap = jnp.min(p[half:, 0], axis=0) - jnp.max(p[:half, 0], axis=0)
    return gap < cfg.radius + cfg.contact_window + 1e-3


def project_finger_contacts(model, cfg, state, p):
    """Each finger's particles against the other finger's boundary polyline (Jacobi).

    A particle's candidates are the two boundary segments at its nearest
    vertex of the other finger's loop (:meth:`~codescape.physics.ladder.Ladder.boundary`).
    Per candidate: signed distance along the segment's outward normal (it
    never flips: the loop's orientation is kept by the buckling constraint),
    a smooth window that hands over between neighbouring segments, a C1
    onset, XPBD compliance, mass splitting on the particle's side, friction
    capped at ``friction x depth``; the correction is equal and opposite,
    shared by the segment's two ends in proportion ``1 - u``, ``u``. Only
    particles of rungs ``model.contact_from`` on are tested (the rest cannot
    reach the other finger), and only samples whose fingers are near
    (:func:`fingers_near`) are corrected.

    The work follows the near samples, with the same result per sample in
    every case: they are gathered (near ones first) and corrected in chunks
    of ``ceil(contact_compact x N)`` samples of the device's batch ``N``, one
    chunk per iteration of a ``scan`` whose empty chunks are skipped (``cond``);
    with none near the scan is skipped too, and with all near it costs the
    whole pass. ``contact_compact = 0``: one chunk of the whole batch.
    Returns the corrected ``p``.
    """
    if cfg.finger_contact == "none":
        return p
    lad = model.ladder
    near = fingers_near(cfg, p, lad.n_particles // 2)
    K = chunk_size(cfg.contact_compact, p.shape[-1])
    # with none near (most steps of most batches) not even the ordering and the gathers run
    return on_chunks(near, K, lambda pa, xa: (_finger_corrections(model, cfg, xa, pa),), (p,), (state.x,))[0]


def _finger_corrections(model, cfg, x_old, p):
    lad = model.ladder
    loops = lad.boundary()  # (2, L)
    w = (~lad.fixed()).astype(np.float64)
    first = 2 * model.contact_from  # testers: rungs contact_from .. nb of a finger, a contiguous block
    per = 2 * (lad.nb + 1)
    own, others, ids = [], [], []
    for f in (0, 1):
        o = 1 - f
        sl = slice(f * per + first, (f + 1) * per)
        pa, xa = p[sl], x_old[sl]
        wa = jnp.asarray(w[sl], p.dtype)[:, None]
        qb, xb = p[loops[o]], x_old[loops[o]]
        near = nearest_vertices(pa, qb)
        dpa, dv, idx = _against_surface(cfg, pa, xa, wa, qb, xb, w[loops[o]], near)
        own.append(jnp.concatenate([jnp.zeros((first,) + p.shape[1:], p.dtype), dpa]))
        others.append(dv.reshape((-1,) + dv.shape[2:]))
        ids.append(jnp.asarray(loops[o])[idx].reshape(-1, idx.shape[-1]))
    delta = jnp.concatenate(own)  # the testers' own corrections, in particle order
    dv, pid = jnp.concatenate(others), jnp.concatenate(ids)  # (M, 2, N), (M, N)
    # the other finger's shares: one per-sample scatter-add
    react = jax.vmap(lambda u, i: jnp.zeros((lad.n_particles, 2), u.dtype).at[i].add(u), in_axes=(2, 1),
                     out_axes=2)(dv, pid)
    return delta + react


def object_increments(cfg, free, p, c, th, x, oc, oth, a, b):
    """``(dp, dc, dth)`` of :func:`codescape.physics.pbd.project_object_contacts`: particles
    ``p`` (old positions ``x``) against the ellipse at ``c``, ``th`` (old centre ``oc``,
    angle ``oth``; semi-axes ``a``, ``b``); ``free`` ``(P, 1)`` is 0 for the mount rungs."""
    r, M = cfg.radius, cfg.object_mass
    inertia = ellipse_inertia(M, a, b)
    # in coordinates: a (P, 2, N) broadcast or sum over the axis of 2 becomes a
    # reduction in reverse mode, and XLA:CPU's library fusions of those were slow
    px, py = p[:, 0], p[:, 1]
    dist, nx, ny = ellipse_sdf_xy(px, py, c, th, a, b)  # (P, N) each
    pen = jnp.maximum(r - dist, 0.0) * free.astype(p.dtype)
    s = contact_count(pen)
    rx, ry = px - c[0], py - c[1]  # the lever to the particle: both impulses act there
    rn = cross2(rx, ry, nx, ny)
    lam = pen / (1.0 + s * (1.0 / M + rn**2 / inertia))
    # friction: tangential motion of the particle relative to the object's point under it
    dth = th - oth
    relx = (px - x[:, 0]) - ((c[0] - oc[0]) - dth * ry)
    rely = (py - x[:, 1]) - ((c[1] - oc[1]) + dth * rx)
    reln = relx * nx + rely * ny
    tx, ty = relx - reln * nx, rely - reln * ny
    tnorm = jnp.sqrt(tx**2 + ty**2 + 1e-12)
    tdx, tdy = tx / tnorm, ty / tnorm
    rt = cross2(rx, ry, tdx, tdy)
    lam_t = jnp.minimum(tnorm, cfg.friction * pen) / (1.0 + s * (1.0 / M + rt**2 / inertia))
    ix, iy = lam * nx - lam_t * tdx, lam * ny - lam_t * tdy  # (P, N) each, on the particles
    dc = -jnp.stack([jnp.sum(ix, axis=0), jnp.sum(iy, axis=0)]) / M
    dtheta = -jnp.sum(lam * rn - lam_t * rt, axis=0) / inertia
    return jnp.stack([ix, iy], axis=1), dc, dtheta
