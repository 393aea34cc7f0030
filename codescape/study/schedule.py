"""The order of a batch of cells: a cell starts only once the cells it reads from have finished.

A cell's :func:`~.cells.requires` names the cells whose files it reads (a time-step check, a
stability check or a render reads a run's ``best.npz``). Within one batch handed to an
executor, :class:`Waits` holds such a cell back until those cells have finished, and gives it up
unrun when one of them failed. A cell reading from a cell that is neither finished nor in the
batch is a planning error (:class:`PlanError`), raised before anything runs and naming both.
Every executor (:class:`~.runner.InProcess`, :class:`~.ray_executor.RayExecutor` with either
storage) takes its cells through one :class:`Waits`, so none depends on how fast a cell runs.
"""

from __future__ import annotations

from pathlib import Path

from .cells import Cell, finishes, requires

__all__ = ["PlanError", "InputFailed", "Waits"]


class PlanError(ValueError):
    """The plan asks a cell to read from a cell that will not have finished before it."""


class InputFailed(RuntimeError):
    """A cell was not run: a cell it reads from failed."""


class Waits:
    """Which cells of ``cells`` may start now, given those finished under ``root``.

    Args:
      root: the study directory (a cell finished there before the batch counts as finished).
      cells: the batch, in the order to prefer.

    Raises:
      PlanError: a cell reads from a cell neither finished nor in the batch.

    No two cells can wait for each other: a reader's id holds its source's (``extra["design"]``),
    so a source cannot name its reader.
    """

    def __init__(self, root, cells: list[Cell]):
        root = Path(root)
        owner = {m.id: c.id for c in cells for m in finishes(c)}  # cell id -> the batch's cell that finishes it
        self._needs: dict[str, dict[str, str]] = {}  # cell id -> {batch cell id it waits for: file}
        for c in cells:
            needs = {}
            for rel, src in requires(c).items():
                if src in owner and owner[src] != c.id:
                    needs[owner[src]] = rel
                elif not (root / "cells" / src / "cell.json").exists():
                    raise PlanError(f"cell {c.id} reads {rel} of cell {src}, which is neither finished nor planned "
                                    "before it")
            self._needs[c.id] = needs
        self._finished: set[str] = set()
        self._failed: set[str] = set()

    def ready(self, cell: Cell) -> bool:
        """Every cell ``cell`` reads from has finished."""
        return set(self._needs[cell.id]) <= self._finished

    def lost(self, cell: Cell) -> InputFailed | None:
        """Why ``cell`` can never run (a cell it reads from failed), or None."""
        for src, rel in self._needs[cell.id].items():
            if src in self._failed:
                return InputFailed(f"cell {cell.id} was not run: it reads {rel} of cell {src}, which failed")
        return None

    def take(self, queue: list[Cell]) -> Cell | None:
        """Remove and return the first cell of ``queue`` that is ready or lost (None: all wait)."""
        for i, c in enumerate(queue):
            if self.ready(c) or self.lost(c) is not None:
                return queue.pop(i)
        return None

    def finished(self, cell: Cell) -> None:
        self._finished.add(cell.id)

    def failed(self, cell: Cell) -> None:
        """``cell`` failed (or was lost): the cells that read from it are lost too."""
        self._failed.add(cell.id)
