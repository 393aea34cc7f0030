"""The top-K archive of distinct designs a run found, and their float64 confirmation.

The locomotion dynamics are chaotic near good gaits: float32 losses depend on
rounding, even on the compiled batch shape, and the minimum over thousands of
evaluations is biased towards lucky rounding (a winner's curse). So a run keeps
the ``K`` best distinct designs *as found* and re-evaluates them in float64,
each alone (:meth:`codescape.tasks.Task.confirm`); the best *confirmed* design
is what a run reports.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Archive", "confirmation_points"]


def confirmation_points(population: int, budget: int, n: int = 12) -> list[int]:
    """Evaluation counts (multiples of ``population``) at which a run confirms its
    archive: ``n`` log-spaced points from the first iteration to the budget, and the end."""
    iters = max(1, budget // population)
    pts = set(np.round(np.geomspace(1, iters, num=min(n, iters))).astype(int).tolist())
    if len(pts) < min(10, iters):  # short runs: rounding merged points; fill in linearly
        pts |= set(np.round(np.linspace(1, iters, 10)).astype(int).tolist())
    return sorted({int(p) * population for p in pts} | {iters * population})


class Archive:
    """The ``size`` lowest-loss distinct designs seen, with float64 confirmations.

    Args:
      size: designs kept (``K``).
      dim: design dimension.
    """

    def __init__(self, size: int, dim: int):
        if size < 1:
            raise ValueError(f"archive size must be >= 1, got {size}")
        self.size, self.dim = int(size), int(dim)
        self.X = np.zeros((0, dim))
        self.found = np.zeros(0)  # as-found losses
        self.confirmed = np.zeros(0)  # float64 losses (nan: not yet confirmed)
        self.best_x = np.full(dim, np.nan)  # best confirmed so far (it may have left the archive)
        self.best_loss = math.inf
        self.best_found = math.inf  # as-found loss of best_x

    def add(self, X, losses) -> None:
        """Offer one iteration's evaluated designs ``(P, dim)`` and losses ``(P,)``."""
        X, L = np.asarray(X, np.float64), np.asarray(losses, np.float64)
        ok = np.isfinite(L)
        X, L = X[ok], L[ok]
        if L.size == 0:
            return
        take = np.argsort(L, kind="stable")[: self.size]
        allX = np.concatenate([self.X, X[take]])
        allL = np.concatenate([self.found, L[take]])
        allC = np.concatenate([self.confirmed, np.full(take.size, np.nan)])
        order = np.argsort(allL, kind="stable")
        _, first = np.unique(allX[order], axis=0, return_index=True)
        keep = order[np.sort(first)][: self.size]
        self.X, self.found, self.confirmed = allX[keep], allL[keep], allC[keep]

    def confirm(self, task) -> float:
        """Confirm the not yet confirmed entries in float64; return the best confirmed loss so far."""
        todo = np.flatnonzero(np.isnan(self.confirmed))
        if todo.size:
            self.confirmed[todo] = task.confirm(self.X[todo])
        ok = np.isfinite(self.confirmed)
        if ok.any():
            j = np.flatnonzero(ok)[np.argmin(self.confirmed[ok])]
            if self.confirmed[j] < self.best_loss:
                self.best_loss, self.best_x, self.best_found = float(self.confirmed[j]), self.X[j].copy(), float(self.found[j])
        return self.best_loss

    def state(self) -> dict:
        """The archive as arrays (for checkpoints)."""
        return {"archive_X": self.X, "archive_found": self.found, "archive_confirmed": self.confirmed,
                "confirmed_x": self.best_x, "confirmed_loss": self.best_loss, "confirmed_found": self.best_found}

    def load(self, arrays: dict) -> None:
        self.X, self.found, self.confirmed = arrays["archive_X"], arrays["archive_found"], arrays["archive_confirmed"]
        self.best_x, self.best_loss = arrays["confirmed_x"], float(arrays["confirmed_loss"])
        self.best_found = float(arrays["confirmed_found"])
