"""The numbers of the landscape (the paper's three patterns under three readings of the
gradients, the tails, the chaos) and of the choices the paper leaves open (GC-PFO's readings,
CMA-ES / GA's bound handling, why the literal algorithm loses)."""

from __future__ import annotations

import math

import numpy as np

from .. import plan as pl
from ..scales import READINGS
from .context import Context

__all__ = ["landscape", "readings", "why_literal_loses", "WHY", "region_sets"]

#: diagnostics of the "why the literal algorithm loses" table: history.csv column -> heading
WHY = {"step_rms": "RMS step (box units)", "on_bounds": "on the bounds", "diverged": "diverged",
       "frozen": "frozen regions", "ed": "ED of C", "survivors": "distinct survivors"}


def region_sets(ctx: Context) -> dict:
    """task -> the finished landscape cell's :class:`~codescape.analysis.regions.RegionSet`."""
    from ...analysis.regions import RegionSet

    return {c.task: RegionSet.load(ctx.results.row(c.id).dir) for c in pl.landscape_cells(ctx.sc, ctx.tasks)
            if c.id in ctx.results}


def _spearman(a, b) -> float:
    from scipy.stats import spearmanr

    return float(spearmanr(a, b)[0])


def _chaos(rs, tail) -> dict:
    """The FTLE of one task's regions: median and max; Spearman with the log tail and with quality."""
    f = rs.column("ftle")
    ok = np.isfinite(f)
    if not ok.any():
        return {"measured": False}
    out = {"measured": True, "median": float(np.median(f[ok])), "max": float(np.max(f[ok]))}
    if ok.sum() >= 3:
        q = rs.column("quality")
        both = ok & np.isfinite(tail) & np.isfinite(q)
        out["spearman_tail"] = _spearman(f[both], np.log(tail[both])) if both.sum() >= 3 else math.nan
        out["spearman_quality"] = _spearman(f[both], q[both]) if both.sum() >= 3 else math.nan
    return out


def landscape(ctx: Context, sets: dict) -> dict:
    """``patterns`` (task -> reading -> :func:`~codescape.study.definitions.patterns`) and ``landscape`` (tails, chaos)."""
    from .. import definitions as sm

    if not sets:
        return {}
    bins = max(2, min(10, ctx.sc.landscape_regions // 4))  # the figures' bins too
    pats, info = {}, {}
    for t, rs in sets.items():
        dim = int(rs.means.shape[1])
        tail, share = rs.column("grad_norm_tail"), rs.column("top_trace_share")
        pats[t] = {r: sm.patterns(rs.rows, r, bins=bins, dim=dim) for r in ("raw", "unit", "clipped")}
        info[t] = {"dim": dim, "regions": len(rs.rows), "tail_median": float(np.nanmedian(tail)),
                   "tail_max": float(np.nanmax(tail)), "share_median": float(np.nanmedian(share)),
                   "ftle": _chaos(rs, tail), "best_region": int(np.nanargmax(rs.column("quality")))}
    return {"patterns": pats, "landscape": {"bins": bins, "tasks": info, "low_dimensional": sm.LOW_DIMENSIONAL,
                                            "min_regions": sm.MIN_REGIONS}}


def readings(ctx: Context) -> dict:
    """``readings`` (task -> reading -> GC-PFO, its ablations and PFO's confirmed bests) and
    ``bounds`` (task -> CMA-ES / GA under each bound handling)."""
    out, bounds = {}, {}
    for t in (t for t in ctx.sc.readings_tasks if t in ctx.tasks):
        by: dict = {}
        for r in ctx.of(pl.readings_cells(ctx.sc, t)):
            key = (r.algo, r.hparams.get("cov_from", "resampled"), r.hparams.get("loss_scaling", "raw"),
                   r.hparams.get("grad_norm", "raw"))
            by.setdefault(key, []).append(r.best_loss)
        for c, s, g in READINGS:
            vals = {a: by.get((a, c, s, g)) for a in ("gc-pfo", "gc-pfo-no-p2", "gc-pfo-no-p3")}
            out.setdefault(t, {})[pl.reading_label((c, s, g))] = {**vals, "pfo": by.get(("pfo", "resampled", s, "raw"))}
        groups: dict = {}
        for c in ctx.study.bounds(t):
            if c.id in ctx.results:
                groups.setdefault((c.algo, c.hparams.get("bounds", "clip")), []).append(ctx.results.row(c.id).best_loss)
        bounds[t] = [{"algo": a, "bounds": b, "hparams": ctx.selection.get(t, a)["hparams"], "mean": float(np.mean(L)),
                      "std": float(np.std(L)), "seeds": len(L)} for (a, b), L in groups.items()]
    seeds = list(pl.readings_seeds(ctx.sc))
    return {"readings": out, "bounds": bounds, "readings_seeds": seeds,
            "readings_iterations": {t: ctx.sc.budget[t] // ctx.population(t) for t in out}}


def diagnostics_cells(ctx: Context) -> dict:
    """task -> GC-PFO's benchmark runs at its selected setting (the diagnostics figure)."""
    return {t: [r.id for r in ctx.config_rows(t, "gc-pfo", ctx.sel[(t, "gc-pfo")])]
            for t in ctx.tasks if (t, "gc-pfo") in ctx.sel}


def why_literal_loses(ctx: Context) -> dict:
    """Literal GC-PFO against codescape's variants (``plan.VARIANTS``), from the benchmark
    runs' per-iteration diagnostics: each column is the mean over iterations and seeds."""
    out: dict = {}
    for t in ctx.tasks:
        for algo in ("gc-pfo", *pl.VARIANTS):
            best = ctx.sel.get((t, algo))
            if best is None:
                continue
            hs = [h for h in (r.table("history.csv") for r in ctx.config_rows(t, algo, best)) if h]
            if not hs:
                continue
            m = {c: float(np.mean([np.mean([row[c] for row in h]) for h in hs])) for c in WHY}
            out.setdefault(t, {})[algo] = {**m, "confirmed_best": best["mean"], "seeds": len(hs)}
    return {"why_literal_loses": out} if any(len(v) > 1 for v in out.values()) else {}
