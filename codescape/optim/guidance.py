"""GC-PFO's options beyond the paper (codescape's own, fields of :class:`~codescape.optim.pfo.GCPFO`),
and the functions of round two's: how far a region trusts its gradients, a covariance it learns
from selection, and momentum per particle.

Each compiles into the program
only when set (on/off is a static choice, the value is read from the state),
so that with every default the program is the literal algorithm's, bit for bit:

* ``step``: ``"literal"`` (default: ``beta = V Lambda~``, step covariance
  ``sigma^2 V Lambda~^2 V^T``) or ``"sqrt"`` (``beta = V Lambda~^(1/2)``, step
  covariance ``sigma^2 C / mean(lambda)``: on average as long as PFO's step).
* ``grad_norm="clip"``: each gradient's norm capped at the median norm of the
  region's non-zero gradients before C is formed (the landscape's "clipped"
  reading): a heavy tail keeps its direction but not its weight.
* ``shrinkage`` ``a`` in [0, 1] (default 0): the step is
  ``sqrt(1 - a) beta eta + sqrt(a) eta'``, covariance ``(1 - a) beta beta^T + a I``
  (with ``step="sqrt"``: ``(1 - a) C / mean(lambda) + a I``).
* ``grad_step`` ``g`` (default 0): each particle also moves along its own
  negative unit gradient by ``g x agreement x sigma sqrt(n)`` (``sigma sqrt(n)``:
  the expected length of PFO's step), ``agreement`` in [0, 1] the length of the
  mean of the region's unit gradients: near 1 where they agree, near
  ``1 / sqrt(P)`` where they point anywhere (a chaotic region). A particle
  without a finite gradient gets no drift.
* ``trust`` (default None: off): a particle's move is at most this long, in
  box units (longer moves are scaled down, their direction kept).
* ``dead``: ``"keep"`` (default) or ``"reseed"``: a dead region (GC-PFO: every
  gradient missing or zero; PFO: no finite loss) restarts from the ``P`` best
  particles of the whole population with PFO's isotropic step; diagnostic
  ``reseeded`` (only then recorded).
* ``chaos_trust`` ``c`` (default 0: off): a region's gradients weigh ``w = agreement^c / tail``
  (:func:`~codescape.optim.guidance.trust_weight`): the step is ``sqrt(w)`` of its gradient
  step and ``sqrt(1 - w)`` isotropic, and the ``grad_step`` and ``momentum`` moves are ``w`` of
  theirs; diagnostic ``trust``.
* ``selection_cov`` ``r`` in (0, 1] (default 0: off): each region keeps a diagonal covariance
  learned from its survivors at rate ``r`` (:func:`~codescape.optim.guidance.selection_covariance`,
  Sep-CMA-ES's rank-mu update) that shapes every isotropic step (PFO's, the ``shrinkage`` share,
  the fallbacks): with ``shrinkage`` ``a``, ``a D + (1 - a) beta beta^T``, Guided ES's mixture.
* ``momentum`` ``m`` (default 0: off): each particle carries Adam moments of its own gradient
  through the resampling and moves ``m`` box units per coordinate at most along them
  (:func:`~codescape.optim.guidance.adam_moments`), so on a smooth landscape the filter descends
  as Adam does.

The functions are pure, of one ``tell``'s arrays, ``(R, P, n)`` for ``R`` regions of ``P``
particles in ``n`` dimensions; ``idx`` ``(R, P)`` is the resampling's choice of survivors.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["unit", "agreement", "drift", "trust_weight", "selection_covariance", "adam_moments", "ADAM_BETAS"]

#: the per-particle Adam's decay rates (``momentum``), optax's defaults
ADAM_BETAS = (0.9, 0.999)


def unit(G):
    """Each gradient divided by its norm (zero gradients stay zero)."""
    norm = jnp.linalg.norm(G, axis=2, keepdims=True)
    return G / jnp.where(norm > 0, norm, 1.0)


def agreement(G):
    """``(R,)``: the length of the mean of each region's unit gradients, in [0, 1]: near 1 where
    they agree, near ``1 / sqrt(P)`` where they point anywhere (a chaotic region), 0 without any."""
    return jnp.linalg.norm(jnp.mean(unit(G), axis=1), axis=1)


def drift(G, idx, hp, n):
    """``grad_step``: the move of each resampled particle along its own negative unit gradient,
    ``grad_step x agreement x sigma sqrt(n)`` long."""
    length = hp["grad_step"] * agreement(G) * hp["sigma"] * jnp.sqrt(jnp.asarray(n, G.dtype))
    return -length[:, None, None] * jnp.take_along_axis(unit(G), idx[..., None], axis=1)


def trust_weight(G, hp):
    """``chaos_trust``: ``(R,)`` the weight of a region's gradients, ``agreement ** chaos_trust`` times
    ``1 / tail`` with ``tail`` the ratio of its largest to its median non-zero gradient norm: it
    falls where the gradients disagree or one dominates (the signs of a chaotic rollout), rises to 1
    where they agree. Costs one pass over the region's gradients (no rollout)."""
    norm = jnp.linalg.norm(G, axis=2)  # (R, P)
    nz = norm > 0
    med = jnp.nanmedian(jnp.where(nz, norm, jnp.nan), axis=1)
    tail = jnp.where(jnp.any(nz, axis=1), jnp.max(norm, axis=1) / jnp.where(med > 0, med, 1.0), jnp.inf)
    return agreement(G) ** hp["chaos_trust"] / jnp.maximum(tail, 1.0)


def selection_covariance(D, X, x_res, sigma, rate):
    """``selection_cov``: each region's diagonal covariance ``D`` ``(R, n)`` (mean 1) after one
    selection: ``(1 - rate) D + rate y^2``, ``y`` the survivors' offsets from the region's evaluated
    mean in units of ``sigma``, averaged over the survivors, then scaled back to mean 1 (``sigma``
    keeps the step's length; ``D`` its shape, as Sep-CMA-ES's rank-mu update does)."""
    y = (x_res - jnp.mean(X, axis=1, keepdims=True)) / sigma
    D = (1 - rate) * D + rate * jnp.mean(y ** 2, axis=1)
    return D / jnp.maximum(jnp.mean(D, axis=1, keepdims=True), 1e-12)


def adam_moments(m, v, count, g, idx):
    """``momentum``: each particle's Adam moments carried to its survivor (resampled with it) and
    updated with the survivor's own gradient ``g`` ``(R, P, n)``; returns ``(m, v, count, move)``,
    ``move`` the bias-corrected ``m / (sqrt(v) + 1e-8)`` (its direction, per coordinate at most 1)."""
    b1, b2 = ADAM_BETAS
    m = jnp.take_along_axis(m, idx[..., None], axis=1)
    v = jnp.take_along_axis(v, idx[..., None], axis=1)
    count = jnp.take_along_axis(count, idx, axis=1) + 1
    m = b1 * m + (1 - b1) * g
    v = b2 * v + (1 - b2) * g ** 2
    t = count[..., None].astype(g.dtype)
    move = (m / (1 - b1 ** t)) / (jnp.sqrt(v / (1 - b2 ** t)) + 1e-8)
    return m, v, count, move
