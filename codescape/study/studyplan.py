"""One study's plan over the cells that have finished, each piece computed once.

A :class:`StudyPlan` is a snapshot: the scale, the parts and tasks it runs, and what has
finished (``finished``: cell id -> :class:`~.results.CellResult`, as :class:`~.results.OnDisk` holds them while the
study runs and :class:`~.results.Results` when it is reported). From them it walks the
benchmark's grid extensions once per task, and takes the selection, the best designs, the
stages and every part's cells from that one walk. The runner takes a new plan after each
stage (what has finished moves); the summary takes one plan of the study's results and reads
every cell list it reports from it.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cached_property

from . import plan as pl
from . import tuning
from .cells import Cell
from .convergence import convergence_runs
from .held_out import held_out_cells
from .scales import Scale, in_order

__all__ = ["StudyPlan"]


class StudyPlan:
    """The plan of a study at ``scale`` for ``parts`` and ``tasks`` over ``finished``."""

    def __init__(self, scale: Scale, parts, tasks, finished: Mapping):
        self.scale, self.parts, self.tasks, self.finished = scale, tuple(parts), tuple(tasks), finished

    @cached_property
    def bench(self) -> dict[str, list[Cell]]:
        """task -> its benchmark's cells: the grid and its extensions past an edge, wave by wave,
        up to the first wave not yet finished (:func:`~.tuning.benchmark`)."""
        return {t: tuning.benchmark(self.scale, t, self.finished) for t in self.tasks}

    @cached_property
    def bench_tasks(self) -> list[str]:
        """The tasks whose benchmark grid stage 1 runs (so whose grid may be extended)."""
        return pl.benchmark_tasks(self.scale, self.parts, self.tasks)

    @cached_property
    def selection(self) -> tuning.Selection:
        """Each algorithm's selected setting per task, over every finished benchmark cell."""
        return tuning.selection(self.scale, self.tasks, self.finished, self.bench)

    @cached_property
    def best(self) -> dict:
        """task -> ``best.npz`` of its lowest confirmed loss among the finished benchmark cells."""
        return tuning.best_designs(self.scale, self.tasks, self.finished, self.bench)

    @cached_property
    def holding(self) -> dict:
        """task -> ``best.npz`` of its best selected design whose loss holds (:func:`~.plan.holding_designs`)."""
        return pl.holding_designs(self.scale, self.parts, self.tasks, self.selection, self.finished)

    def stage1(self) -> list[Cell]:
        return pl.stage1(self.scale, self.parts, self.tasks)

    def wave(self, failed=()) -> list[Cell]:
        """The benchmark cells of :attr:`bench_tasks` that are neither finished nor in ``failed``:
        the grid extension's next wave once stage 1 has finished."""
        return [c for t in self.bench_tasks for c in self.bench[t] if c.id not in self.finished and c.id not in failed]

    def benchmark_done(self) -> dict:
        """cell id -> record of every finished benchmark cell of :attr:`bench_tasks`."""
        return {c.id: self.finished[c.id].record for t in self.bench_tasks for c in self.bench[t] if c.id in self.finished}

    def stage2(self) -> list[Cell]:
        return pl.stage2(self.scale, self.parts, self.tasks, self.selection)

    def stage3(self) -> list[Cell]:
        return pl.stage3(self.scale, self.parts, self.tasks, self.best, self.holding)

    def exploration(self) -> list[Cell]:
        """The runs whose kept designs the t-SNE reads (:func:`~.plan.exploration_cells`)."""
        return pl.exploration_cells(self.scale, self.finished, self.selection.best)

    @cached_property
    def planned(self) -> dict[str, list[Cell]]:
        """part -> every cell of the study's plan for it as it stands: stage 1, the benchmark grids'
        extensions so far, and stages 2 and 3 for the current selection (which moves while the
        benchmark runs). The whole plan is the union over the parts."""
        sc, parts, tasks, sel = self.scale, self.parts, self.tasks, self.selection
        out = {}
        for p in (pl.PLAN[name] for name in in_order(parts)):
            grids = p.grids(sc, tasks)
            cells = p.stage1(sc, tasks) + [c for t in grids for c in tuning.benchmark_cells(sc, t)]
            cells += [c for t in grids for c in self.bench[t]]
            cells += p.stage2(sc, parts, tasks, sel) + p.stage3(sc, tasks, self.best, self.holding)
            out[p.name] = list({c.id: c for c in cells}.values())
        return out

    # the cells of each section the summary reports, from the one selection
    def efficiency(self, task: str) -> list[Cell]:
        return pl.efficiency_cells(self.scale, [task], self.selection)

    def bounds(self, task: str) -> list[Cell]:
        return pl.bounds_cells(self.scale, task, self.selection)

    def timestep(self) -> list[Cell]:
        return pl.timestep_cells(self.scale, self.tasks, self.selection)

    def further(self) -> list[Cell]:
        return pl.further_cells(self.scale, self.tasks, self.selection)

    def stability(self) -> list[Cell]:
        return pl.stability_cells(self.scale, self.parts, self.tasks, self.selection)

    @cached_property
    def held_out(self) -> list[Cell]:
        """The held-out part's runs and their checks (:func:`~.held_out.held_out_cells`)."""
        return held_out_cells(self.scale, self.tasks, self.selection)

    @cached_property
    def convergence(self) -> dict[int, list[Cell]]:
        """factor -> the convergence part's runs at that step (:func:`~.convergence.convergence_runs`)."""
        return convergence_runs(self.scale, self.tasks, self.selection)
