"""Many runs in one program: seeds x numeric hyperparameter values of one algorithm.

``optimize_many`` vmaps ``ask`` and ``tell`` over the runs' stacked states and
evaluates every run's population in one device-sharded batch, so a sweep fills
the devices with ``runs x population`` designs per call. Each run keeps its own
keys (from its seed), archive, confirmation and history, exactly as
:func:`~codescape.optim.loop.optimize` would; only the float32 evaluation is
shared, so numbers agree with single runs up to float32 batch effects (see
``docs/performance.md``).
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ..devices import with_blas_threads
from ..runs import RunDir
from . import compiled
from .archive import Archive, confirmation_points
from .registry import check_algorithm
from .loop import STABILITY_K, LoopState, _finish, _fold
from .runplan import plan_run
from .result import Progress, Result

__all__ = ["optimize_many", "run_name"]


def run_name(seed: int, hp: dict) -> str:
    """The directory name of one run of a sweep: ``seed3-sigma=0.2``."""
    return "-".join([f"seed{seed}"] + [f"{k}={v}" for k, v in sorted(hp.items())])


@with_blas_threads
def optimize_many(task, algo: str, seeds=(0,), hparams: dict | None = None, budget: int | None = None, *,
                  population: int | None = None, out=None, checkpoint_every: int = 5, progress: bool = True,
                  confirm: bool = True, archive_size: int = 16, compiled_loop: bool = True,
                  **fixed) -> list[Result]:
    """Run ``seeds x product(hparams values)`` independent runs of ``algo`` as one program.

    Args:
      task: any task.
      algo: an algorithm name.
      seeds: the runs' seeds.
      hparams: numeric hyperparameters to sweep, ``{name: [values]}`` (names
        from the algorithm's ``numeric``; static choices go in ``fixed``).
      budget, population, confirm, archive_size: as :func:`optimize`, per run.
      out: a directory; each run writes ``out/<run_name>/`` (record, history,
        best) at the end.
      checkpoint_every: iterations per compiled chunk (progress in between).
      compiled_loop: run ``checkpoint_every`` iterations of every run as one
        jitted program (default); ``False`` evaluates each iteration as its
        own sharded call between jitted ``ask`` and ``tell`` (what the study's
        packs do: one compiled evaluation then serves every configuration).
      **fixed: hyperparameters shared by every run.

    Returns:
      one :class:`Result` per run, seeds varying fastest within each
      hyperparameter combination (the order of :func:`itertools.product`).
    """
    hparams = {k: list(v) for k, v in (hparams or {}).items()}
    plans = _plans(task, algo, [int(s) for s in seeds], hparams, budget, population, fixed)
    base = plans[0].base
    plan0 = plans[0]
    R, dim, K = len(plans), task.dim, int(archive_size)
    states = [p.start(0, 0)[1] for p in plans]
    stacked = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *states)
    roots = jnp.stack([jax.random.fold_in(jax.random.PRNGKey(p.seed), 2) for p in plans])
    lss = [LoopState(best_x=np.full(dim, np.nan), archive=Archive(K, dim) if confirm else None) for _ in plans]
    points = confirmation_points(plan0.population, plan0.budget)
    whole = bool(compiled_loop)
    prog = compiled.many_program(task, base, plan0, checkpoint_every, K, R) if whole else None
    step = None if whole else compiled.many_step(task, base, plan0, K, R)
    bar = Progress(plan0.total_iterations * plan0.population * R, progress)
    t_start = time.perf_counter()
    while lss[0].it < plan0.total_iterations:
        n = min(checkpoint_every, plan0.total_iterations - lss[0].it)
        its = jnp.full((R,), lss[0].it, jnp.int32)
        if whole:
            stacked, _, outs = prog(stacked, its, roots, jnp.asarray(n, jnp.int32))
        else:
            stacked, _, outs = step(stacked, its, roots)
        per_iter = compiled.unstack(outs)  # [iteration][field][run, ...]
        for r, (p, ls) in enumerate(zip(plans, lss)):
            _fold(task, p, ls, [jax.tree_util.tree_map(lambda a: a[r], o) for o in per_iter], points, t_start)
        bar.update(sum(ls.evals for ls in lss), min(ls.best_loss for ls in lss), lss[0].it)
    bar.close()
    return _results(task, plans, lss, stacked, hparams, out, confirm, K)


def _plans(task, algo, seeds: list[int], hparams: dict, budget, population, fixed: dict) -> list:
    """One run plan per hyperparameter combination and seed (seeds fastest), checked: the
    algorithm and its settings first, then the runs' budget (``registry.check_algorithm``)."""
    if not seeds:
        raise ValueError("optimize_many needs at least one seed")
    if any(k in ("restarts", "patience", "max_restart_iterations") for k in fixed):
        raise ValueError("optimize_many runs without restarts; use optimize for each restarting run")
    combos = [dict(zip(hparams, vals)) for vals in itertools.product(*hparams.values())] or [{}]
    cls = [check_algorithm(algo, {**fixed, **hp}) for hp in combos][0]
    numeric = set(cls.numeric)
    bad = sorted(set(hparams) - numeric)
    if bad:
        raise ValueError(f"optimize_many sweeps numeric hyperparameters only; {bad} are not among "
                         f"{sorted(numeric)} of {cls.name} (pass static choices as keywords)")
    plans = [plan_run(task, algo, budget, seed, population, False, 10, 250, {**fixed, **hp})
             for hp in combos for seed in seeds]
    if any(p.base.static() != plans[0].base.static() for p in plans):
        raise ValueError("every run of optimize_many must share the algorithm's static choices")
    return plans


def _results(task, plans, lss, stacked, hparams: dict, out, confirm: bool, K: int) -> list[Result]:
    """Each run's :class:`Result` from its slice of the stacked states, each written to
    ``out/<run_name>/`` when ``out`` is given."""
    results = []
    for r, (p, ls) in enumerate(zip(plans, lss)):
        state = jax.tree_util.tree_map(lambda a: a[r], stacked)
        record = {**p.record(), "confirm": bool(confirm), "archive_size": K, "optimize_many": True}
        run = None
        if out is not None:
            run = RunDir(Path(out) / run_name(p.seed, {k: getattr(p.base, k) for k in hparams}))
            run.write_record(record)
        results.append(_finish(task, ls, state, dataclasses.replace(p.base), record, run, copies=STABILITY_K))
    return results
