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

Checkpoints (with ``out``, through :class:`codescape.runs.RunDir`): every
``checkpoint_every`` iterations the loop writes ``checkpoint.npz`` (the
algorithm state by key path, the best design) and ``checkpoint.json`` (loop
counters, history) atomically; ``resume=True`` continues from them if the
run's record equals the stored one but for the versions. Keys derive from the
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
from ..config import to_dict
from ..runs import RunDir
from ..tasks.base import Task
from .base import Algorithm, jitted, make, sanitize

__all__ = ["Result", "optimize", "default_population", "HISTORY_COLUMNS"]

HISTORY_COLUMNS = [
    "iteration", "evaluations", "best_loss", "iter_best_loss", "iter_mean_loss", "restart", "wall_time",
]


def default_population(task: Task) -> int:
    """Candidates per iteration: the task's ``info.population`` (the paper: 250 for
    Locomotion_84, 500 otherwise)."""
    return int(task.info.population)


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


@dataclass(frozen=True)
class RunPlan:
    """The static plan of a run: what :func:`optimize` was asked to do."""

    task: Task
    base: Algorithm
    seed: int
    budget: int
    population: int
    restarts: bool
    patience: int
    max_restart_iterations: int

    @property
    def total_iterations(self) -> int:
        return self.budget // self.population

    def iterations_from(self, start_iter: int) -> int:
        """Planned iterations of a (re)start beginning at ``start_iter`` (for schedules)."""
        left = self.total_iterations - start_iter
        return max(1, min(left, self.max_restart_iterations) if self.restarts else left)

    def key(self, stream: int, i: int):
        """The key of draw ``i`` of ``stream`` (1: restarts, 2: asks): seed and counters only."""
        return jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(self.seed), stream), i)

    def start(self, restart_idx: int, start_iter: int):
        """``(algorithm, state)`` of restart ``restart_idx`` beginning at iteration ``start_iter``."""
        a = dataclasses.replace(self.base, iterations=self.iterations_from(start_iter))
        return a, a.init(self.key(1, restart_idx), self.task.dim, morphology=np.asarray(self.task.space.morphology))

    def record(self) -> dict:
        base = self.base
        return {
            "task": self.task.name,
            "task_config": to_dict(self.task.config),
            "algorithm": base.name,
            "hyperparameters": {f.name: getattr(base, f.name) for f in dataclasses.fields(base)},
            "seed": self.seed,
            "budget": self.budget,
            "population": self.population,
            "restarts": self.restarts,
            "patience": self.patience,
            "max_restart_iterations": self.max_restart_iterations,
            "versions": cio.versions(),
        }


@dataclass
class LoopState:
    """Everything the loop carries between iterations besides the algorithm's state."""

    best_x: np.ndarray
    best_loss: float = math.inf
    it: int = 0
    evals: int = 0
    restart_idx: int = 0
    restart_start: int = 0
    restart_best: float = math.inf
    since_improve: int = 0
    history: list[dict] = field(default_factory=list)

    COUNTERS = ("it", "evals", "restart_idx", "restart_start", "restart_best", "since_improve")

    def meta(self) -> dict:
        return {**{k: getattr(self, k) for k in self.COUNTERS}, "history": self.history}


def _plan(task, algo, budget, seed, population, restarts, patience, max_restart_iterations, hparams) -> RunPlan:
    """Resolve defaults and validate: the task's population unless the caller set one."""
    if population is None:
        population = hparams.pop("population", None) if isinstance(algo, str) else None
    population = int(population if population is not None else default_population(task))
    budget = int(100 * population if budget is None else budget)
    if budget < population:
        raise ValueError(f"budget ({budget}) is below one population ({population} evaluations per iteration)")
    if patience < 1 or max_restart_iterations < 1:
        raise ValueError("patience and max_restart_iterations must be >= 1")
    plan = RunPlan(task, None, int(seed), budget, population, bool(restarts), int(patience), int(max_restart_iterations))
    iters = plan.iterations_from(0)
    if isinstance(algo, str):
        base = make(algo, population=population, iterations=iters, **hparams)
    else:
        if hparams:
            raise ValueError("pass hyperparameters either in the Algorithm or as keywords, not both")
        base = dataclasses.replace(algo, population=population, iterations=iters)
    return dataclasses.replace(plan, base=base)


def _evaluate(task: Task, X, uses_grad: bool):
    if uses_grad:
        L, G = task.batch_value_and_grad(X)
    else:
        L, G = task.batch_loss(X), None
    return sanitize(L, G)


def _should_restart(plan: RunPlan, ls: LoopState) -> bool:
    return plan.restarts and (ls.since_improve >= plan.patience or ls.it - ls.restart_start >= plan.max_restart_iterations)


def _observe(ls: LoopState, Xe, L, t_start: float) -> dict:
    """Fold one iteration's losses into the loop state; return its history row."""
    Ln = np.asarray(L)
    j = int(np.argmin(Ln))
    if Ln[j] < ls.best_loss:
        ls.best_loss, ls.best_x = float(Ln[j]), np.asarray(Xe[j], dtype=np.float64)
    if Ln[j] < ls.restart_best:
        ls.restart_best, ls.since_improve = float(Ln[j]), 0
    else:
        ls.since_improve += 1
    finite = Ln[np.isfinite(Ln)]
    row = {
        "iteration": ls.it, "evaluations": ls.evals, "best_loss": ls.best_loss, "iter_best_loss": float(Ln[j]),
        "iter_mean_loss": float(finite.mean()) if finite.size else float("inf"), "restart": ls.restart_idx,
        "wall_time": round(time.perf_counter() - t_start, 4),
    }
    ls.history.append(row)
    return row


def _save(run: RunDir | None, ls: LoopState, state) -> None:
    if run is None:
        return
    run.save_checkpoint(state, {**ls.meta(), "stamp": ls.it}, best_x=ls.best_x, best_loss=ls.best_loss)
    run.write_table(ls.history, HISTORY_COLUMNS)
    run.save_best(ls.best_x, ls.best_loss)


def _resume(run: RunDir, plan: RunPlan):
    """``(loop state, algorithm, state)`` from the run directory's checkpoint."""
    _, template = plan.start(0, 0)  # every restart's state has the same structure
    state, meta, arrays = run.load_checkpoint(template)
    ls = LoopState(best_x=arrays["best_x"], best_loss=float(arrays["best_loss"]), history=meta["history"])
    for k in LoopState.COUNTERS:
        setattr(ls, k, type(getattr(ls, k))(meta[k]))
    algo, _ = plan.start(ls.restart_idx, ls.restart_start)
    return ls, algo, state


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
      out: run directory for ``config.json``, ``history.csv``, ``best.npz`` and
        the checkpoint (all written atomically).
      resume: continue from the checkpoint in ``out`` if there is one.
      checkpoint_every: iterations between checkpoints.
      progress: print a progress bar to stderr.
      callback: called as ``callback(row, X, losses)`` after every iteration with
        its history row, the evaluated (clipped) candidates ``(population, dim)``
        and their losses (numpy arrays).
      stop_after: stop after this many iterations of this call (for tests of
        resumption: it simulates a kill after a checkpoint).
      **hparams: algorithm hyperparameters (e.g. ``sigma=0.2``).
    """
    plan = _plan(task, algo, budget, seed, population, restarts, patience, max_restart_iterations, dict(hparams))
    record = plan.record()
    run = RunDir(out) if out is not None else None

    ls = LoopState(best_x=np.zeros(task.dim))
    algo_obj, state = plan.start(0, 0)
    if run is not None:
        if resume and run.check_record(record) and run.has_checkpoint():
            ls, algo_obj, state = _resume(run, plan)
        run.write_record(record)

    ask, tell = jitted(algo_obj, "ask"), jitted(algo_obj, "tell")
    bar = _Progress(plan.total_iterations * plan.population, progress)
    t_start = time.perf_counter() - (ls.history[-1]["wall_time"] if ls.history else 0.0)

    done_here = 0
    while ls.evals + plan.population <= plan.budget:
        if stop_after is not None and done_here >= stop_after:
            bar.close()
            raise KeyboardInterrupt(f"stopped after {done_here} iterations (stop_after)")
        if _should_restart(plan, ls):
            ls.restart_idx, ls.restart_start = ls.restart_idx + 1, ls.it
            ls.restart_best, ls.since_improve = math.inf, 0
            algo_obj, state = plan.start(ls.restart_idx, ls.it)
            ask, tell = jitted(algo_obj, "ask"), jitted(algo_obj, "tell")
        X, state = ask(plan.key(2, ls.it), state)
        Xe = jnp.clip(X, -1.0, 1.0)
        L, G = _evaluate(task, Xe, algo_obj.uses_grad)
        state = tell(state, X, L, G)
        ls.evals += plan.population
        ls.it += 1
        done_here += 1
        row = _observe(ls, Xe, L, t_start)
        if callback is not None:
            callback(row, np.asarray(Xe), np.asarray(L))
        bar.update(ls.evals, ls.best_loss, ls.it)
        if ls.it % checkpoint_every == 0:
            _save(run, ls, state)
    bar.close()
    _save(run, ls, state)
    return Result(ls.best_x, ls.best_loss, ls.history, state, algo_obj, ls.evals, record)
