"""The checks of a run's best design, one cell each over its ``best.npz``: its stability spread
and its time-step check. The stability and time-step parts and the held-out part make them alike."""

from __future__ import annotations

from .cells import Cell
from .scales import Scale

__all__ = ["spread_cell", "timestep_cell", "refined_cell"]


def spread_cell(scale: Scale, run: Cell) -> Cell:
    """``run``'s best design and ``scale.stability_k`` copies moved by ``scale.stability_eps``."""
    extra = {"k": int(scale.stability_k), "eps": float(scale.stability_eps)}
    return Cell("stability", run.task, dict(run.task_config), seed=run.seed, extra={"design": run.best, **extra})


def timestep_cell(scale: Scale, run: Cell) -> Cell:
    """``run``'s best design at each of ``scale.timestep_factors`` times smaller time steps."""
    return refined_cell(run, scale.timestep_factors)


def refined_cell(run: Cell, factors) -> Cell:
    """``run``'s best design at each of ``factors`` times smaller time steps than its run's."""
    return Cell("timestep", run.task, dict(run.task_config), seed=int(run.seed),
                extra={"design": run.best, "factors": [int(f) for f in factors]})
