"""The study's summary: every number its report shows, computed from its results and the references it is handed alone.

``summarise(results, references)`` walks the plan once over a :class:`~codescape.study.results.Results`
(:mod:`.context`) and asks each section for its numbers: the benchmark and its selection,
margins, grid edges and extensions (:mod:`.benchmark`), the time-step check (:mod:`.timestep`),
sample efficiency, exploration, the ablation and the best designs (:mod:`.parts`), the landscape
and the open choices (:mod:`.landscape`), the spread of every reported loss (:mod:`.stability`),
and what the study cost and ran on (:mod:`.provenance`).
The result is a plain dict, as JSON stores it: ``summary.json`` is its serialisation, and the
documents (:mod:`codescape.study.documents`) are rendered from it. The definitions of the
numbers are in :mod:`codescape.study.definitions`.
"""

from __future__ import annotations

from ...runs import normalise
from ..results import Results
from . import benchmark as bm
from . import landscape as ls
from . import parts as pt
from . import provenance as pv
from . import stability as sb
from . import timestep as ts
from .context import Context, References, committed, context

__all__ = ["summarise", "Context", "References", "context", "committed"]


def summarise(results: Results, references: References) -> dict:
    """Every number of the study's report, from ``results`` and the committed results it is handed
    to compare with (``references``: :func:`committed` reads those of a checkout, ``References()``
    is none); it reads no file itself."""
    ctx = context(results, references)
    sc, parts = ctx.sc, set(ctx.parts)
    out: dict = {"scale": sc.name, "tasks": list(ctx.tasks), "parts": list(ctx.parts)}
    out.update(pv.provenance(ctx))
    out.update(pv.progress(ctx))
    out.update(pv.deviations(sc, ctx.tasks))
    out.update(pv.minutes(ctx))
    out["task_info"] = {t: {"dim": ctx.dim(t), "population": ctx.population(t)} for t in ctx.tasks}
    bench: dict = {}
    if {"benchmark", "efficiency", "designs"} & parts:
        got = bm.benchmark(ctx)
        bench = got.pop("benchmark")
        out.update(got)
        out.update(bm.compare(ctx, bench))
        out.update(bm.held_out(ctx))
        out.update(ts.timestep(ctx))
    out["benchmark"] = bench
    if "efficiency" in parts:
        out.update(pt.efficiency(ctx, bench))
    if "exploration" in parts and sc.exploration_task in ctx.tasks:
        out.update(pt.exploration(ctx))
    if "ablation" in parts and sc.ablation_task in ctx.tasks:
        out.update(pt.ablation(ctx))
    if "landscape" in parts:
        out.update(ls.landscape(ctx, ls.region_sets(ctx)))
    if "readings" in parts:
        out.update(ls.readings(ctx))
        out["diagnostics_cells"] = ls.diagnostics_cells(ctx)
        out.update(ls.why_literal_loses(ctx))
    if "designs" in parts:
        out.update(pt.designs(ctx))
    if "stability" in parts:
        out.update(sb.stability(ctx, out))
    return normalise(out)
