"""A run's plan: what :func:`codescape.optim.optimize` (and each run of ``optimize_many``) was
asked to do, checked and with its defaults resolved, before any iteration runs."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import numpy as np

from .. import io as cio
from ..config import to_dict
from ..tasks.base import Task
from .base import Algorithm, start
from .registry import check_algorithm, default_population, make

__all__ = ["RunPlan", "plan_run"]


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
        return a, start(a, self.key(1, restart_idx), self.task.dim, np.asarray(self.task.space.morphology))

    def record(self) -> dict:
        base = self.base
        return {
            "task": self.task.name,
            "task_config": to_dict(self.task.config),
            "time_step": self.task.time_step,  # the step its designs are searched and confirmed at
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



def plan_run(task, algo, budget, seed, population, restarts, patience, max_restart_iterations, hparams) -> RunPlan:
    """Check the algorithm and its settings (:func:`check_algorithm`), then resolve defaults
    and validate the run: the task's population unless the caller set one
    (``population=``, a ``population`` keyword, or an Algorithm instance's own). The
    planned ``iterations`` come from the budget; one set on the algorithm must agree."""
    check_algorithm(algo, hparams)
    own = hparams.pop("population", None) if isinstance(algo, str) else algo.population
    if population is not None and own is not None and int(own) != int(population):
        raise ValueError(f"population={population} and the algorithm's population={own} differ; set one")
    population = population if population is not None else own
    if population is None:
        population = default_population(task, algo if not isinstance(algo, str) else make(algo, **hparams))
    population = int(population)
    budget = int(100 * population if budget is None else budget)
    if budget < 1:
        raise ValueError(f"budget must be a positive number of loss evaluations, got {budget}")
    if budget < population:
        raise ValueError(f"budget ({budget}) is below one population ({population} evaluations per iteration)")
    if patience < 1 or max_restart_iterations < 1:
        raise ValueError("patience and max_restart_iterations must be >= 1")
    plan = RunPlan(task, None, int(seed), budget, population, bool(restarts), int(patience), int(max_restart_iterations))
    iters = plan.iterations_from(0)
    given = hparams.pop("iterations", None) if isinstance(algo, str) else algo.iterations
    if given is not None and int(given) != iters:
        how = f"budget {budget} // population {population}" + (
            f", at most max_restart_iterations={max_restart_iterations} per restart" if restarts else "")
        raise ValueError(f"iterations={given} was set on the algorithm, but this run plans {iters} ({how}); "
                         "leave iterations unset, or change the budget")
    if isinstance(algo, str):
        base = make(algo, population=population, iterations=iters, **hparams)
    else:
        base = dataclasses.replace(algo, population=population, iterations=iters)
    return dataclasses.replace(plan, base=base)
