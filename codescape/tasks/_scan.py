"""Memory-bounded time loops shared by the physics engines."""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

__all__ = ["checkpointed_scan"]


def checkpointed_scan(step: Callable, state, n_steps: int, chunk: int = 2, group: int = 0):
    """Apply ``state = step(state, t)`` for ``t = 0 .. n_steps - 1``.

    Reverse mode stores the state once per chunk of ``chunk`` steps (the chunk is
    unrolled and recomputed under ``jax.checkpoint``). With ``group > 1`` the
    chunks are themselves grouped ``group`` at a time under a second
    checkpoint, so memory falls from ``n_steps / chunk`` stored states to about
    ``n_steps / (chunk * group) + group`` at the cost of one more forward pass.
    """
    chunk = max(1, min(chunk, n_steps))
    n_chunks, rem = divmod(n_steps, chunk)

    def run(s, t0, length):
        for i in range(length):  # unrolled: length is small
            s = step(s, t0 + i)
        return s

    @jax.checkpoint
    def chunk_fn(s, c):
        return run(s, c * chunk, chunk)

    def over_chunks(s, cs):
        return jax.lax.scan(lambda s, c: (chunk_fn(s, c), None), s, cs)[0]

    if group > 1 and n_chunks > group:
        n_groups, crem = divmod(n_chunks, group)

        @jax.checkpoint
        def group_fn(s, g):
            return over_chunks(s, g * group + jnp.arange(group))

        state = jax.lax.scan(lambda s, g: (group_fn(s, g), None), state, jnp.arange(n_groups))[0]
        if crem:
            state = over_chunks(state, n_groups * group + jnp.arange(crem))
    else:
        state = over_chunks(state, jnp.arange(n_chunks))
    if rem:
        state = run(state, n_chunks * chunk, rem)
    return state
