"""The time loops every engine shares: a memory-bounded ``simulate`` and a ``trajectory``.

Both take ``step(state, t) -> state`` (an engine's ``step`` with its model,
config and parameters bound) and the integer step index ``t = 0 .. n_steps - 1``.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

from .xla import materialise_state

__all__ = ["simulate", "trajectory"]


def simulate(step: Callable, state, n_steps: int, chunk: int = 2, group: int = 0, materialise: bool = True):
    """Apply ``state = step(state, t)`` for ``t = 0 .. n_steps - 1``; return the final state.

    Reverse mode stores the state once per chunk of ``chunk`` steps (the chunk is
    unrolled and recomputed under ``jax.checkpoint``). With ``group > 1`` the
    chunks are themselves grouped ``group`` at a time under a second
    checkpoint, so memory falls from ``n_steps / chunk`` stored states to about
    ``n_steps / (chunk * group) + group`` at the cost of one more forward pass.
    ``materialise`` copies the state each chunk starts from into buffers of its
    own (:func:`codescape.physics.xla.materialise_state`; the same numbers).
    """
    chunk = max(1, min(chunk, n_steps))
    n_chunks, rem = divmod(n_steps, chunk)

    def run(s, t0, length):
        for i in range(length):  # unrolled: length is small
            s = step(s, t0 + i)
        return s

    @jax.checkpoint
    def chunk_fn(s, c):
        # recomputed in reverse mode from the stored state: copied first, so that the
        # slice of the stored states is not fused into the step (codescape.physics.xla)
        return run(materialise_state(s) if materialise else s, c * chunk, chunk)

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


def trajectory(step: Callable, state, n_steps: int, every: int = 1):
    """The states at steps ``0, every, 2 every, ...`` and always at ``n_steps``.

    For rendering and analysis (forward only, no checkpointing).

    Returns:
      ``(frames, times, final)``: ``frames`` is the state pytree with a leading
      frame axis (the initial state first), ``times`` the ``(n_frames,)`` step
      index of each frame, ``final`` the state after ``n_steps`` steps.
    """
    every = max(1, min(int(every), max(n_steps, 1)))
    n_full, rem = divmod(n_steps, every)

    def advance(s, t0, length):
        return jax.lax.fori_loop(0, length, lambda i, s: step(s, t0 + i), s) if length > 1 else step(s, t0)

    def body(s, f):
        s = advance(s, f * every, every)
        return s, s

    final, frames = jax.lax.scan(body, state, jnp.arange(n_full))
    stack = [jax.tree_util.tree_map(lambda a: a[None], state), frames]
    times = [0] + [(f + 1) * every for f in range(n_full)]
    if rem:
        final = advance(final, n_full * every, rem)
        stack.append(jax.tree_util.tree_map(lambda a: a[None], final))
        times.append(n_steps)
    frames = jax.tree_util.tree_map(lambda *a: jnp.concatenate(a, axis=0), *stack)
    return frames, jnp.asarray(times), final
