"""The compiled run loop: chunks of iterations as one jitted program.

One program runs up to ``chunk`` iterations of ask -> evaluate -> tell on
device (the evaluation still sharded over all devices), and hands back per
iteration only what the host needs: the losses, the archive candidates (the
``K`` best evaluated designs) and the algorithm's diagnostics (all evaluated
designs only when a callback asks for them). The host folds them into the
history, confirms, checkpoints and reports progress between chunks.

A chunk stops early, without computing the remaining iterations (``lax.cond``),
when the restart rule fires; the host then restarts (a restart changes the
algorithm's static iteration count) and runs the next chunk. Keys derive from
the seed and the iteration number as in the step-by-step loop, so both loops
walk the same path.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .. import devices
from .base import evaluation

__all__ = ["chunk_program", "many_program", "many_step", "per_run", "Carry", "iteration_outputs"]

_PROGRAMS: dict[tuple, Any] = {}


def Carry(it, restart_start, restart_best, since_improve):
    """The loop counters the device needs to decide restarts (host values)."""
    return {
        "it": jnp.asarray(it, jnp.int32),
        "restart_start": jnp.asarray(restart_start, jnp.int32),
        "restart_best": jnp.asarray(restart_best, jnp.float32),
        "since_improve": jnp.asarray(since_improve, jnp.int32),
    }


def iteration_outputs(Xe, L, K: int, keep_all: bool, diag: dict):
    """What the host needs of one iteration: losses, the ``K`` best designs
    (stable order, so the first is ``argmin``), diagnostics, optionally all designs."""
    top = jnp.argsort(L, stable=True)[:K]
    out = {"L": L, "top": top, "Xtop": Xe[top], "diag": diag}
    if keep_all:
        out["X"] = Xe
    return out


def chunk_program(task, algo, plan, chunk: int, K: int, keep_all: bool):
    """The jitted ``fn(state, carry, root2, n_active) -> (state, carry, outputs)``.

    ``outputs`` has a leading axis of ``chunk`` iterations and a ``valid`` flag;
    cached per task, algorithm (up to numeric hyperparameters) and shape.
    """
    key = (id(task), algo.static(), plan.population, plan.restarts, plan.patience, plan.max_restart_iterations,
           chunk, K, keep_all)
    if key in _PROGRAMS and _PROGRAMS[key][0] is task:
        return _PROGRAMS[key][1]
    a = algo.static()
    evaluate = evaluation(task, a, traced=True)
    K = min(K, plan.population)

    def should_restart(c):
        if not plan.restarts:
            return jnp.asarray(False)
        return (c["since_improve"] >= plan.patience) | (c["it"] - c["restart_start"] >= plan.max_restart_iterations)

    def iterate(state, c, root2):
        X, state = a.ask(jax.random.fold_in(root2, c["it"]), state)
        Xe = jnp.clip(X, -1.0, 1.0)
        L, G = evaluate(Xe)
        state = a.tell(state, X, L, G)
        best = jnp.min(L)
        better = best < c["restart_best"]
        c = {
            "it": c["it"] + 1,
            "restart_start": c["restart_start"],
            "restart_best": jnp.where(better, best, c["restart_best"]),
            "since_improve": jnp.where(better, 0, c["since_improve"] + 1),
        }
        return state, c, iteration_outputs(Xe, L, K, keep_all, a.diagnostics(state))

    def program(state, carry, root2, n_active):
        # the outputs' structure, for the skipped branch
        shapes = jax.eval_shape(lambda s, c: iterate(s, c, root2)[2], state, carry)

        def body(sc, i):
            state, c = sc
            active = (i < n_active) & ~should_restart(c)

            def run(args):
                s, c = args
                s, c, out = iterate(s, c, root2)
                return (s, c), {**out, "valid": jnp.asarray(True)}

            def skip(args):
                out = jax.tree_util.tree_map(lambda sd: jnp.zeros(sd.shape, sd.dtype), shapes)
                return args, {**out, "valid": jnp.asarray(False)}

            sc, out = jax.lax.cond(active, run, skip, (state, c))
            # once a chunk stops (restart due or n_active reached), later steps stay skipped
            return sc, out

        (state, carry), outs = jax.lax.scan(body, (state, carry), jnp.arange(chunk))
        return state, carry, outs

    fn = jax.jit(program)
    _PROGRAMS[key] = (task, fn)
    return fn


def unstack(outs) -> list[dict]:
    """The valid iterations of a chunk's outputs as host dicts, in order."""
    outs = jax.device_get(outs)
    valid = np.asarray(outs["valid"])
    n = int(valid.sum())
    assert np.all(valid[:n]) and not np.any(valid[n:]), "a chunk's valid iterations form a prefix"
    return [jax.tree_util.tree_map(lambda a: a[i], {k: v for k, v in outs.items() if k != "valid"}) for i in range(n)]


def per_run(fn, batched: bool):
    """``fn`` over the runs' leading axis: ``vmap`` or, where batched LAPACK
    calls are unsafe (:func:`codescape.devices.batched_lapack_ok`), ``lax.map``
    (one run after another, so e.g. CMA-ES's eigendecomposition stays one matrix
    per call; the same numbers)."""
    if batched:
        return jax.vmap(fn)
    return lambda *args: jax.lax.map(lambda a: fn(*a), args)


def many_program(task, algo, plan, chunk: int, K: int, runs: int):
    """Like :func:`chunk_program` for ``runs`` independent runs in lockstep (no
    restarts): ``ask``/``tell`` vmapped over the runs' stacked states, every
    run's population in one sharded evaluation batch of ``runs x population``."""
    batched = devices.batched_lapack_ok()
    key = ("many", id(task), algo.static(), plan.population, chunk, K, runs, batched)
    if key in _PROGRAMS and _PROGRAMS[key][0] is task:
        return _PROGRAMS[key][1]
    a = algo.static()
    evaluate = evaluation(task, a, traced=True, rows_per_run=plan.population)
    K = min(K, plan.population)

    def iterate(states, its, roots):
        keys = jax.vmap(jax.random.fold_in)(roots, its)
        X, states = per_run(a.ask, batched)(keys, states)  # (runs, P, n)
        Xe = jnp.clip(X, -1.0, 1.0)
        flat = Xe.reshape(-1, Xe.shape[-1])
        L, G = evaluate(flat)
        G = None if G is None else G.reshape(X.shape)
        L = L.reshape(X.shape[:2])
        states = per_run(a.tell, batched)(states, X, L, G)
        outs = jax.vmap(lambda x, l, s: iteration_outputs(x, l, K, False, a.diagnostics(s)))(Xe, L, states)
        return states, its + 1, outs

    def program(states, its, roots, n_active):
        shapes = jax.eval_shape(lambda s, i: iterate(s, i, roots)[2], states, its)

        def body(c, i):
            def run(c):
                s, it = c
                s, it, out = iterate(s, it, roots)
                return (s, it), {**out, "valid": jnp.asarray(True)}

            def skip(c):
                out = jax.tree_util.tree_map(lambda sd: jnp.zeros(sd.shape, sd.dtype), shapes)
                return c, {**out, "valid": jnp.asarray(False)}

            return jax.lax.cond(i < n_active, run, skip, c)

        (states, its), outs = jax.lax.scan(body, (states, its), jnp.arange(chunk))
        return states, its, outs

    fn = jax.jit(program)
    _PROGRAMS[key] = (task, fn)
    return fn


def many_step(task, algo, plan, K: int, runs: int):
    """One iteration of :func:`many_program`'s runs with the evaluation as its
    own sharded call (``optimize_many(compiled_loop=False)``, as the study's
    packs run): ``fn(states, its, roots) -> (states, its, outputs)``,
    ``outputs`` with a leading axis of one iteration."""
    key = ("many-step", id(task), algo.static(), plan.population, K, runs)
    if key in _PROGRAMS and _PROGRAMS[key][0] is task:
        return _PROGRAMS[key][1]
    a = algo.static()
    K = min(K, plan.population)

    @jax.jit
    def ask(states, its, roots):
        keys = jax.vmap(jax.random.fold_in)(roots, its)
        X, states = jax.vmap(a.ask)(keys, states)
        return X, jnp.clip(X, -1.0, 1.0), states

    @jax.jit
    def tell(states, X, Xe, L, G):
        states = jax.vmap(a.tell)(states, X, L, G)
        outs = jax.vmap(lambda x, l, s: iteration_outputs(x, l, K, False, a.diagnostics(s)))(Xe, L, states)
        return states, jax.tree_util.tree_map(lambda v: v[None], {**outs, "valid": jnp.ones((runs,), bool)})

    def step(states, its, roots):
        X, Xe, states = ask(states, its, roots)
        flat = Xe.reshape(-1, Xe.shape[-1])
        L, G = evaluation(task, a, rows_per_run=plan.population)(flat)
        G = None if G is None else G.reshape(X.shape)
        states, outs = tell(states, X, Xe, L.reshape(X.shape[:2]), G)
        outs["valid"] = outs["valid"][:, 0]
        return states, its + 1, outs

    _PROGRAMS[key] = (task, step)
    return step
