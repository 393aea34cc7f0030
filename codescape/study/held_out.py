"""The ``held-out`` part's cells (codescape, beyond the paper): every algorithm of the study at
its selected setting on seeds that no selection saw (``Scale.held_out_seeds``), each best design
float64-confirmed by its run, with its stability spread and its time-step check.

The selection of each algorithm is made on ``Scale.seeds``; these runs are its reading on fresh
seeds, through the same cells as every other part, so that a variant, a peer or a user's
``--algorithm`` is measured the same way.
"""

from __future__ import annotations

from .cells import Cell
from .checks import spread_cell, timestep_cell
from .scales import Scale
from .tuning import Selection, algorithms, run_cell

__all__ = ["held_out_runs", "held_out_cells"]


def held_out_runs(scale: Scale, tasks, sel: Selection) -> list[Cell]:
    """Each algorithm of the study at its selected setting on each task, every held-out seed."""
    out = []
    for t in tasks:
        for algo in algorithms(scale):
            best = sel.get(t, algo)
            if best is not None:
                out += [run_cell(scale, t, algo, best["hparams"], s, population=best["population"])
                        for s in scale.held_out_seeds]
    return out


def held_out_cells(scale: Scale, tasks, sel: Selection) -> list[Cell]:
    """The runs (:func:`held_out_runs`) and the checks of their best designs: the stability
    spread (``stability_k`` copies) and, on the tasks of the time-step check
    (:meth:`~.scales.Scale.timestep_checked`), that check. A check reads its run's ``best.npz``, so it starts once the run has
    finished (:class:`~.schedule.Waits`)."""
    runs = held_out_runs(scale, tasks, sel)
    checks = [spread_cell(scale, c) for c in runs]
    checked = scale.timestep_checked()
    checks += [timestep_cell(scale, c) for c in runs if c.task in checked]
    return runs + checks
