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

__all__ = ["materialise", "materialise_state"]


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
