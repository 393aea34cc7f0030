"""The stability part's numbers (``plan.stability_cells``): each reported best design's float64
loss with the spread of its copies moved by rounding-sized steps; which designs a tolerance marks;
the headline again on the copies' medians (the "stable" margin); the time-step ranks by them."""

from __future__ import annotations

import numpy as np

from .. import definitions as sm
from .. import plan as pl
from ..cells import cell_file, cell_of
from ...tasks.stability import EXACT, TOLERANCE
from .context import Context

__all__ = ["stability", "unstable"]


def unstable(r: dict) -> bool:
    """Whether a stability result is marked: a spread wider than the tolerance, or a diverged copy."""
    return bool(r["diverged"]) or not (r["high"] - r["low"]) <= TOLERANCE


def _count(rows: list) -> dict:
    got = [r for r in rows if r is not None]
    return {"unstable": sum(unstable(r) for r in got), "measured": len(got), "of": len(rows)}


def _selected(ctx: Context, bench: dict, got: dict) -> tuple[dict, dict]:
    """Per task and algorithm at its selected setting: the marked designs, the medians' mean;
    and the headline's margin on the medians where every selected design was measured."""
    per, margin = {}, {}
    for t, b in bench.items():
        medians = {}
        for algo, row in b["rows"].items():
            rs = [got.get(cell_file(i, "best.npz")) for i in row["cells"]]
            per.setdefault(t, {})[algo] = _count(rs)
            if all(r is not None for r in rs) and rs:
                medians[algo] = [r["median"] for r in rs]
                per[t][algo]["median_mean"] = float(np.mean(medians[algo]))
        if set(medians) != set(b["rows"]) or "gc-pfo" not in medians:
            continue
        imp = {a: float(np.mean(sm.improvement(b["L_init"], m))) for a, m in medians.items()}
        base = {a: v for a, v in imp.items() if a in pl.BASELINES}
        if base:
            nxt = max(base, key=base.get)
            margin[t] = {"next": nxt, "margin": sm.margin(imp["gc-pfo"], base[nxt]), "improvement": imp}
    return per, margin


def _timestep_ranks(s_timestep: dict, per: dict) -> dict:
    """task -> algo -> rank at dt by the mean of the copies' medians (beside the time-step check's ranks)."""
    out = {}
    for t, by in s_timestep.items():
        means = {a: per.get(t, {}).get(a, {}).get("median_mean") for a in by}
        means = {a: v for a, v in means.items() if v is not None}
        out[t] = {a: i + 1 for i, a in enumerate(sorted(means, key=lambda a: means[a]))}
    return out


def _readings(ctx: Context, got: dict) -> dict:
    out: dict = {}
    for t in (t for t in ctx.sc.readings_tasks if t in ctx.tasks):
        for c in pl.readings_cells(ctx.sc, t):
            key = "/".join(str(c.hparams.get(k, v)) for k, v in pl.LITERAL.items())
            out.setdefault(t, {}).setdefault(key, {}).setdefault(c.algo, []).append(got.get(c.best))
        for c in ctx.study.bounds(t):
            out[t].setdefault("bounds", {}).setdefault(f"{c.algo}/{c.hparams.get('bounds', 'clip')}", []).append(
                got.get(c.best))
    return {t: {k: {a: _count(rs) for a, rs in by.items()} for k, by in groups.items()} for t, groups in out.items()}


def _recorded(ctx: Context, src: str) -> float | None:
    """The confirmed loss the run recorded for the design at ``src`` (``cells/<id>/best.npz``): the
    stability part re-evaluates it, maybe on another machine, and may get another loss."""
    cid = cell_of(src)
    return ctx.results.row(cid).best_loss if cid in ctx.results else None


def stability(ctx: Context, s: dict) -> dict:
    """``stability``: every measured design, the marked ones per table, the stable margin."""
    cells = ctx.study.stability()
    got = {c.extra["design"]: ctx.results.row(c.id).result for c in cells if c.id in ctx.results}
    if not got:
        return {}
    designs = {src: {k: r[k] for k in ("loss", "median", "low", "high", "diverged")}
               | {"unstable": unstable(r), "recorded": _recorded(ctx, src)} for src, r in got.items()}
    per, margin = _selected(ctx, s.get("benchmark", {}), got)
    # designs whose loss where the copies ran is another than their run recorded (a later machine's)
    moved = [d for d in designs.values() if d["recorded"] is not None and abs(d["loss"] - d["recorded"]) > EXACT]
    out = {"tolerance": TOLERANCE, "eps": float(ctx.sc.stability_eps), "k": int(ctx.sc.stability_k), "exact": EXACT,
           "moved": len(moved), "moved_held": sum(d["low"] <= d["recorded"] <= d["high"] for d in moved),
           "designs": designs, "selected": per, "stable_margin": margin,
           "unstable": sum(d["unstable"] for d in designs.values()), "measured": len(designs)}
    if "timestep" in s:
        out["timestep_rank"] = _timestep_ranks(s["timestep"], per)
    if "ablation" in s:
        out["ablation"] = {k: _count([got.get(cell_file(i, "best.npz")) for i in g["cells"]])
                           for k, g in s["ablation"]["rows"].items()}
    if "readings" in s:
        out["readings"] = _readings(ctx, got)
    return {"stability": out}
