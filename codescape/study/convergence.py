"""When a time step counts as converged for a task: the rule, fixed before any measurement.

A candidate step is ``dt / k`` (``k`` a refinement factor of :func:`codescape.tasks.refined`,
the same span of time). The designs it is judged on are the best designs the study's
algorithms find *searching at that step* (a design found at ``dt / 2`` can exploit
``dt / 2``), one per algorithm and seed. Each is evaluated again :data:`FINER` times finer,
at ``dt / (FINER k)``, and its **change** is ``|L_finer - L| / |L|``, ``L`` its confirmed
loss at the step it was found at (``0`` where both are ``0``; infinite where the finer
loss is not finite or ``L`` is ``0`` and the finer one is not).

The step **holds** when

* the median change over its designs is at most :data:`MEDIAN_TOL` (2%), and
* no design changes by more than :data:`MAX_TOL` (10%) unless its stability spread marks it
  chaotic (a spread beyond :data:`~codescape.tasks.stability.TOLERANCE` or a diverged copy):
  a chaotic design's loss moves under any perturbation, a step's among them.

The task's **converged step** is the largest candidate step that holds (the cheapest). Where
none holds, that is a finding, not a failure: the converged step is then the one at which the
most designs change by at most :data:`MEDIAN_TOL` (ties: the larger step), reported with
``holds = False``.

The ``convergence`` part (codescape, not the paper's) makes the measurement as cells of the
study (:func:`convergence_cells`): every algorithm of the study at its selected setting, searching
at each of ``Scale.convergence_factors``, with the time-step check of its best design
:data:`FINER` times finer and its stability spread. At factor 1 the runs are the benchmark's own.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .cells import Cell
from .checks import refined_cell, spread_cell
from .scales import Scale
from .tuning import Selection, algorithms

__all__ = ["MEDIAN_TOL", "MAX_TOL", "FINER", "change", "step_verdict", "converged_step", "convergence_runs",
           "convergence_cells"]

#: the median change a converged step allows
MEDIAN_TOL = 0.02
#: the change no design of a converged step exceeds, unless its spread marks it chaotic
MAX_TOL = 0.10
#: how much finer than the candidate step each design is evaluated again
FINER = 4


def change(found: float, finer: float) -> float:
    """``|finer - found| / |found|``, a design's relative change a step finer (the module's cases)."""
    found, finer = float(found), float(finer)
    if not math.isfinite(finer) or not math.isfinite(found):
        return math.inf
    if found == 0.0:
        return 0.0 if finer == 0.0 else math.inf
    return abs(finer - found) / abs(found)


def step_verdict(found: Sequence[float], finer: Sequence[float], chaotic: Sequence[bool]) -> dict:
    """The rule on one candidate step's designs.

    Args:
      found: each design's confirmed loss at the step it was found at.
      finer: its loss :data:`FINER` times finer.
      chaotic: whether its stability spread marks it chaotic.
    Returns:
      ``{"changes", "median", "within", "designs", "outliers", "holds"}``: each design's change,
      their median, how many are within :data:`MEDIAN_TOL`, how many designs, the indices of those
      beyond :data:`MAX_TOL` and not chaotic, and whether the step holds.
    """
    if not (len(found) == len(finer) == len(chaotic)) or not found:
        raise ValueError(f"one loss, finer loss and chaos mark per design; got {len(found)}, {len(finer)}, "
                         f"{len(chaotic)}")
    changes = [change(a, b) for a, b in zip(found, finer)]
    median = float(np.median(changes))
    outliers = [i for i, (c, ch) in enumerate(zip(changes, chaotic)) if c > MAX_TOL and not ch]
    return {"changes": changes, "median": median, "within": sum(c <= MEDIAN_TOL for c in changes),
            "designs": len(changes), "outliers": outliers, "holds": median <= MEDIAN_TOL and not outliers}


def converged_step(verdicts: Mapping[int, dict]) -> dict:
    """The converged step among the candidates' verdicts (refinement factor -> :func:`step_verdict`):
    ``{"factor", "holds"}``, the smallest factor whose step holds, else the one with the largest
    share of designs within :data:`MEDIAN_TOL` (ties: the smaller factor) with ``holds`` False."""
    if not verdicts:
        raise ValueError("no candidate step to choose from")
    held = sorted(k for k, v in verdicts.items() if v["holds"])
    if held:
        return {"factor": held[0], "holds": True}
    best = max(sorted(verdicts), key=lambda k: verdicts[k]["within"] / verdicts[k]["designs"])
    return {"factor": best, "holds": False}


def _config(scale: Scale, task: str, factor: int) -> dict:
    """The scale's configuration of ``task`` at a ``factor`` times smaller time step."""
    from .. import tasks as tk

    return dict(scale.tasks[task]) if factor == 1 else tk.refined(task, int(factor), **scale.tasks[task])


def convergence_runs(scale: Scale, tasks, sel: Selection) -> dict[int, list[Cell]]:
    """factor -> every algorithm of the study at its selected setting on each task of the time-step
    check, searching at ``dt / factor`` (``Scale.convergence_seeds``, ``convergence_budget``)."""
    seeds = scale.convergence_seeds if scale.convergence_seeds is not None else scale.seeds
    checked = scale.timestep_checked()
    out = {}
    for k in scale.convergence_factors:
        cells = []
        for t in (t for t in tasks if t in checked):
            budget = (scale.convergence_budget or {}).get(t) or scale.budget[t]
            # the benchmark's own runs at factor 1 (those of the exploration task keep their designs)
            own = k == 1 and budget == scale.budget[t] and t == scale.exploration_task
            config = _config(scale, t, k)
            for algo in algorithms(scale):
                best = sel.get(t, algo)
                if best is not None:
                    cells += [Cell("optimize", t, dict(config), algo, dict(best["hparams"]), int(s), int(budget),
                                   best["population"], keep=scale.exploration_keep if own else 0,
                                   extra={"refined": int(k)} if k != 1 else {}) for s in seeds]
        out[int(k)] = cells
    return out


def finer_cell(run: Cell) -> Cell:
    """``run``'s best design :data:`FINER` times finer than the step it was found at."""
    return refined_cell(run, [FINER])


def convergence_cells(scale: Scale, tasks, sel: Selection) -> list[Cell]:
    """The runs of :func:`convergence_runs` and the checks of their best designs: the loss
    :data:`FINER` times finer (:func:`finer_cell`) and the stability spread, each run followed by
    its checks. A check reads its run's ``best.npz``, so it starts once the run has finished."""
    # each run's checks right after it, so that a study stopped part-way has whole designs to judge
    return [c for cs in convergence_runs(scale, tasks, sel).values() for run in cs
            for c in (run, finer_cell(run), spread_cell(scale, run))]

