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
algorithm state by key path, the best design, and the loop counters and
history as JSON) in one atomic write; ``resume=True`` continues from them if the
run's record equals the stored one but for the versions. Keys derive from the
seed and the iteration number only, so a resumed run gives the same result as
an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from ..devices import with_blas_threads
from ..runs import RunDir
from ..tasks.base import Task
from ..tasks.stability import K as STABILITY_K
from ..tasks.stability import stability as measure_stability
from . import compiled
from .archive import Archive, confirmation_points
from .base import Algorithm, evaluation, jitted
from .registry import default_population
from .runplan import RunPlan, plan_run
from .diagnostics import REGION_COLUMNS, SUMMARY_COLUMNS, summarise
from .result import Progress, Result

__all__ = ["Result", "optimize", "default_population", "HISTORY_COLUMNS"]

HISTORY_COLUMNS = [
    "iteration", "evaluations", "best_loss", "iter_best_loss", "iter_mean_loss", "restart", "wall_time",
    "confirmed_best_loss", *SUMMARY_COLUMNS,
]


@dataclass
class LoopState:
    """Everything the loop carries between iterations besides the algorithm's state."""

    best_x: np.ndarray  # as found; NaN until a finite loss is seen
    best_loss: float = math.inf
    it: int = 0
    evals: int = 0
    restart_idx: int = 0
    restart_start: int = 0
    restart_best: float = math.inf
    since_improve: int = 0
    history: list[dict] = field(default_factory=list)
    regions: list[dict] = field(default_factory=list)
    archive: Archive | None = None
    confirm_seconds: float = 0.0
    stability: dict | None = None  # the confirmed best's spread, at the end

    COUNTERS = ("it", "evals", "restart_idx", "restart_start", "restart_best", "since_improve", "confirm_seconds")

    def meta(self) -> dict:
        return {**{k: getattr(self, k) for k in self.COUNTERS}, "history": self.history, "regions": self.regions}


def _evaluate(task: Task, X, algo: Algorithm):
    return evaluation(task, algo)(X)


def _should_restart(plan: RunPlan, ls: LoopState) -> bool:
    return plan.restarts and (ls.since_improve >= plan.patience or ls.it - ls.restart_start >= plan.max_restart_iterations)


def _observe(ls: LoopState, out: dict, t_start: float, worst_loss) -> dict:
    """Fold one iteration's outputs (losses ``L``, the best designs ``Xtop`` at
    indices ``top`` in stable loss order, ``diag``) into the loop state; return
    its history row."""
    Ln = np.asarray(out["L"])
    j = int(out["top"][0])  # argmin (first of ties)
    if Ln[j] < ls.best_loss:
        ls.best_loss, ls.best_x = float(Ln[j]), np.asarray(out["Xtop"][0], dtype=np.float64)
    if Ln[j] < ls.restart_best:
        ls.restart_best, ls.since_improve = float(Ln[j]), 0
    else:
        ls.since_improve += 1
    if ls.archive is not None:
        ls.archive.add(out["Xtop"], Ln[np.asarray(out["top"])])
    finite = Ln[np.isfinite(Ln)]
    summary, regions = summarise(out["diag"], Ln, worst_loss, ls.it)
    row = {
        "iteration": ls.it, "evaluations": ls.evals, "best_loss": ls.best_loss, "iter_best_loss": float(Ln[j]),
        "iter_mean_loss": float(finite.mean()) if finite.size else float("inf"), "restart": ls.restart_idx,
        "wall_time": round(time.perf_counter() - t_start, 4), "confirmed_best_loss": float("nan"), **summary,
    }
    ls.history.append(row)
    ls.regions.extend(regions)
    return row


def _step(task, algo, ask, tell, plan: RunPlan, ls: LoopState, state, K: int, keep_all: bool):
    """One iteration, step by step (separately jitted ask, evaluation, tell)."""
    X, state = ask(plan.key(2, ls.it), state)
    Xe = jnp.clip(X, -1.0, 1.0)
    L, G = _evaluate(task, Xe, algo)
    state = tell(state, X, L, G)
    Ln = np.asarray(L)
    top = np.argsort(Ln, kind="stable")[: min(K, Ln.size)]
    out = {"L": Ln, "top": top, "Xtop": np.asarray(Xe)[top], "diag": jax.device_get(algo.diagnostics(state))}
    if keep_all:
        out["X"] = np.asarray(Xe)
    return state, [out]


def _chunk(task, algo, plan: RunPlan, ls: LoopState, state, K: int, keep_all: bool, chunk: int, n: int):
    """Up to ``n`` iterations as one compiled program (:mod:`codescape.optim.compiled`)."""
    prog = compiled.chunk_program(task, algo, plan, chunk, K, keep_all)
    carry = compiled.Carry(ls.it, ls.restart_start, ls.restart_best, ls.since_improve)
    root2 = jax.random.fold_in(jax.random.PRNGKey(plan.seed), 2)
    state, _, outs = prog(state, carry, root2, jnp.asarray(n, jnp.int32))
    return state, compiled.unstack(outs)


def _fold(task, plan: RunPlan, ls: LoopState, outs: list[dict], points, t_start: float, callback=None) -> None:
    """Fold a chunk's iterations into the loop state: history rows, archive,
    confirmation at the confirmation points, the callback."""
    for out in outs:
        ls.evals += plan.population
        ls.it += 1
        row = _observe(ls, out, t_start, task.worst_loss)
        if ls.archive is not None and ls.evals in points:
            _confirm(task, ls, row)
        if callback is not None:
            callback(row, np.asarray(out["X"]), np.asarray(out["L"]))


def _finish(task, ls: LoopState, state, algo, record, run, copies: int = 0) -> Result:
    """The end of a run: a last confirmation if needed, the confirmed best's spread under
    ``copies`` moves the size of rounding (:func:`codescape.tasks.stability`), the files, the Result."""
    if ls.archive is not None and ls.history and not np.isfinite(ls.history[-1]["confirmed_best_loss"]):
        _confirm(task, ls, ls.history[-1])  # a run ended early (budget not a multiple) still ends confirmed
    if ls.archive is not None and copies and np.all(np.isfinite(ls.archive.best_x)):
        t0 = time.perf_counter()
        ls.stability = measure_stability(task, ls.archive.best_x[None], k=copies).row()
        ls.confirm_seconds += time.perf_counter() - t0
    _save(run, ls, state)
    res = Result(ls.best_x, ls.best_loss, ls.history, state, algo, ls.evals, record, found_loss=ls.best_loss,
                 precision=f"as found ({np.asarray(ls.best_x).dtype})", found_best_loss=ls.best_loss,
                 regions=ls.regions, confirm_seconds=ls.confirm_seconds)
    if ls.archive is not None:
        a = ls.archive
        res = dataclasses.replace(res, best_x=a.best_x, best_loss=a.best_loss, found_loss=a.best_found,
                                  precision="float64", archive_X=a.X, archive_found=a.found,
                                  archive_confirmed=a.confirmed, stability=ls.stability)
    return res


def _confirm(task: Task, ls: LoopState, row: dict) -> None:
    """Confirm the archive in float64 and record the confirmed best-so-far in ``row``."""
    t0 = time.perf_counter()
    row["confirmed_best_loss"] = ls.archive.confirm(task)
    ls.confirm_seconds += time.perf_counter() - t0


def _save(run: RunDir | None, ls: LoopState, state) -> None:
    if run is None:
        return
    arrays = ls.archive.state() if ls.archive is not None else {}
    run.save_checkpoint(state, {**ls.meta(), "stamp": ls.it}, best_x=ls.best_x, best_loss=ls.best_loss, **arrays)
    run.write_table(ls.history, HISTORY_COLUMNS)
    if ls.regions:
        run.write_table(ls.regions, REGION_COLUMNS, name="diagnostics.csv")
    if ls.archive is not None:
        a = ls.archive
        spread = {f"stability_{k}": np.asarray(v) for k, v in (ls.stability or {}).items()}
        run.save_best(a.best_x, a.best_loss, found_loss=a.best_found, precision=np.asarray("float64"),
                      found_best_x=ls.best_x, found_best_loss=ls.best_loss, **spread)
    else:
        run.save_best(ls.best_x, ls.best_loss, found_loss=ls.best_loss, precision=np.asarray("as found"))


def _resume(run: RunDir, plan: RunPlan, archive_size: int):
    """``(loop state, algorithm, state)`` from the run directory's checkpoint."""
    _, template = plan.start(0, 0)  # every restart's state has the same structure
    state, meta, arrays = run.load_checkpoint(  # older checkpoints lack some hyperparameter leaves
        template, derive=lambda m: plan.start(int(m["restart_idx"]), int(m["restart_start"]))[1])
    ls = LoopState(best_x=arrays["best_x"], best_loss=float(arrays["best_loss"]), history=meta["history"],
                   regions=meta["regions"])
    for k in LoopState.COUNTERS:
        setattr(ls, k, type(getattr(ls, k))(meta[k]))
    if "archive_X" in arrays:
        ls.archive = Archive(archive_size, plan.task.dim)
        ls.archive.load(arrays)
    algo, _ = plan.start(ls.restart_idx, ls.restart_start)
    return ls, algo, state


@with_blas_threads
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
    progress: bool = True,
    callback: Callable[[dict, np.ndarray, np.ndarray], Any] | None = None,
    stop_after: int | None = None,
    confirm: bool = True,
    archive_size: int = 16,
    compiled_loop: bool | None = None,
    confirm_points: int = 12,
    stability: int = STABILITY_K,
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
      progress: print a progress bar to stderr (default; ``False``: silent).
      callback: called as ``callback(row, X, losses)`` after every iteration with
        its history row, the evaluated (clipped) candidates ``(population, dim)``
        and their losses (numpy arrays).
      stop_after: stop after this many iterations of this call (for tests of
        resumption: it simulates a kill after a checkpoint).
      confirm: keep an archive of the ``archive_size`` best distinct designs as
        found and report the best after re-evaluating them in float64, each
        alone (:meth:`~codescape.tasks.Task.confirm`), at log-spaced points and
        at the end (:mod:`codescape.optim.archive`). ``False`` reports the
        best as found.
      archive_size: ``K``, the designs kept for confirmation.
      confirm_points: log-spaced confirmation points (at least 10 and the end;
        more give a finer confirmed best-loss-vs-evaluations curve).
      stability: at the end, the confirmed best and this many copies moved by rounding-sized
        steps are evaluated in float64 (:func:`codescape.tasks.stability`): ``Result.stability``
        and ``best.npz``'s ``stability_*`` give the loss with its spread; 0: not measured.
      compiled_loop: run the iterations between two checkpoints as one jitted
        program (:mod:`codescape.optim.compiled`); ``False`` runs ask,
        evaluation and tell as separate calls (the reference; same results).
        ``None`` (default): compiled. (A custom algorithm whose ``tell``
        calls ``jnp.linalg`` on a batch of matrices hangs in the compiled loop
        on several XLA:CPU host devices, :func:`codescape.devices.batched_lapack_ok`;
        decompose one matrix at a time there, or pass ``False``.)
      **hparams: algorithm hyperparameters (e.g. ``sigma=0.2``).

    The run limits the BLAS libraries to one thread
    (:func:`codescape.devices.blas_threads`; ``CODESCAPE_BLAS_THREADS``).
    """
    plan = plan_run(task, algo, budget, seed, population, restarts, patience, max_restart_iterations, dict(hparams))
    if compiled_loop is None:
        compiled_loop = True
    record = {**plan.record(), "confirm": bool(confirm), "archive_size": int(archive_size)}
    if confirm_points != 12:  # recorded only when changed, so older run directories still resume
        record["confirm_points"] = int(confirm_points)
    if stability != STABILITY_K:
        record["stability"] = int(stability)
    run = RunDir(out) if out is not None else None

    ls = LoopState(best_x=np.full(task.dim, np.nan), archive=Archive(archive_size, task.dim) if confirm else None)
    algo_obj, state = plan.start(0, 0)
    if run is not None:
        if resume and run.check_record(record) and run.has_checkpoint():
            ls, algo_obj, state = _resume(run, plan, archive_size)
        run.write_record(record)
    points = confirmation_points(plan.population, plan.budget, n=int(confirm_points))

    state, algo_obj = _iterate(task, plan, ls, algo_obj, state, run, points, progress, callback, stop_after,
                               compiled_loop, checkpoint_every, int(archive_size))
    return _finish(task, ls, state, algo_obj, record, run, copies=int(stability))


def _iterate(task, plan, ls, algo_obj, state, run, points, progress, callback, stop_after, compiled_loop,
             checkpoint_every, K):
    """The run's iterations until the budget is spent (restarts, chunks, checkpoints)."""
    ask, tell = jitted(algo_obj, "ask"), jitted(algo_obj, "tell")
    bar = Progress(plan.total_iterations * plan.population, progress)
    t_start = time.perf_counter() - (ls.history[-1]["wall_time"] if ls.history else 0.0)
    done_here, keep_all = 0, callback is not None
    while ls.evals + plan.population <= plan.budget:
        if stop_after is not None and done_here >= stop_after:
            bar.close()
            raise KeyboardInterrupt(f"stopped after {done_here} iterations (stop_after)")
        if _should_restart(plan, ls):
            ls.restart_idx, ls.restart_start = ls.restart_idx + 1, ls.it
            ls.restart_best, ls.since_improve = math.inf, 0
            algo_obj, state = plan.start(ls.restart_idx, ls.it)
            ask, tell = jitted(algo_obj, "ask"), jitted(algo_obj, "tell")
        if compiled_loop:
            n = min(checkpoint_every - ls.it % checkpoint_every, plan.total_iterations - ls.it,
                    stop_after - done_here if stop_after is not None else plan.total_iterations)
            state, outs = _chunk(task, algo_obj, plan, ls, state, K, keep_all, checkpoint_every, n)
        else:
            state, outs = _step(task, algo_obj, ask, tell, plan, ls, state, K, keep_all)
        _fold(task, plan, ls, outs, points, t_start, callback)
        done_here += len(outs)
        bar.update(ls.evals, ls.best_loss, ls.it)
        if ls.it % checkpoint_every == 0:
            _save(run, ls, state)
    bar.close()
    return state, algo_obj
