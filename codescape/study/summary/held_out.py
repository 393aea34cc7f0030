"""The ``held-out`` part's numbers: each algorithm at its selected setting on the seeds no
selection saw, with the spread and the time-step check of each of its best designs."""

from __future__ import annotations

from .. import definitions as sm
from .. import plan as pl
from .context import Context
from .stability import unstable

__all__ = ["held_out"]


def _checks(ctx: Context, kind: str) -> dict:
    """design (``best.npz``) -> the result of the finished held-out check of ``kind``."""
    return {c.extra["design"]: ctx.results.row(c.id).result for c in ctx.study.held_out
            if c.kind == kind and c.id in ctx.results}


def held_out(ctx: Context) -> dict:
    """``held_out``: task -> algorithm -> its selected setting (``hparams``, ``population``),
    the held-out ``seeds`` run so far with their confirmed best ``losses`` and ``cells``, their
    ``mean`` and ``median`` (:func:`~..definitions.held_out_stats`), the selection's mean on the
    tuning seeds beside them (``selected_mean``), how many of its designs are ``unstable`` of those
    ``measured`` (the stability spread) and, per time-step factor, the designs' losses there
    (``timestep``); ``held_out_winners``: task -> the algorithm of the lowest mean and of the
    lowest median; ``held_out_margins``: task -> GC-PFO's margin over the next best of the paper's
    baselines on the held-out seeds, on the mean and on the median, each with its interval and
    leave-one-seed-out range (:func:`~..definitions.robust_margin`); ``held_out_seeds``: the scale's."""
    spread, steps = _checks(ctx, "stability"), _checks(ctx, "timestep")
    out: dict = {}
    for c in (c for c in ctx.study.held_out if c.kind == "optimize" and c.id in ctx.results):
        row = out.setdefault(c.task, {}).setdefault(c.algo, {
            "hparams": c.hparams, "population": c.population, "seeds": [], "losses": [], "cells": [],
            "selected_mean": ctx.sel[(c.task, c.algo)]["mean"], "unstable": 0, "measured": 0, "timestep": {}})
        row["seeds"].append(c.seed)
        row["losses"].append(ctx.results.row(c.id).best_loss)
        row["cells"].append(c.id)
        if (r := spread.get(c.best)) is not None:
            row["measured"] += 1
            row["unstable"] += unstable(r)
        for f, L in steps.get(c.best, {}).get("losses", {}).items():
            row["timestep"].setdefault(f, []).append(L)
    winners = {}
    for t, algos in out.items():
        for row in algos.values():
            row.update(sm.held_out_stats(row["losses"]))
        winners[t] = {k: min(algos, key=lambda a: algos[a][k]) for k in ("mean", "median")}
    return {"held_out": out, "held_out_winners": winners, "held_out_margins": _margins(ctx, out),
            "held_out_seeds": list(ctx.sc.held_out_seeds)}


def _margins(ctx: Context, out: dict) -> dict:
    """task -> ``{"mean", "median"}``: GC-PFO's robust margin on the held-out seeds, where GC-PFO,
    a paper baseline and ``L_init`` are there."""
    got = {}
    for t, algos in out.items():
        per = {a: dict(zip(r["seeds"], r["losses"])) for a, r in algos.items() if a == "gc-pfo" or a in pl.BASELINES}
        if "gc-pfo" in per and len(per) > 1 and t in ctx.init:
            gc = per.pop("gc-pfo")
            got[t] = {stat: sm.robust_margin(ctx.init[t]["L_init"], gc, per, stat) for stat in ("mean", "median")}
    return got
