"""Algorithm 1's Resample step: the temperature schedule and the resampling probabilities of a
region's particles (Vaish & Brock, RA-L 2026)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["temperature", "resampling_probabilities"]


def temperature(i, iters, kappa):
    """``tau_i = 1 / (1 + kappa * i / iters)`` (Algorithm 1)."""
    return 1.0 / (1.0 + kappa * (i / iters))  # Algorithm 1: tau_t = 1 / (1 + kappa i / iters)


def resampling_probabilities(losses, tau, scaling="raw"):
    """``p_j ∝ exp(-L_j / tau)`` over the last axis (Algorithm 1, Resample).

    Non-finite losses get probability zero; a row with no finite loss is uniform.
    ``scaling="standardize"`` first maps the finite losses of each row to zero
    mean and unit standard deviation. ``scaling`` may also be a (traced) bool:
    True standardises.
    """
    finite = jnp.isfinite(losses)
    standardize = scaling == "standardize" if isinstance(scaling, str) else scaling
    if standardize is not False:
        n = jnp.maximum(finite.sum(-1, keepdims=True), 1)
        mean = jnp.sum(jnp.where(finite, losses, 0.0), -1, keepdims=True) / n
        var = jnp.sum(jnp.where(finite, (losses - mean) ** 2, 0.0), -1, keepdims=True) / n
        losses = jnp.where(standardize, (losses - mean) / jnp.sqrt(var + 1e-12), losses)
    logits = jnp.where(finite, -losses / tau, -jnp.inf)  # Algorithm 1: p_rj ∝ exp(-L_rj / tau)
    any_finite = finite.any(-1, keepdims=True)
    logits = jnp.where(any_finite, logits, 0.0)
    return jax.nn.softmax(logits, axis=-1)
