"""The buckling constraint of the PBD engine (:func:`codescape.physics.pbd.project_buckling`):
each block triangle's minimum-area correction, with a hand-written tangent rule."""

from __future__ import annotations

import jax
import jax.numpy as jnp

import numpy as np

from .ladder import Ladder, cross2, onto_rungs, rung_rows
from .xla import materialise

__all__ = ["block_corrections", "block_slack", "block_vertices", "buckling_setup", "passes", "triangle_correction"]


def block_corrections(w_near, w_far, sgn, floor, Ln, Lf, Rn, Rf):
    """Both triangles' corrections of each block, ``[(a1, a2, a3), (b1, b2, b3)]``, each
    an ``(x, y)`` pair of ``(2, nb, N)``: triangle (``L_b``, ``R_b``, ``L_b+1``), then
    (``R_b``, ``R_b+1``, ``L_b+1``); the vertices are ``(x, y)`` pairs too; ``w_near``,
    ``w_far``: inverse masses of the rungs."""
    corr = []
    for j, verts in enumerate(((Ln, Rn, Lf), (Rn, Rf, Lf))):
        ws = (w_near, w_near, w_far) if j == 0 else (w_near, w_far, w_far)
        out = triangle_correction(ws, sgn[:, :, j], floor[:, :, j], *(c for v in verts for c in v))
        corr.append([out[0:2], out[2:4], out[4:6]])
    return corr


def block_slack(sgn, floor, Ln, Lf, Rn, Rf):
    """``C = s A - floor`` of both triangles of each block, ``(2, nb, 2, N)`` (as
    :func:`block_corrections` takes them; a triangle is corrected where ``C < 0``)."""
    return jnp.stack([_slack(sgn[:, :, j], floor[:, :, j], *(c for v in verts for c in v))
                      for j, verts in enumerate(((Ln, Rn, Lf), (Rn, Rf, Lf)))], axis=2)


def _slack(s, fl, x1, y1, x2, y2, x3, y3):
    return s * 0.5 * cross2(x2 - x1, y2 - y1, x3 - x1, y3 - y1) - fl


def _triangle_gradients(s, x1, y1, x2, y2, x3, y3):
    """``s`` x the gradient of the signed area with respect to each vertex (linear in the
    coordinates, so the same function maps tangents)."""
    return ((0.5 * (y2 - y3) * s, 0.5 * (x3 - x2) * s), (0.5 * (y3 - y1) * s, 0.5 * (x1 - x3) * s),
            (0.5 * (y1 - y2) * s, 0.5 * (x2 - x1) * s))


def _triangle_primal(ws, s, fl, x1, y1, x2, y2, x3, y3):
    gs = _triangle_gradients(s, x1, y1, x2, y2, x3, y3)
    C = _slack(s, fl, x1, y1, x2, y2, x3, y3)
    denom = sum(w * (gx**2 + gy**2) for w, (gx, gy) in zip(ws, gs)) + 1e-12
    lam = jnp.where(C < 0, -C / denom, 0.0)
    out = tuple(c for w, (gx, gy) in zip(ws, gs) for c in ((w * lam) * gx, (w * lam) * gy))
    return out, (gs, C, denom, lam)


@jax.custom_jvp
def triangle_correction(ws, s, fl, x1, y1, x2, y2, x3, y3):
    """One triangle's minimum-area correction of its three vertices, ``(dx1, dy1, ..., dy3)``:
    ``C = s A - floor``, ``lambda = -C / sum_i w_i |g_i|^2`` where ``C < 0`` (else 0),
    ``dv_i = w_i lambda g_i`` with ``g_i = s dA/dv_i``; ``s`` is the sign of the rest area
    (no derivative), ``ws`` the three inverse masses (constants).

    The tangent rule is written out: ``dC = sum_k g_k . dv_k - dfloor``,
    ``dD = 2 sum_i w_i g_i . dg_i``, ``dlambda = (-dC - lambda dD) / D`` (where
    ``C < 0``) and ``d(dv_i) = w_i (dlambda g_i + lambda dg_i)``. Reverse mode
    transposes it; it shares ``lambda``'s cotangent among the six outputs where
    differentiating the expressions re-derived it per output (``docs/performance.md``).
    """
    return _triangle_primal(ws, s, fl, x1, y1, x2, y2, x3, y3)[0]


@triangle_correction.defjvp
def triangle_correction_jvp(primals, tangents):
    ws, s, fl, *xy = primals
    _, _, dfl, *dxy = tangents
    out, (gs, C, denom, lam) = _triangle_primal(ws, s, fl, *xy)
    dgs = _triangle_gradients(s, *dxy)
    dC = sum(gx * dxy[2 * k] + gy * dxy[2 * k + 1] for k, (gx, gy) in enumerate(gs)) - dfl
    dD = 2 * sum(w * (gx * dgx + gy * dgy) for w, (gx, gy), (dgx, dgy) in zip(ws, gs, dgs))
    dlam = jnp.where(C < 0, (-dC - lam * dD) / denom, 0.0)
    dout = tuple(c for w, (gx, gy), (dgx, dgy) in zip(ws, gs, dgs)
                 for c in (w * (dlam * gx + lam * dgx), w * (dlam * gy + lam * dgy)))
    return out, dout


def buckling_setup(ladder: Ladder, fraction: float, rest_area, dtype):
    """``(w_near, w_far, sgn, floor)`` of the passes: the rungs' inverse masses ``(1, nb, 1)``
    (the mount rung fixed), the rest areas' signs and ``fraction`` x their sizes,
    ``(2, nb, 2 triangles, N)`` from ``rest_area`` ``(4 nb, N)``."""
    nb = ladder.nb
    free = np.ones(nb + 1)
    free[0] = 0.0  # the mount rung
    w_near, w_far = (jnp.asarray(w, dtype)[None, :, None] for w in (free[:-1], free[1:]))
    A0 = rest_area.reshape((2, nb, 2) + rest_area.shape[1:])  # signed
    return w_near, w_far, jnp.sign(A0), fraction * jnp.abs(A0)


def block_vertices(ladder: Ladder, p):
    """The block vertices ``L_b``, ``L_b+1``, ``R_b``, ``R_b+1`` as ``(x, y)``, each ``(2, nb, N)``."""
    X = rung_rows(ladder, p)
    return [(V[..., 0, :], V[..., 1, :]) for V in (X[:, :-1, 0], X[:, 1:, 0], X[:, :-1, 1], X[:, 1:, 1])]


def passes(ladder: Ladder, n_passes: int, w_near, w_far, sgn, floor, p):
    """``n_passes`` Jacobi passes of every block triangle's correction over ``p`` ``(P, 2, N)``."""
    for _ in range(n_passes):
        rows = block_vertices(ladder, p)
        # per block, in coordinates and materialised (codescape.physics.xla): the shifts onto
        # the rungs then add stored arrays, forward and in reverse mode
        corr = materialise(lambda *a: block_corrections(w_near, w_far, *a), sgn, floor, *rows)
        (a1, a2, a3), (b1, b2, b3) = [[jnp.stack(c, axis=2) for c in tri] for tri in corr]  # (2, nb, 2, N)
        dL = onto_rungs(a1, True) + onto_rungs(a3 + b3, False)
        dR = onto_rungs(a2 + b1, True) + onto_rungs(b2, False)
        p = p + jnp.stack([dL, dR], axis=2).reshape(p.shape)
    return p
