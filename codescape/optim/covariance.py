"""GC-PFO's covariance of a region's gradients and its bias (Eqs. (3)-(5) of the paper).

``C = G^T G / P`` is never formed: its eigenpairs come from the thin SVD of the
``P x n`` gradient matrix, one LAPACK call per region (:func:`gradient_eigenpairs`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["gradient_eigenpairs", "bias", "pow2_scale", "clip_factor"]


@jax.custom_batching.custom_vmap
def _thin_svd(G):
    """``(s, vt)`` of the thin SVD of one matrix, one LAPACK call per matrix.

    Under ``vmap`` the matrices are decomposed one after another
    (``lax.map``), never as one batched call: XLA:CPU's batched LAPACK kernel
    spreads its matrices over the intra-op thread pool and waits for them, and
    in a program that runs on several host devices every pool thread is already
    busy running a device, so that wait never ends (the deadlock of the
    compiled run loop on two host devices, ``docs/performance.md``). The
    numbers are the same: the batched kernel runs the same routine per matrix.
    """
    _, s, vt = jnp.linalg.svd(G, full_matrices=False)
    return s, vt


@_thin_svd.def_vmap
def _thin_svd_vmap(axis_size, in_batched, G):
    return jax.lax.map(_thin_svd, G), (True, True)


def pow2_scale(m):
    """The power of two at ``m`` (``m / scale`` in [1, 2)); 1 where ``m`` is zero or not finite."""
    _, e = jnp.frexp(m)
    return jnp.where((m > 0) & jnp.isfinite(m), jnp.ldexp(jnp.ones_like(m), e - 1), jnp.ones_like(m))


def gradient_eigenpairs(G):
    """Eigenpairs of ``C = G^T G / P`` (Eqs. (3) and (4)) from the thin SVD of ``G`` (``(P, n)``).

    Returns:
      ``(lam, V)``: ``lam`` of shape ``(k,)`` descending, ``V`` of shape
      ``(n, k)`` (columns), ``k = min(P, n)``; the other ``n - k`` eigenvalues
      of C are zero.
    """
    P = G.shape[0]
    # Eq. (3): C = 1/P sum_j g_j g_j^T = (G / sqrt(P))^T (G / sqrt(P));
    # Eq. (4): C = V Lambda V^T with V = vt^T and Lambda = s^2 (descending)
    s, vt = _thin_svd(G / jnp.sqrt(P))
    return s**2, vt.T


def bias(lam, V, n: int, eps, sqrt: bool = False):
    """``beta = V Lambda~``, ``Lambda~ = Lambda / (tr(Lambda)/n + eps)`` (Eq. (5)).

    Args:
      lam: ``(k,)`` eigenvalues (the zero ones may be omitted: they add nothing
        to the trace).
      V: ``(n, k)`` eigenvectors.
      n: the ambient dimension (the trace is averaged over all n eigenvalues).
      sqrt: ``beta = V Lambda~^(1/2)`` instead (GC-PFO's ``step="sqrt"``): the step
        covariance ``beta beta^T`` is then ``C / mean(lambda)``, not the paper's
        ``V Lambda~^2 V^T``.
    """
    lam_t = lam / (jnp.sum(lam) / n + eps)  # Eq. (5): Lambda~ = Lambda / (tr(Lambda) / n + eps)
    if sqrt:
        lam_t = jnp.sqrt(lam_t)
    return V * lam_t[None, :]  # Eq. (5): beta = V Lambda~


def clip_factor(norm):
    """Per gradient, ``min(1, m / |g|)``, ``m`` the median norm of the region's non-zero
    gradients (``norm``: ``(R, P, 1)``): ``grad_norm="clip"``."""
    nz = norm > 0
    med = jnp.nanmedian(jnp.where(nz, norm, jnp.nan), axis=1, keepdims=True)  # (R, 1, 1)
    med = jnp.where(jnp.isfinite(med), med, 0.0)
    return jnp.where(nz & (norm > med), med / jnp.where(nz, norm, 1.0), 1.0)
