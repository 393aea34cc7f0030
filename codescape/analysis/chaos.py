"""How chaotic a region is: a finite-time Lyapunov exponent of the rollout.

At a design ``x``, for ``k`` random unit directions ``u`` of the normalised box,
forward mode (``jax.jvp``) gives the tangent ``delta(t) = dS(t)/dx u`` of the
simulated state ``S(t)`` (:meth:`~codescape.tasks.Task.state_trajectory`) at every
frame of the rollout. The exponent of ``u`` is the least-squares slope of
``ln |delta(t)|`` over the frames where the tangent is non-zero, per second of
simulated time; the region's ``ftle`` is their mean, ``ftle_max`` their largest.
Where it is well above zero, a design perturbation grows exponentially along the
rollout, and so does the gradient: gradients there are long, heavy-tailed and a
poor guide (the landscape reads it beside ED and the gradient-norm tail). A
tangent that stops being finite (a diverged rollout) gives NaN.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["ftle", "CHAOS_COLUMNS"]

CHAOS_COLUMNS = ["ftle", "ftle_max"]

_PROGRAMS: dict = {}


def _program(task, every: int, k: int):
    key = (id(task), every, k)
    if key not in _PROGRAMS:
        def fn(x, U):
            def norms(u):
                _, dS = jax.jvp(lambda y: task.state_trajectory(y, every)[1], (x,), (u,))
                return jnp.linalg.norm(dS, axis=1)

            return task.state_trajectory(x, every)[0], jax.vmap(norms)(U)

        _PROGRAMS[key] = (task, jax.jit(fn))  # the task is kept alive with its program: ids are not reused
    return _PROGRAMS[key][1]


def ftle(task, x, key, directions: int = 4, frames: int = 32) -> dict:
    """``{"ftle", "ftle_max"}`` (1/s) at design ``x`` (module docstring).

    Args:
      task: a task with a state trajectory (the four built-in ones).
      x: ``(dim,)`` design in the normalised box.
      key: PRNG key of the directions.
      directions: ``k`` random unit directions.
      frames: about this many frames along the rollout (the fit's points).
    """
    if directions < 1:
        raise ValueError(f"directions must be >= 1, got {directions}")
    steps = int(task.config.steps) - 1
    every = max(1, steps // max(int(frames), 2))
    U = jax.random.normal(key, (int(directions), task.dim))
    U = U / jnp.linalg.norm(U, axis=1, keepdims=True)
    times, norms = _program(task, every, int(directions))(jnp.asarray(x, jnp.float32), U)
    t = np.asarray(times, np.float64) * float(task.config.physics.dt)
    rates = [_slope(t, n) for n in np.asarray(norms, np.float64)]
    return {"ftle": float(np.mean(rates)), "ftle_max": float(np.max(rates))}


def _slope(t, n) -> float:
    """Least-squares slope of ``ln n`` against ``t`` over the frames with ``n > 0``; NaN when
    any tangent is not finite or fewer than two frames remain."""
    if not np.all(np.isfinite(n)):
        return float("nan")
    keep = n > 0
    if keep.sum() < 2:
        return float("nan")
    return float(np.polyfit(t[keep], np.log(n[keep]), 1)[0])
