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

__all__ = ["materialise"]


def materialise(fn, *args):
    """``fn(*args)``, computed in a program of its own whose outputs are materialised.

    Both branches of the ``cond`` are ``fn``; the predicate only has to depend on
    the data, so that XLA cannot resolve it at compile time.
    """
    leaf = jax.tree_util.tree_leaves(args)[0]
    return jax.lax.cond(jnp.all(leaf == leaf), fn, fn, *args)
