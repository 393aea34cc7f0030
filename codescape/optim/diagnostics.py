"""Per-iteration diagnostics of a run: an algorithm's per-region numbers, summarised.

An algorithm reports ``{name: (R,) array}`` from :meth:`Algorithm.diagnostics`
(GC-PFO and PFO: see :mod:`codescape.optim.pfo`); the loop adds the fraction of
diverged evaluations (a non-finite loss or the task's ``worst_loss``). Each
iteration gives one summary for the history and one row per region for the
region table ``diagnostics.csv``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SUMMARY_COLUMNS", "REGION_COLUMNS", "failed", "summarise"]

#: history columns: how each per-region number is summarised over the regions
SUMMARY = {"survivors": np.mean, "ed": np.median, "lam_max": np.max, "step_rms": np.mean, "on_bounds": np.mean,
           "frozen": np.sum, "nonfinite": np.sum, "reseeded": np.sum, "trust": np.mean}
SUMMARY_COLUMNS = ["survivors", "ed", "lam_max", "step_rms", "on_bounds", "diverged", "frozen", "nonfinite", "reseeded",
                   "trust"]
REGION_COLUMNS = ["iteration", "region", "survivors", "ed", "lam_max", "step_rms", "on_bounds", "diverged", "frozen",
                  "nonfinite", "reseeded", "trust"]


def failed(losses, worst_loss) -> np.ndarray:
    """Evaluations that failed: a non-finite loss, or the task's ``worst_loss`` or above."""
    L = np.asarray(losses)
    bad = ~np.isfinite(L)
    if worst_loss is not None:
        bad |= L >= worst_loss
    return bad


def summarise(diag: dict, losses, worst_loss, iteration: int) -> tuple[dict, list[dict]]:
    """``(history fields, region rows)`` of one iteration."""
    bad = failed(losses, worst_loss)
    row = {k: float("nan") for k in SUMMARY_COLUMNS}
    row["diverged"] = float(bad.mean())
    if not diag:
        return row, []
    d = {k: np.asarray(v, np.float64) for k, v in diag.items()}
    R = len(next(iter(d.values())))
    per_region = bad.reshape(R, -1).mean(axis=1) if bad.size % R == 0 else np.full(R, np.nan)
    for k, fn in SUMMARY.items():
        if k in d:
            v = d[k][np.isfinite(d[k])]
            row[k] = float(fn(v)) if v.size else float("nan")
    regions = [
        {"iteration": iteration, "region": r, **{k: float(d[k][r]) for k in SUMMARY if k in d},
         "diverged": float(per_region[r])}
        for r in range(R)
    ]
    return row, regions
