"""The study's summary: every number its report shows, computed from its results and the references it is handed alone.

``summarise(results, references)`` walks the plan once over a :class:`~codescape.study.results.Results`
(:mod:`.context`) and asks each section for its numbers: the benchmark and its selection,
margins, grid edges and extensions (:mod:`.benchmark`), the time-step check (:mod:`.timestep`),
sample efficiency, exploration, the ablation and the best designs (:mod:`.parts`), the landscape
and the open choices (:mod:`.landscape`), the spread of every reported loss (:mod:`.stability`),
each algorithm on the held-out seeds (:mod:`.held_out`), the candidate time steps' verdicts
(:mod:`.convergence`), and what the study cost and ran on
(:mod:`.provenance`).
The result is a plain dict, as JSON stores it: ``summary.json`` is its serialisation, and the
documents (:mod:`codescape.study.documents`) are rendered from it. The definitions of the
numbers are in :mod:`codescape.study.definitions`.
"""

from __future__ import annotations

from ...runs import normalise
from ..results import Results
from ..scales import PARTS, sections
from . import benchmark as bm
from . import convergence as cg
from . import held_out as ho
from . import landscape as ls
from . import parts as pt
from . import provenance as pv
from . import stability as sb
from . import timestep as ts
from .context import Context, References, committed, context

__all__ = ["summarise", "Context", "References", "context", "committed", "SECTIONS"]


def _benchmark(ctx: Context, out: dict) -> dict:
    """The benchmark's numbers, which the benchmark, efficiency and designs parts share."""
    got = bm.benchmark(ctx)
    bench = got.pop("benchmark")
    return {**got, **bm.compare(ctx, bench), **ts.timestep(ctx), "benchmark": bench}


def _readings(ctx: Context, out: dict) -> dict:
    return {**ls.readings(ctx), "diagnostics_cells": ls.diagnostics_cells(ctx), **ls.why_literal_loses(ctx)}


#: each part's column in the summary: the sections it adds, each ``(context, the summary so far) ->
#: its numbers``, run once however many parts share it, in the order of :data:`~..scales.PARTS`
SECTIONS = {
    "benchmark": (_benchmark,),
    "efficiency": (_benchmark, lambda ctx, out: pt.efficiency(ctx, out["benchmark"])),
    "exploration": (lambda ctx, out: pt.exploration(ctx) if ctx.sc.exploration_task in ctx.tasks else {},),
    "ablation": (lambda ctx, out: pt.ablation(ctx) if ctx.sc.ablation_task in ctx.tasks else {},),
    "landscape": (lambda ctx, out: ls.landscape(ctx, ls.region_sets(ctx)),),
    "readings": (_readings,),
    "designs": (_benchmark, lambda ctx, out: pt.designs(ctx)),
    "stability": (lambda ctx, out: sb.stability(ctx, out),),
    "held-out": (lambda ctx, out: ho.held_out(ctx),),
    "convergence": (lambda ctx, out: cg.convergence(ctx),),
}
assert tuple(SECTIONS) == PARTS, "every part of scales.PARTS has its summary sections, in its order"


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
    for section in sections(SECTIONS, parts):
        out.update(section(ctx, out))
    out.setdefault("benchmark", {})
    return normalise(out)
