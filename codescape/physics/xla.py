"""Steering XLA:CPU's fusion where it costs the engines time.

XLA fuses an elementwise producer into each of its consumers and evaluates it
per element of the consumer. Two patterns of the PBD engine suffer from it:

- a transcendental of a per-sample ``(N,)`` value (``sin``, ``cos`` of the
  object's angle) read by a ``(P, N)`` consumer is evaluated ``P`` times over,
  in every such fusion (``sin`` is scalar code on XLA:CPU, about 4 ns each);
- a large per-block expression whose result is padded onto the rungs (and, in
  reverse mode, the transposes of the shifted slices, which are pads too) is
  evaluated inside a fused loop with a bounds test per pad, once per pad branch.

:func:`materialise` cuts such a chain: its result is written to memory once and
its consumers read it. ``optimization_barrier`` does not do this on XLA:CPU
(it is removed before fusion); the output of a ``cond`` is always materialised,
and so is the cotangent a ``cond`` passes back in reverse mode.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["materialise", "materialise_state", "on_chunks", "chunk_size", "unless"]


def materialise(fn, *args):
    """``fn(*args)``, computed in a program of its own whose outputs are materialised.

    Both branches of the ``cond`` are ``fn``; the predicate only has to depend on
    the data, so that XLA cannot resolve it at compile time.
    """
    leaf = jax.tree_util.tree_leaves(args)[0]
    return jax.lax.cond(jnp.all(leaf == leaf), fn, fn, *args)


def materialise_state(state):
    """``state``, copied into buffers of its own (:func:`materialise`).

    For the state a checkpointed chunk of steps starts from. In reverse mode the
    chunk is recomputed from its stored input, which the transposed scan reads
    out of the stacked residuals with a ``dynamic-slice``; XLA:CPU fused that
    slice into every consumer of the state, whose loops then ran as scalar code
    (one fusion of the spring forces: 473 us against 94 us with the state
    copied first). The copy is ``a + 0``: XLA removes an identity branch and
    a ``copy``, not an addition (it makes a ``-0.0`` ``+0.0``, nothing else).
    """
    def copy(s):
        return jax.tree_util.tree_map(lambda a: a + jnp.zeros((), a.dtype) if jnp.issubdtype(a.dtype, jnp.inexact) else a, s)

    return materialise(copy, state)


def on_chunks(mask, chunk: int, fn, carry, extra):
    """Increments ``fn`` adds to the samples where ``mask`` ``(N,)`` is True, computed on
    those samples only, in chunks of ``chunk``; returns the updated ``carry``.

    ``carry`` and ``extra`` are tuples of arrays whose trailing axis is the batch
    ``N``; ``fn(*carry, *extra)``, given them at ``chunk`` samples (trailing axis
    ``chunk``), returns the increments of ``carry`` there. The masked samples are
    gathered (in order) into ``ceil(N / chunk)`` chunks, one per iteration of a
    ``scan`` whose empty chunks are skipped (``cond``); with no sample masked the scan
    is skipped too. The padding of the last chunk (sample 0 again) adds nothing.
    ``fn`` is rematerialised: its residuals are its inputs (one chunk's samples), so
    a skipped chunk costs the reverse pass nothing (zero-filled residuals cost the
    finger-finger pass 50% of a step, ``docs/performance.md``).
    """
    N = mask.shape[-1]
    n = jnp.sum(mask)
    n_chunks = -(-N // chunk)
    fn = jax.checkpoint(fn)

    def one(carry, c, order):
        idx = order[c]
        valid = c * chunk + jnp.arange(chunk) < n
        ins = [jnp.take(a, idx, axis=-1) for a in (*carry, *extra)]
        d = jax.lax.cond(valid[0], fn, lambda *a: tuple(jnp.zeros_like(x) for x in a[:len(carry)]), *ins)
        return tuple(a.at[..., idx].add(jnp.where(valid, di, 0.0)) for a, di in zip(carry, d)), None

    def all_chunks(carry):
        order = jnp.nonzero(mask, size=n_chunks * chunk, fill_value=0)[0].reshape(n_chunks, chunk)
        return jax.lax.scan(lambda cr, c: one(cr, c, order), carry, jnp.arange(n_chunks))[0]

    return jax.lax.cond(n > 0, all_chunks, lambda cr: cr, tuple(carry))


def chunk_size(fraction: float, n: int) -> int:
    """Samples per chunk of :func:`on_chunks`: ``ceil(fraction x n)``; ``fraction = 0``: ``n``."""
    return max(1, int(np.ceil(fraction * n))) if fraction > 0 else n


def unless(active, fn, x):
    """``fn(x)``, or ``x`` itself (where ``fn`` would change nothing) when the predicate
    ``active`` (no gradient flows through it) is False.

    ``fn`` is rematerialised inside the ``cond``: in reverse mode it stores only its
    input, so a skipped step costs neither its residuals nor its linearisation."""
    return jax.lax.cond(jax.lax.stop_gradient(active), jax.checkpoint(fn), lambda x: x, x)
