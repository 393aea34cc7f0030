"""The time-step check's numbers (``plan.timestep_cells``): each algorithm's best designs at its
selected setting, their float64 loss at the task's time step and at smaller ones, the rank at the
smallest, the headline's margin at each step, the designs whose loss at dt moved, and their losses
at the further factors (``plan.further_cells``), which no other number reads."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import plan as pl
from .. import definitions as sm
from ...tasks.stability import EXACT
from .context import Context

__all__ = ["timestep"]


def _compiled_for(versions: dict) -> tuple:
    """What a record's float64 program was compiled from and for: commit, platform and CPU."""
    return tuple(versions.get(k) for k in ("git_commit", "platform", "cpu", "cpu_features"))


def _checked(ctx: Context):
    """(task -> algo -> [losses per factor]), (task -> L_init per factor), the designs that moved."""
    got: dict = {}
    init: dict = {}
    differs: list = []  # designs whose loss at dt now differs from the one their cell recorded
    for c in ctx.study.timestep():
        if c.id not in ctx.results:
            continue
        row = ctx.results.row(c.id)
        losses = row.result["losses"]
        if "init" in c.extra:
            init[c.task] = losses
            continue
        got.setdefault(c.task, {}).setdefault(c.extra["design"].split("/")[2], []).append(losses)
        src = ctx.results.row(str(Path(c.extra["design"]).parent.relative_to("cells")))
        recorded = src.best_loss
        if abs(recorded - losses["1"]) > EXACT:
            differs.append({"cell": str(Path(c.extra["design"]).parent), "recorded": recorded, "now": losses["1"],
                            "other_build": _compiled_for(src.versions) != _compiled_for(row.versions)})
    return got, init, differs


def _per_algorithm(got: dict, tasks, factors, algos) -> dict:
    out: dict = {}
    for t in tasks:
        means = {a: {f: float(np.mean([r[f] for r in rs])) for f in factors} for a, rs in got.get(t, {}).items()}
        if not means:
            continue
        last = factors[-1]
        rank = {a: i + 1 for i, a in enumerate(sorted(means, key=lambda a: means[a][last]))}
        for algo in algos:
            if algo not in means:
                continue
            rs = got[t][algo]
            out.setdefault(t, {})[algo] = {
                "losses": {f: [r[f] for r in rs] for f in factors}, "rank": rank[algo], "of": len(rank),
                "mean": means[algo], "std": {f: float(np.std([r[f] for r in rs])) for f in factors},
                "moved": max(abs(r[last] - r["1"]) for r in rs)}
    return out


def _margins(out: dict, init: dict, factors) -> None:
    for t, by in out.items():
        if t not in init or "gc-pfo" not in by:
            continue
        for f in factors:
            imp = {a: float(np.mean(sm.improvement(init[t][f], v["losses"][f]))) for a, v in by.items()}
            base = {a: v for a, v in imp.items() if a in pl.BASELINES}
            if not base:
                continue
            nxt = max(base, key=base.get)
            m = sm.margin(imp["gc-pfo"], base[nxt])
            by["gc-pfo"].setdefault("margin", {})[f] = {"next": nxt, "margin": m, "L_init": init[t][f],
                                                        "improvement": imp["gc-pfo"], "next_improvement": base[nxt]}


def _further(ctx: Context, out: dict) -> list:
    """Each algorithm's designs at the check's further factors (``plan.further_cells``), beside its
    check: ``out[task][algo]["further"][f]`` = ``{"losses", "mean", "designs"}`` where measured.
    Returns the factors where any design was measured."""
    got: dict = {}
    for c in ctx.study.further():
        if c.id in ctx.results:
            algo = c.extra["design"].split("/")[2]
            got.setdefault(c.task, {}).setdefault(algo, []).append(ctx.results.row(c.id).result["losses"])
    factors = [str(int(f)) for f in ctx.sc.timestep_further]
    for t, by in got.items():
        for algo, rs in by.items():
            if algo in out.get(t, {}):
                out[t][algo]["further"] = {f: {"losses": [r[f] for r in rs], "mean": float(np.mean([r[f] for r in rs])),
                                               "designs": len(rs)} for f in factors}
    return factors if got else []


def timestep(ctx: Context) -> dict:
    """``timestep`` (task -> algo -> losses, rank, margins, the further factors' losses) and
    ``timestep_recorded_differs``."""
    got, init, differs = _checked(ctx)
    if not got:
        return {}
    factors = ["1", *(str(int(f)) for f in ctx.sc.timestep_factors)]
    out = _per_algorithm(got, ctx.tasks, factors, pl.algorithms(ctx.sc))
    _margins(out, init, factors)
    further = _further(ctx, out)
    differs.sort(key=lambda d: (abs(d["recorded"] - d["now"]), d["cell"]), reverse=True)
    best = {t: {f: min(by, key=lambda a: np.mean(by[a]["losses"][f])) for f in ("1", factors[-1])}
            for t, by in out.items()}
    return {"timestep_recorded_differs": differs, "timestep": out, "timestep_factors": factors,
            "timestep_best": best, "timestep_designs": sum(len(v) for by in got.values() for v in by.values()),
            **({"timestep_further": further} if further else {})}
