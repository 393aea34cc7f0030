"""What a run returns, and its progress bar."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .base import Algorithm

__all__ = ["Result", "Progress"]


@dataclass
class Result:
    """Outcome of :func:`optimize`.

    Attributes:
      best_x: ``(dim,)`` the best *confirmed* design (normalised box; as
        evaluated): the lowest float64 loss among the run's archive of the best
        distinct designs as found (:mod:`codescape.optim.archive`). NaN if the
        run never found a finite loss.
      best_loss: its float64 loss (``inf`` if none was finite).
      found_loss: the same design's loss as found during the search.
      precision: what ``best_loss`` is: ``"float64"`` (confirmed) or, with
        ``confirm=False``, the search's own dtype (as found).
      found_best_loss: the lowest loss seen during the search (as found; it is
        biased low by rounding on chaotic tasks, so it is not the headline).
      history: one dict per iteration with ``HISTORY_COLUMNS``;
        ``confirmed_best_loss`` is set at the confirmation points (log-spaced
        in evaluations, and the end) and NaN elsewhere.
      archive_X, archive_found, archive_confirmed: the run's archive at the
        end: ``(K, dim)`` best distinct designs as found, their as-found and
        float64 losses (None with ``confirm=False``).
      confirm_seconds: wall time spent confirming.
      stability: the confirmed best's loss with its spread (:func:`codescape.tasks.stability`:
        ``loss``, ``median``, ``low``, ``high``, ``diverged``, ``eps``, ``k``, ``seed``); None with
        ``confirm=False``, ``stability=0`` or no finite best.
      regions: per-region diagnostics, one dict per region and iteration
        (``diagnostics.REGION_COLUMNS``; empty for algorithms without regions).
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
    found_loss: float = math.inf
    precision: str = "float64"
    found_best_loss: float = math.inf
    regions: list[dict] = field(default_factory=list)
    confirm_seconds: float = 0.0
    archive_X: np.ndarray | None = None
    archive_found: np.ndarray | None = None
    archive_confirmed: np.ndarray | None = None
    stability: dict | None = None

    def column(self, name: str) -> np.ndarray:
        return np.asarray([row[name] for row in self.history])

    @property
    def frozen_region_iterations(self) -> tuple[int, int]:
        """``(frozen, all)`` region-iterations: how often a region's gradients were all zero
        (under the literal ``zero_grad="keep"`` it did not move), of all regions x iterations."""
        return int(sum(r.get("frozen", 0) for r in self.regions)), len(self.regions)

    @property
    def refused_moves(self) -> int:
        """Particle moves that were not finite and so were not taken (``diagnostics.nonfinite``)."""
        v = [r.get("nonfinite") for r in self.regions]
        return int(sum(x for x in v if x is not None and np.isfinite(x)))


class Progress:
    """A one-line progress bar on stderr: evaluations, best loss, rate, ETA.

    The rate and the ETA are measured from the first update on, so the first step's compile
    does not count in them; until a second update there is no rate, and the bar says so. The
    line is redrawn at most every ``every`` seconds (and at the end)."""

    def __init__(self, total: int, enabled: bool, every: float = 0.5):
        self.total, self.enabled, self.t0, self.every = total, enabled, time.perf_counter(), every
        self.first: tuple[float, int] | None = None  # (time, evaluations) of the first update
        self.drawn = -math.inf

    def rate(self, evals: int, now: float) -> float | None:
        """Evaluations per second since the first update (None before a second one)."""
        if self.first is None:
            self.first = (now, evals)
            return None
        t1, e1 = self.first
        return (evals - e1) / (now - t1) if now > t1 and evals > e1 else None

    def update(self, evals: int, best: float, it: int):
        if not self.enabled:
            return
        now = time.perf_counter()
        rate = self.rate(evals, now)
        if now - self.drawn < self.every and evals < self.total:
            return
        self.drawn = now
        frac = evals / self.total
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        speed = (f"{rate:,.0f} evals/s  eta {(self.total - evals) / rate:.0f}s" if rate else
                 f"first step {now - self.t0:.0f}s (compile included)")
        sys.stderr.write(f"\r[{bar}] {evals}/{self.total} evals  it {it}  best {best:.5g}  {speed} ")
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")
