"""The buckling constraint of the PBD engine (:func:`codescape.physics.pbd.project_buckling`):
each block triangle's minimum-area correction, with a hand-written tangent rule."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .ladder import cross2

__all__ = ["block_corrections", "triangle_correction"]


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


def _triangle_gradients(s, x1, y1, x2, y2, x3, y3):
    """``s`` x the gradient of the signed area with respect to each vertex (linear in the
    coordinates, so the same function maps tangents)."""
    return ((0.5 * (y2 - y3) * s, 0.5 * (x3 - x2) * s), (0.5 * (y3 - y1) * s, 0.5 * (x1 - x3) * s),
            (0.5 * (y1 - y2) * s, 0.5 * (x2 - x1) * s))


def _triangle_primal(ws, s, fl, x1, y1, x2, y2, x3, y3):
    gs = _triangle_gradients(s, x1, y1, x2, y2, x3, y3)
    C = s * 0.5 * cross2(x2 - x1, y2 - y1, x3 - x1, y3 - y1) - fl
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
