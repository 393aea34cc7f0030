"""The ``convergence`` part's numbers: each candidate time step's designs, found searching at it
and evaluated again four times finer, with the rule's verdict (:mod:`~..convergence`)."""

from __future__ import annotations

from .. import convergence as cv
from ..checks import spread_cell
from .context import Context
from .stability import unstable

__all__ = ["convergence"]


def _design(ctx: Context, run) -> dict | None:
    """A run's design with its loss four times finer and its spread, once all three have finished."""
    fine, spread = cv.finer_cell(run), spread_cell(ctx.sc, run)
    if not all(c.id in ctx.results for c in (run, fine, spread)):
        return None
    r = ctx.results.row(run.id)
    return {"algo": run.algo, "seed": run.seed, "cell": run.id, "found": r.best_loss,
            "finer": float(ctx.results.row(fine.id).result["losses"][str(cv.FINER)]),
            "chaotic": unstable(ctx.results.row(spread.id).result)}


def convergence(ctx: Context) -> dict:
    """``convergence``: task -> ``{"factors": {k: {"designs", "planned", "verdict"}}, "converged"}``:
    per candidate factor ``k`` the designs measured (algorithm, seed, cell, loss ``found`` at
    ``dt / k``, loss ``finer`` at ``dt / 4k``, ``chaotic``), how many were planned, and the rule's
    verdict on them (:func:`~..convergence.step_verdict`); ``converged``: the task's converged step
    (:func:`~..convergence.converged_step`) once the designs it rests on are measured, else None. ``convergence_finer``: the factor of the re-evaluation."""
    out: dict = {}
    for k, runs in ctx.study.convergence.items():
        for t in dict.fromkeys(c.task for c in runs):
            mine = [c for c in runs if c.task == t]
            designs = [d for d in (_design(ctx, c) for c in mine) if d is not None]
            row = {"designs": designs, "planned": len(mine)}
            if designs:
                row["verdict"] = cv.step_verdict([d["found"] for d in designs], [d["finer"] for d in designs],
                                                 [d["chaotic"] for d in designs])
            out.setdefault(t, {"factors": {}})["factors"][str(k)] = row
    for got in out.values():
        got["converged"] = _converged(got["factors"])
    return {"convergence": out, "convergence_finer": cv.FINER} if out else {}


def _converged(rows: dict) -> dict | None:
    """The converged step once the rule can name it: the smallest factor whose step holds, every
    smaller one measured in full and failing; or, every factor measured and none holding, the
    rule's choice among them. None while a step it depends on is still being measured."""
    measured = {}
    for k in sorted(rows, key=int):
        r = rows[k]
        if not r["designs"] or len(r["designs"]) < r["planned"]:
            return None
        measured[int(k)] = r["verdict"]
        if r["verdict"]["holds"]:
            break
    return cv.converged_step(measured)
