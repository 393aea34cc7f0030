"""The run loop: any algorithm on any task within a budget of evaluations.

Each iteration asks the algorithm for its candidates, evaluates all of them in
one batched, jitted, device-sharded call (with gradients only for algorithms
that use them) and tells back losses and gradients. Every loss evaluated counts
once towards the budget, with or without its gradient; the run stops before an
iteration that would exceed it.

Restarts (the paper's sample-efficiency protocol, ``restarts=True``): a new
start, with a fresh key, when the best loss of the current start has not
improved for ``patience`` (10) iterations or after ``max_restart_iterations``
(250), until the budget is spent.

Checkpoints (with ``out``): every ``checkpoint_every`` iterations the loop
writes ``checkpoint.npz`` (algorithm state leaves, loop counters, best design,
history) atomically; ``resume=True`` continues from it. Keys derive from the
seed and the iteration number only, so a resumed run gives the same result as
an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from .. import io as cio
from ..tasks.base import Task
from .base import Algorithm, jitted, make, sanitize

__all__ = ["Result", "optimize", "default_population", "HISTORY_COLUMNS"]

HISTORY_COLUMNS = [
    "iteration", "evaluations", "best_loss", "iter_best_loss", "iter_mean_loss", "restart", "wall_time",
]


def default_population(task: Task) -> int:
    """Candidates per iteration: 250 for Locomotion_84, 500 otherwise (the paper's)."""
    return 250 if task.name == "locomotion_84" else 500


@dataclass
class Result:
    """Outcome of :func:`optimize`.

    Attributes:
      best_x: ``(dim,)`` best design found (normalised box; as evaluated).
      best_loss: its loss.
      history: one dict per iteration with ``HISTORY_COLUMNS``.
      state: the algorithm's final state.
      algorithm: the algorithm (with its hyperparameters).
      evaluations: loss evaluations spent.
      config: the run's record (task, algorithm, seed, budget, versions).
    """

    best_x: np.ndarray
    best_loss: float
    history: list[dict]
    state: Any
    algorithm: Algorithm
    evaluations: int
    config: dict = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return np.asarray([row[name] for row in self.history])


class _Progress:
    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled, self.t0 = total, enabled, time.perf_counter()

    def update(self, evals: int, best: float, it: int):
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        rate = evals / el if el > 0 else 0.0
        frac = evals / self.total
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        eta = (self.total - evals) / rate if rate > 0 else float("nan")
        sys.stderr.write(
            f"\r[{bar}] {evals}/{self.total} evals  it {it}  best {best:.5g}  {rate:,.0f} evals/s  eta {eta:.0f}s "
        )
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")


def _restore(template, value):
    """A checkpointed leaf in the template's type (arrays keep dtype; Python scalars stay scalars)."""
    if isinstance(template, (bool, int, float)):
        return type(template)(value)
    return jnp.asarray(value, dtype=template.dtype)


def _evaluate(task: Task, X, uses_grad: bool):
    if uses_grad:
        L, G = task.batch_value_and_grad(X)
    else:
        L, G = task.batch_loss(X), None
    return sanitize(L, G)


def optimize(
    task: Task,
    algo: str | Algorithm = "gc-pfo",
    budget: int | None = None,
    seed: int = 0,
    *,
    population: int | None = None,
    restarts: bool = False,
    patience: int = 10,
    max_restart_iterations: int = 250,
    out: str | Path | None = None,
    resume: bool = False,
    checkpoint_every: int = 5,
    progress: bool = False,
    callback: Callable[[dict, np.ndarray, np.ndarray], Any] | None = None,
    stop_after: int | None = None,
    **hparams,
) -> Result:
    """Minimise ``task`` with algorithm ``algo`` within ``budget`` evaluations.

    Args:
      task: a :class:`~codescape.tasks.Task` (registry or ``tasks.custom``).
      algo: a registry name (``codescape.optim.names()``) or an Algorithm.
      budget: loss evaluations (default: 100 iterations of the population).
      seed: the run's seed; everything random derives from it.
      population: candidates per iteration (default :func:`default_population`).
      restarts: restart on stagnation (``patience``) or after
        ``max_restart_iterations`` iterations, until the budget is spent.
      out: directory for ``config.json``, ``history.csv``, ``best.npz`` and
        ``checkpoint.npz`` (all written atomically).
      resume: continue from ``out/checkpoint.npz`` if it exists.
      checkpoint_every: iterations between checkpoints.
      progress: print a progress bar to stderr.
      callback: called as ``callback(row, X, losses)`` after every iteration with
        its history row, the evaluated (clipped) candidates ``(population, dim)``
        and their losses (numpy arrays).
      stop_after: stop after this many iterations of this call (for tests of
        resumption: it simulates a kill after a checkpoint).
      **hparams: algorithm hyperparameters (e.g. ``sigma=0.2``).
    """
    if population is None:
        population = int(hparams.pop("population", default_population(task)) if isinstance(algo, str) else algo.population)
    population = int(population)
    if budget is None:
        budget = 100 * population
    budget = int(budget)
    if budget < population:
        raise ValueError(f"budget ({budget}) is below one population ({population} evaluations per iteration)")
    if patience < 1 or max_restart_iterations < 1:
        raise ValueError("patience and max_restart_iterations must be >= 1")
    total_iters = budget // population

    def plan(start_iter: int) -> int:
        left = total_iters - start_iter
        return max(1, min(left, max_restart_iterations) if restarts else left)

    if isinstance(algo, str):
        base = make(algo, population=population, iterations=plan(0), **hparams)
    else:
        if hparams:
            raise ValueError("pass hyperparameters either in the Algorithm or as keywords, not both")
        base = dataclasses.replace(algo, population=population, iterations=plan(0))

    record = {
        "task": task.name,
        "task_config": dataclasses.asdict(task.config) if dataclasses.is_dataclass(task.config) else None,
        "algorithm": base.name,
        "hyperparameters": {f.name: getattr(base, f.name) for f in dataclasses.fields(base)},
        "seed": int(seed),
        "budget": budget,
        "population": population,
        "restarts": bool(restarts),
        "patience": patience,
        "max_restart_iterations": max_restart_iterations,
        "versions": cio.versions(),
    }
    out = Path(out) if out is not None else None
    root = jax.random.PRNGKey(int(seed))
    dim = task.dim
    morph = np.asarray(task.space.morphology)

    def start(restart_idx: int, start_iter: int):
        a = dataclasses.replace(base, iterations=plan(start_iter))
        k = jax.random.fold_in(jax.random.fold_in(root, 1), restart_idx)
        return a, a.init(k, dim, morphology=morph)

    # loop state
    it, evals, restart_idx, restart_start = 0, 0, 0, 0
    best_x, best_loss = np.zeros(dim), math.inf
    restart_best, since_improve = math.inf, 0
    history: list[dict] = []
    algo_obj, state = start(0, 0)

    ckpt = out / "checkpoint.npz" if out is not None else None
    if resume and ckpt is not None and ckpt.exists():
        z = cio.load_npz(ckpt)
        meta = cio.load_json(out / "checkpoint.json")
        for k in ("task", "algorithm", "seed", "budget", "population", "restarts"):
            if meta["record"][k] != record[k]:
                raise ValueError(f"cannot resume: checkpoint has {k}={meta['record'][k]!r}, this run {record[k]!r}")
        it, evals, restart_idx, restart_start = meta["it"], meta["evals"], meta["restart_idx"], meta["restart_start"]
        restart_best, since_improve = float(meta["restart_best"]), meta["since_improve"]
        best_loss, best_x = float(z["best_loss"]), z["best_x"]
        history = meta["history"]
        algo_obj, state = start(restart_idx, restart_start)
        leaves, treedef = jax.tree_util.tree_flatten(state)
        state = jax.tree_util.tree_unflatten(treedef, [_restore(l, z[f"s{i}"]) for i, l in enumerate(leaves)])
    if out is not None:
        cio.save_json(out / "config.json", record)

    ask, tell = jitted(algo_obj, "ask"), jitted(algo_obj, "tell")
    bar = _Progress(total_iters * population, progress)
    t_start = time.perf_counter() - (history[-1]["wall_time"] if history else 0.0)

    def save():
        if out is None:
            return
        leaves = jax.tree_util.tree_leaves(state)
        cio.save_npz(ckpt, best_x=best_x, best_loss=best_loss, **{f"s{i}": np.asarray(l) for i, l in enumerate(leaves)})
        cio.save_json(out / "checkpoint.json", {
            "record": record, "it": it, "evals": evals, "restart_idx": restart_idx, "restart_start": restart_start,
            "restart_best": restart_best, "since_improve": since_improve, "history": history,
        })
        cio.write_table(out / "history.csv", history, HISTORY_COLUMNS)
        cio.save_npz(out / "best.npz", x=best_x, loss=best_loss)

    done_here = 0
    while evals + population <= budget:
        if stop_after is not None and done_here >= stop_after:
            bar.close()
            raise KeyboardInterrupt(f"stopped after {done_here} iterations (stop_after)")
        if restarts and (since_improve >= patience or it - restart_start >= max_restart_iterations):
            restart_idx, restart_start = restart_idx + 1, it
            restart_best, since_improve = math.inf, 0
            algo_obj, state = start(restart_idx, it)
            ask, tell = jitted(algo_obj, "ask"), jitted(algo_obj, "tell")
        k_ask = jax.random.fold_in(jax.random.fold_in(root, 2), it)
        X, state = ask(k_ask, state)
        Xe = jnp.clip(X, -1.0, 1.0)
        L, G = _evaluate(task, Xe, algo_obj.uses_grad)
        state = tell(state, X, L, G)
        Ln = np.asarray(L)
        j = int(np.argmin(Ln))
        if Ln[j] < best_loss:
            best_loss, best_x = float(Ln[j]), np.asarray(Xe[j], dtype=np.float64)
        if Ln[j] < restart_best:
            restart_best, since_improve = float(Ln[j]), 0
        else:
            since_improve += 1
        evals += population
        it += 1
        done_here += 1
        finite = Ln[np.isfinite(Ln)]
        row = {
            "iteration": it, "evaluations": evals, "best_loss": best_loss, "iter_best_loss": float(Ln[j]),
            "iter_mean_loss": float(finite.mean()) if finite.size else float("inf"), "restart": restart_idx,
            "wall_time": round(time.perf_counter() - t_start, 4),
        }
        history.append(row)
        if callback is not None:
            callback(row, np.asarray(Xe), Ln)
        bar.update(evals, best_loss, it)
        if out is not None and (it % checkpoint_every == 0):
            save()
    bar.close()
    save()
    return Result(best_x, best_loss, history, state, algo_obj, evals, record)
