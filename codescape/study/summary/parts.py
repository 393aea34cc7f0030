"""The numbers of the parts after the benchmark: sample efficiency, exploration, the ablation
(and each variant's own), and the best co-designs."""

from __future__ import annotations

import numpy as np

from .. import plan as pl
from .. import definitions as sm
from ..cells import cell_file
from ..names import label
from ..paper import PAPER
from .context import Context

__all__ = ["efficiency", "exploration", "ablation", "designs"]


def efficiency(ctx: Context, bench: dict) -> dict:
    """Per task and baseline: the evaluations / B it needed to reach GC-PFO's mean final loss."""
    sc = ctx.sc
    eff, targets, gc_cells = {}, {}, {}
    for t in [t for t in ctx.tasks if sc.efficiency_tasks is None or t in sc.efficiency_tasks]:
        gc = bench.get(t, {}).get("selection", {}).get("gc-pfo")
        if gc is None:
            continue
        targets[t] = float(gc["mean"])
        gc_cells[t] = [r.id for r in ctx.config_rows(t, "gc-pfo", ctx.sel[(t, "gc-pfo")])]
        for algo in pl.compared(sc):
            rows = ctx.of([c for c in ctx.study.efficiency(t) if c.algo == algo])
            if not rows:
                continue
            f = sm.efficiency_factor([r.curve for r in rows], targets[t], sc.budget[t])
            paper = PAPER["efficiency"].get(algo) if t == PAPER["efficiency_task"] else None
            eff.setdefault(t, {})[algo] = {**f, "seeds": [r.seed for r in rows], "cells": [r.id for r in rows],
                                           "paper": paper}
    return {"efficiency": eff, "efficiency_targets": targets, "efficiency_gc_pfo_cells": gc_cells,
            "efficiency_paper_task": PAPER["efficiency_task"]}


def exploration(ctx: Context) -> dict:
    """The runs whose kept designs the t-SNE shows."""
    cells = [c for c in ctx.study.exploration() if c.id in ctx.results
             and (ctx.results.row(c.id).dir / "explored.npz").exists()]
    return {"exploration": {"task": ctx.sc.exploration_task, "keep": ctx.sc.exploration_keep,
                            "cells": [c.id for c in cells]}}


def _stats(Li: float, rows) -> dict:
    L = [r.best_loss for r in rows]
    return {"mean": float(np.mean(L)), "std": float(np.std(L)), "improvement": float(np.mean(sm.improvement(Li, L))),
            "cells": [r.id for r in rows]}


def _variant_ablation(ctx: Context, rows, Li, base_hp) -> dict:
    """Each variant's own ablation (``plan.variant_ablation``): every row's numbers and gap to the variant."""
    out = {}
    for v in pl.VARIANTS:
        groups = {row: [r for r in rows if r.algo == algo and r.hparams == {**base_hp, **hp}]
                  for row, algo, hp in pl.variant_ablation(v)}
        if Li is None or not groups["variant"]:
            continue
        got = {k: _stats(Li, g) for k, g in groups.items() if g}
        for k, g in got.items():
            g["gap"] = None if k == "variant" else sm.gap(got["variant"]["improvement"], g["improvement"])
        out[v] = {"options": pl.variant_options(v), "rows": got}
    return out


def ablation(ctx: Context) -> dict:
    """GC-PFO against PFO and its ablations on the ablation task: gaps, as the paper's."""
    sc, t = ctx.sc, ctx.sc.ablation_task
    rows = ctx.of(pl.ablation_cells(sc))
    base_hp = {"particles": sc.particles, "sigma": sc.sigma}
    by: dict = {}
    for r in rows:
        if r.hparams == base_hp and r.algo in pl.ABLATIONS:
            by.setdefault(r.algo, []).append(r)
    Li = ctx.init.get(t, {}).get("L_init")
    groups, gaps = {}, {}
    if Li is not None and "gc-pfo" in by:
        kp = [r for r in rows if r.algo == "gc-pfo-no-p2" and r.hparams == {**base_hp, **pl.NO_P2_FROM_P}]
        labelled = [(a, label(a), by[a]) for a in pl.ABLATIONS if a in by]
        labelled += [("gc-pfo-no-p2-from-p", f"GC-PFO w/o P2, k from P = {sc.particles} (codescape)", kp)] if kp else []
        imp_gc = _stats(Li, by["gc-pfo"])["improvement"]
        for key, name, g in labelled:
            groups[key] = {"label": name, **_stats(Li, g), "paper": PAPER["ablation_gap"].get(key)}
            groups[key]["gap"] = sm.gap(imp_gc, groups[key]["improvement"]) if key != "gc-pfo" else None
            if key != "gc-pfo":
                gaps[key] = groups[key]["gap"]
    variants = _variant_ablation(ctx, rows, Li, base_hp)
    budget = sc.ablation_budget or sc.budget[t]
    out = {"ablation_gap": gaps, "ablation": {
        "task": t, "L_init": Li, "rows": groups, "budget": budget, "iterations": budget // ctx.population(t),
        "dim": ctx.dim(t), "particles": sc.particles, "seeds": len(sc.seeds),
        "curves": {a: [r.id for r in g] for a, g in by.items()}, "variants": variants}}
    if variants:
        out["variant_ablation"] = {v: {k: g["improvement"] for k, g in d["rows"].items()} for v, d in variants.items()}
    return out


def designs(ctx: Context) -> dict:
    """Each task's best confirmed design and its best design whose loss holds (at the smallest
    time step, and under moves the size of rounding), as rendered, with its losses at the
    refined time steps and its spread."""
    checked = {ctx.results.row(c.id).result["source"]: ctx.results.row(c.id).result["losses"]
               for c in ctx.study.timestep() if c.id in ctx.results}
    spread = {ctx.results.row(c.id).result["source"]: ctx.results.row(c.id).result
              for c in ctx.study.stability() if c.id in ctx.results}
    out = []
    for c in ctx.study.stage3():
        if c.id not in ctx.results:
            continue
        row = ctx.results.row(c.id)
        r, src = row.result, row.result["source"].split("/")
        st = spread.get(r["source"])
        out.append({"task": c.task, "cell": c.id, "png": cell_file(c.id, r["png"]), "gif": cell_file(c.id, r["gif"]),
                    "loss": r["loss"], "source": r["source"], "algo": src[2], "seed": src[-2],
                    "refined": {f: v for f, v in checked.get(r["source"], {}).items() if f != "1"},
                    "best": ctx.best.get(c.task) == r["source"], "holds": ctx.holding.get(c.task) == r["source"],
                    "spread": {k: st[k] for k in ("median", "low", "high", "diverged")} if st else None})
    return {"designs": out, "holds_within": pl.HOLDS}
