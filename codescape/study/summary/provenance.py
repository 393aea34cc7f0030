"""The numbers about the study itself: how far the plan has got, how its scale departs from the
paper's protocol, what it cost, what computed it (commits, machines, versions) and what failed."""

from __future__ import annotations

import dataclasses
import json
import os
import platform

from ... import io as cio
from ..scales import PAPER, Scale
from .context import Context

__all__ = ["progress", "deviations", "minutes", "provenance", "machine"]


def progress(ctx: Context) -> dict:
    """Whether every planned cell has finished, in all and per part."""
    done = {c.id: c.id in ctx.results for cs in ctx.plan.values() for c in cs}
    per = {part: [sum(done[c.id] for c in cs), len(cs)] for part, cs in ctx.plan.items()}
    return {"progress": {"finished": sum(done.values()), "planned": len(done), "parts": per}}


def deviations(sc: Scale, tasks) -> dict:
    """Every setting in which the scale departs from the ``paper`` scale (the paper's protocol)."""
    out = []
    if tuple(tasks) != tuple(PAPER.tasks):
        out.append(f"tasks: {', '.join(tasks)} (paper: all four)")
    for f in dataclasses.fields(Scale):
        if f.name in ("name", "tasks"):
            continue
        mine, theirs = getattr(sc, f.name), getattr(PAPER, f.name)
        if isinstance(mine, dict) and isinstance(theirs, dict):
            mine = json.loads(json.dumps({t: v for t, v in mine.items() if t in tasks}))
            theirs = json.loads(json.dumps({t: v for t, v in theirs.items() if t in tasks}))
        elif isinstance(mine, (tuple, list)) and isinstance(theirs, (tuple, list)):
            mine, theirs = list(mine), list(theirs)
        if f.name == "learning_rates":
            mine, theirs = [float(f"{v:.3g}") for v in mine], [float(f"{v:.3g}") for v in theirs]
        if mine != theirs:
            out.append(f"{f.name}: {json.dumps(mine)} (paper scale: {json.dumps(theirs) if theirs is not None else 'unset'})")
    return {"deviations": out, "paper_exploration_keep": PAPER.exploration_keep}


#: the compute table's groups of cells
MINUTE_GROUPS = ("runs (benchmark, ablation, readings)", "landscape", "time-step check, efficiency and bounds",
                 "L_init and renderings", "stability", "held-out runs and their checks",
                 "convergence runs and their checks")


def minutes(ctx: Context) -> dict:
    """Compute minutes per task: the optimisation runs of stage 1, the landscape, stage 2, the rest."""
    tasks = ctx.tasks
    s1 = ctx.study.stage1()
    runs = [c for c in s1 if c.kind == "optimize"]
    ids = {r.id for r in runs}
    runs += [c for t in tasks for c in ctx.bench[t] if c.id not in ids]
    own = {c.id for c in ctx.study.held_out}  # the held-out part's own cells, where the study plans the part
    held = [c for c in ctx.plan.get("held-out", ()) if c.id in own]
    held_ids = {c.id for c in held}
    # the convergence part's own cells: not the benchmark's runs, nor the other parts' checks of them
    shared = {c.id for c in runs + ctx.study.timestep() + ctx.study.stability()}
    not_conv = shared | held_ids
    conv = [c for c in ctx.plan.get("convergence", ()) if c.kind != "init" and c.id not in not_conv]
    # the runs of stage 2 (the grid's extensions, the convergence part's at dt) are counted as runs
    not_s2 = held_ids | {c.id for c in conv} | {r.id for r in runs}
    s2 = [c for c in ctx.study.stage2() if c.id not in not_s2]
    groups = dict(zip(MINUTE_GROUPS, (
        runs, [c for c in s1 if c.kind == "landscape"], [c for c in s2 if c.kind != "stability"],
        [c for c in s1 if c.kind == "init"] + ctx.study.stage3(),
        [c for c in s2 if c.kind == "stability"], held, conv)))
    out = {t: {g: sum(r.seconds for r in ctx.of(cs) if r.task == t) / 60 for g, cs in groups.items()} for t in tasks}
    return {"minutes": out}


def machine() -> str:
    """This machine: CPU model, architecture, cores, platform."""
    return f"{cio.cpu_model()}, {platform.machine()}, {os.cpu_count()} CPU cores, {platform.platform()}"


def _machines(rows) -> dict:
    """The machines the rows were computed on (CPU, its vector features, platform) -> how many cells."""
    count: dict = {}
    for r in rows:
        v = r.versions
        key = (f"{v.get('cpu', 'CPU unrecorded')} ({v.get('cpu_features', 'features unrecorded')}), "
               f"{v.get('platform', 'platform unrecorded')}")
        count[key] = count.get(key, 0) + 1
    return dict(sorted(count.items(), key=lambda kv: -kv[1]))


def provenance(ctx: Context) -> dict:
    """``cell_seconds``, ``commit`` (the report's and the cells'), ``machines``, ``machine``,
    ``failed`` and ``configuration`` (the scale, the study's versions and executor)."""
    every = {c.id: c for cs in ctx.plan.values() for c in cs}.values()
    rows = ctx.of(every)
    commits = sorted({f"{r.versions.get('git_commit', 'unknown')[:10]}"
                      f"{' (dirty)' if r.versions.get('git_dirty') == 'yes' else ''}" for r in rows} - {"unknown"})
    study = ctx.results.study
    return {"cell_seconds": sum(r.seconds for r in rows),
            "commit": {"report": cio.source_commit(), "cells": commits},
            "machines": _machines(rows), "machine": machine(),
            "failed": {k: v["error"] for k, v in ctx.results.failed.items()},
            "configuration": {"scale": study["scale"], "versions": study["versions"], "executor": study.get("executor")}}
