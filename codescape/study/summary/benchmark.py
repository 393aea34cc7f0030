"""The benchmark's numbers: each algorithm at its selected setting, improvements, GC-PFO's margin
(and the variants'), the grid's edges and extensions, the comparison with another scale's
committed study."""

from __future__ import annotations

import numpy as np

from .. import plan as pl
from .. import definitions as sm
from .. import tuning
from ..names import label
from ..paper import PAPER
from .context import Context

__all__ = ["benchmark", "extension_rows", "compare"]


def _grid(ctx: Context, task, algo, best, pending: bool = False) -> tuple[str, list[float], list[float]]:
    """``(hyperparameter, the scale's grid, the values run past it)`` of a tuned algorithm along
    its tuned hyperparameter through its selected setting ``best``; a value counts as run once
    every seed of it has finished (``pending``: the values planned past the grid that have not)."""
    key = pl.tuned_of(algo)
    cells = tuning.along(ctx.bench[task], algo, key, best)
    base = sorted({float(c.hparams[key]) for c in pl.benchmark_cells(ctx.sc, task) if c.algo == algo and key in c.hparams})
    done: dict = {}
    for c in cells:
        v = float(c.hparams[key])
        done[v] = done.get(v, True) and c.id in ctx.results
    ran = sorted(v for v, ok in done.items() if ok != pending)
    return key, base, [v for v in ran if v not in base]


def on_edge(ctx: Context, task, algo, best) -> bool:
    """Whether the selected value is still the smallest or largest run (after any extension:
    then the limit of ``grid_extensions`` was reached)."""
    key = pl.tuned_of(algo)
    if key is None or key not in best["hparams"]:
        return False
    key, base, ext = _grid(ctx, task, algo, best)
    ran = sorted(base + ext)
    return len(ran) >= 2 and float(best["hparams"][key]) in (ran[0], ran[-1])


def extension_rows(ctx: Context) -> list[list]:
    """Every tuned algorithm whose grid was extended (or is waiting for its extension)."""
    rows = []
    for t in ctx.tasks:
        for algo in (a for a in pl.algorithms(ctx.sc) if pl.tuned_of(a) is not None):
            best = ctx.sel.get((t, algo))
            if best is None or pl.tuned_of(algo) not in best["hparams"]:
                continue
            key, base, ext = _grid(ctx, t, algo, best)
            waiting = _grid(ctx, t, algo, best, pending=True)[2]
            if ext or waiting:
                edge = on_edge(ctx, t, algo, best)
                still = (f"yes: the limit ({ctx.sc.grid_extensions} beyond the grid) was reached" if edge and not waiting
                         else "yes: its extension has not finished" if edge else "no")
                rows.append([t, label(algo), key, ", ".join(f"{v:.3g}" for v in ext) or "—",
                             ", ".join(f"{v:.3g}" for v in waiting) or "—", f"{best['hparams'][key]:.3g}", still])
    return rows


def _frozen(rows) -> list | None:
    """``[frozen, all]`` region-iterations over the rows (regions whose gradients were all zero)."""
    got = [r.result for r in rows if "region_iterations" in r.result]
    total = sum(g["region_iterations"] for g in got)
    if not got or total == 0:
        return None
    return [sum(g["frozen_region_iterations"] for g in got), total]


def _robust(L_init: float, selection: dict, base: dict) -> dict:
    """The headline margin on the seeds' mean and on their median, each with its interval over
    resampled seeds and its leave-one-seed-out range (:func:`~..definitions.robust_margin`)."""
    per = {a: dict(zip(selection[a]["seeds"], selection[a]["losses"])) for a in ("gc-pfo", *base)}
    gc = per.pop("gc-pfo")
    return {stat: sm.robust_margin(L_init, gc, per, stat) for stat in ("mean", "median")}


def _task(ctx: Context, t: str) -> dict:
    Li = ctx.init[t]["L_init"]
    imps, selection, rows = {}, {}, {}
    for algo in pl.algorithms(ctx.sc):
        best = ctx.sel.get((t, algo))
        if best is None:
            continue
        recs = ctx.config_rows(t, algo, best)
        selection[algo] = best
        imps[algo] = float(np.mean(sm.improvement(Li, best["losses"])))
        rows[algo] = {"found_mean": float(np.mean([r.found_best_loss for r in recs])), "edge": on_edge(ctx, t, algo, best),
                      "frozen": _frozen(recs), "cells": [r.id for r in recs]}
    out = {"L_init": Li, "improvement": imps, "selection": selection, "nominal_loss": ctx.init[t]["nominal_loss"],
           "rows": rows}
    base = {a: v for a, v in imps.items() if a in pl.BASELINES}
    if "gc-pfo" in imps and base:
        nxt = max(base, key=base.get)
        m = sm.margin(imps["gc-pfo"], base[nxt])
        p, palgo = PAPER["margin"][t]
        out["margin"] = {"next": nxt, "margin": m, "paper": p, "paper_next": palgo, "minus_paper_points": 100 * m - p,
                         "robust": _robust(Li, selection, base)}
        for v in (v for v in pl.VARIANTS if v in imps):
            out.setdefault("variant_margin", {})[v] = sm.margin(imps[v], base[nxt])
            out.setdefault("variant_over_literal", {})[v] = sm.margin(imps[v], imps["gc-pfo"])
        for a in (a for a in ctx.sc.algorithms if a in imps):  # added to the study: not the paper's
            out.setdefault("added_margin", {})[a] = sm.margin(imps[a], base[nxt])
            out.setdefault("added_over_literal", {})[a] = sm.margin(imps[a], imps["gc-pfo"])
    if base:
        best_base = max(base, key=base.get)
        out["over_best_baseline"] = {"baseline": best_base, "margin": {a: sm.margin(v, base[best_base])
                                                                        for a, v in imps.items()}}
    ranked = sorted(imps, key=lambda a: -imps[a])
    out["ranking"] = ranked
    out["winner"] = ranked[0] if ranked else None
    return out


def benchmark(ctx: Context) -> dict:
    """``benchmark`` (per task), ``margin_mean``, ``selections_on_an_edge``, ``grid_extensions``."""
    bench = {t: _task(ctx, t) for t in ctx.tasks if t in ctx.init}
    out: dict = {"benchmark": bench}
    ms = [b["margin"]["margin"] for b in bench.values() if "margin" in b]
    if ms:
        out["margin_mean"] = float(np.mean(ms))
        out["margin_mean_paper"] = PAPER["margin_mean"]
    own = [(a, r) for b in bench.values() for a, r in b["rows"].items() if a in pl.ALGORITHMS]  # the headline's
    out["selections_on_an_edge"] = {"edge": sum(r["edge"] for _, r in own),
                                    "tuned": sum(pl.tuned_of(a) is not None for a, _ in own)}
    out["iterations"] = {t: ctx.sc.budget[t] // ctx.population(t) for t in bench}
    out["grid_extensions"] = extension_rows(ctx)
    out["added_algorithms"] = list(ctx.sc.algorithms)
    return out


def compare(ctx: Context, bench: dict) -> dict:
    """What moved against another scale's committed results (``COMPARE``): per task and
    algorithm, the confirmed best at its selected hyperparameters, and GC-PFO's margin."""
    ref = ctx.references
    theirs = ref.other_summary
    if theirs is None:
        return {}
    rows, margins = [], []
    for t in ctx.tasks:
        tb = theirs.get("benchmark", {}).get(t)
        if not tb or t not in ctx.init:
            continue
        for algo in pl.algorithms(ctx.sc):
            mine, old = ctx.sel.get((t, algo)), tb.get("selection", {}).get(algo)
            if mine is None or old is None:
                continue
            rows.append({"task": t, "algo": algo, "old_mean": old["mean"], "old_seeds": len(old["seeds"]),
                         "mean": mine["mean"], "seeds": len(mine["seeds"]),
                         "old_improvement": float(sm.improvement(tb["L_init"], old["mean"])),
                         "improvement": float(sm.improvement(ctx.init[t]["L_init"], mine["mean"])),
                         "old_hparams": old["hparams"], "hparams": mine["hparams"]})
        if "margin" in tb and "margin" in bench.get(t, {}):
            margins.append({"task": t, "old_next": tb["margin"]["next"], "next": bench[t]["margin"]["next"],
                            "old_margin": tb["margin"]["margin"], "margin": bench[t]["margin"]["margin"]})
    if not rows and not margins:
        return {}
    from ..scales import scale as scale_

    o = scale_(ref.other)
    return {"compared_with": ref.other, "comparison": {
        "path": ref.other_path, "rows": rows, "margins": margins,
        "other": {"budget": {t: o.budget[t] for t in ctx.tasks if t in o.budget}, "seeds": list(o.seeds),
                  "tasks": {t: o.tasks[t] for t in ctx.tasks if t in o.tasks}}}}
