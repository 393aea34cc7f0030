"""The report's comparisons: how much of the plan has finished, how a scale departs from the
paper's protocol, what moved against another scale's committed results, codescape's variant on
held-out seeds and its own ablation."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from .. import io as cio
from . import plan as pl
from . import summarise as sm
from .cells import is_done
from .document import NAMES, pct, records, rows_of
from .scales import Scale

__all__ = ["COMPARE", "planned", "progress", "deviations", "compare", "held_out", "variant_ablation", "dim"]


#: scale -> the scale whose committed results (``docs/results/<name>/summary.json``) its report compares with
COMPARE = {"paper-locomotion": "laptop", "paper": "laptop"}


def planned(sc, parts, tasks, root) -> dict[str, list]:
    """part -> every cell of the study's plan for it as it stands: stage 1, the benchmark grids'
    extensions so far, and stages 2 and 3 for the current selection (which moves while the
    benchmark runs). The whole plan is the union over the parts."""
    from .runner import benchmark_tasks, best_designs

    bench = {t: pl.benchmark(sc, t, root) for t in tasks}
    sel = pl.Selection([r for t in tasks for r in rows_of(records(root, bench[t]))])
    best = best_designs(root, sc, tasks)
    out = {}
    for part in parts:
        cells = pl.stage1(sc, [part], tasks) + [c for t in benchmark_tasks(sc, [part], tasks) for c in bench[t]]
        cells += pl.stage2(sc, [part], tasks, sel) + pl.stage3(sc, [part], tasks, best)
        out[part] = list({c.id: c for c in cells}.values())
    return out


def progress(doc, root, plan: dict, summary):
    """Whether every cell of ``plan`` (:func:`planned`) has finished; if not, the report says at its
    top that it is an interim one, and how far each part has got."""
    done = {c.id: is_done(root, c) for cs in plan.values() for c in cs}
    n, m = sum(done.values()), len(done)
    per = {part: [sum(done[c.id] for c in cs), len(cs)] for part, cs in plan.items()}
    summary["progress"] = {"finished": n, "planned": m, "parts": per}
    if n == m:
        doc.p(f"All {m} cells of the plan have finished.")
        return
    doc.p(f"Not finished: this is an interim report, written when {n} of the {m} cells planned so far had finished. "
          "Every table is built from the finished cells only; a part without them is left out or says so. The "
          "grid extensions and the cells that follow the selection (time-step check, sample efficiency, bounds, "
          "renderings) are counted for the selection as it stands, so the plan can still grow. Run the same "
          "command again to go on.")
    doc.table(["part", "cells finished", "cells planned"], [[p, a, b] for p, (a, b) in per.items()])


def deviations(doc, sc, tasks, summary):
    """Every setting in which this scale departs from the ``paper`` scale (the paper's protocol)."""
    from .scales import PAPER

    out = []
    if tuple(tasks) != tuple(PAPER.tasks):
        out.append(f"tasks: {', '.join(tasks)} (paper: all four)")
    for f in dataclasses.fields(Scale):
        if f.name in ("name", "tasks"):
            continue
        mine, theirs = getattr(sc, f.name), getattr(PAPER, f.name)
        if isinstance(mine, dict) and isinstance(theirs, dict):
            mine = {t: v for t, v in mine.items() if t in tasks}
            theirs = {t: v for t, v in theirs.items() if t in tasks}
            mine, theirs = json.loads(json.dumps(mine)), json.loads(json.dumps(theirs))
        elif isinstance(mine, (tuple, list)) and isinstance(theirs, (tuple, list)):
            mine, theirs = list(mine), list(theirs)
        if f.name == "learning_rates":
            mine, theirs = [float(f"{v:.3g}") for v in mine], [float(f"{v:.3g}") for v in theirs]
        if mine != theirs:
            out.append(f"{f.name}: {json.dumps(mine)} (paper scale: {json.dumps(theirs) if theirs is not None else 'unset'})")
    doc.h(3, "Deviations from the paper's protocol")
    doc.p("The paper scale is the paper's protocol where the paper states it; where it is silent codescape chose: "
          "B = 50,000 for the benchmark (the paper gives 50,000 for its exploration and ablation runs and does not "
          "state its benchmark budget), baseline grids extended past an edge (listed under the benchmark), "
          f"{PAPER.exploration_keep} designs kept per iteration for the t-SNE. This scale departs from it in: "
          + ("; ".join(out) if out else "nothing") + ".")
    summary["deviations"] = out


def _committed(*parts: str) -> Path | None:
    """``docs/results/<parts>`` of the checkout in use (the working directory's, else the package's), if it exists."""
    return next((f for base in (Path.cwd(), Path(__file__).resolve().parents[2])
                 if (f := base.joinpath("docs", "results", *parts)).exists()), None)


def _committed_summary(name: str):
    f = _committed(name, "summary.json")
    return (f, cio.load_json(f)) if f else (None, None)


def compare(doc, sc, tasks, bench, sel, init, summary):
    """What moved against another scale's committed results (``COMPARE``): per task and
    algorithm, the confirmed best at its selected hyperparameters, and GC-PFO's margin."""
    other = COMPARE.get(sc.name)
    path, theirs = _committed_summary(other) if other else (None, None)
    if theirs is None:
        return
    rows = []
    for t in tasks:
        tb = theirs.get("benchmark", {}).get(t)
        if not tb or t not in init:
            continue
        for algo in pl.ALGORITHMS:
            mine = sel.get((t, algo))
            old = tb.get("selection", {}).get(algo)
            if mine is None or old is None:
                continue
            rows.append([t, NAMES[algo], f"{old['mean']:.4g} ({len(old['seeds'])} seeds)",
                         f"{mine['mean']:.4g} ({len(mine['seeds'])} seeds)",
                         f"{pct(sm.improvement(tb['L_init'], old['mean']))} -> "
                         f"{pct(sm.improvement(init[t]['L_init'], mine['mean']))}",
                         f"{json.dumps(old['hparams'])} -> {json.dumps(mine['hparams'])}"])
        if "margin" in tb and "margin" in bench.get(t, {}):
            rows.append([t, "GC-PFO's margin", "next best: " + NAMES.get(tb["margin"]["next"], tb["margin"]["next"]),
                         "next best: " + NAMES.get(bench[t]["margin"]["next"], bench[t]["margin"]["next"]),
                         f"{pct(tb['margin']['margin'])} -> {pct(bench[t]['margin']['margin'])}", ""])
    if not rows:
        return
    doc.h(3, f"Against the {other} scale")
    from .scales import scale as scale_

    o = scale_(other)
    doc.p(f"What moved from the committed {other} study ({path.relative_to(path.parents[3])}; B = "
          + ", ".join(f"{o.budget[t]:,} on {t}" for t in tasks if t in o.budget)
          + f", seeds {list(o.seeds)}, task settings {json.dumps({t: o.tasks[t] for t in tasks if t in o.tasks})}) "
          f"to this one (B = " + ", ".join(f"{sc.budget[t]:,}" for t in tasks) + f", seeds {list(sc.seeds)}): each "
          "algorithm's mean confirmed best at its own selected hyperparameters, and GC-PFO's margin over the next best "
          "baseline.")
    doc.table(["task", "algorithm", other, sc.name, "improvement", "selected hyperparameters"], rows)
    summary["compared_with"] = other


def held_out(doc, summary):
    """The variant on held-out seeds (``study/variant.py``), from the committed runs."""
    from . import variant

    path = _committed("variant", "held-out.jsonl")
    _, laptop = _committed_summary("laptop")
    if path is None or laptop is None:
        return
    recs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    rows = variant.held_out(recs, {t: b["L_init"] for t, b in laptop["benchmark"].items()})
    if not rows:
        return
    doc.h(3, "codescape's variant on held-out seeds")
    doc.p("The evidence for the variant: benchmarks/tune_variant.py --phase held-out (docs/results/variant/held-out.jsonl) "
          "runs it, literal GC-PFO and every baseline at the laptop benchmark's tuned settings (PFO under both loss "
          "scalings) at the laptop scale's task settings, on seeds 100-104 that no choice saw; every loss confirmed "
          "in float64. Each row compares on the seeds every configuration has run.")
    doc.table(["task", "B", "GC-PFO+ confirmed best (mean)", "best baseline (mean)", "margin", "margin over literal GC-PFO",
               "seeds", "baselines not run yet"],
              [[r["task"], f"{r['budget']:,}", f"{r['loss']:.4g}", f"{NAMES.get(r['best'], r['best'])} {r['best_loss']:.4g}",
                pct(r["margin"]), pct(r["over_literal"]), ", ".join(map(str, r["seeds"])), ", ".join(r["missing"]) or "—"]
               for r in rows])
    summary["held_out"] = rows


def dim(sc: Scale, task: str) -> int:
    from .cells import _make_task

    return int(_make_task(task, json.dumps(dict(sc.tasks[task]), sort_keys=True)).dim)


def variant_ablation(doc, sc, recs, Li, base_hp, summary):
    """Each variant's own ablation (``plan.variant_ablation``): gap of each row to the variant."""
    for v in pl.VARIANTS:
        groups = {}
        for row, algo, hp in pl.variant_ablation(v):
            groups[row] = [r for r in recs if r["spec"]["algo"] == algo and r["spec"]["hparams"] == {**base_hp, **hp}]
        if Li is None or not groups["variant"]:
            continue
        imp = {k: float(np.mean(sm.improvement(Li, [r["result"]["best_loss"] for r in g]))) for k, g in groups.items() if g}
        rows = []
        for k, g in groups.items():
            if not g:
                continue
            L = [r["result"]["best_loss"] for r in g]
            label = NAMES[v] if k == "variant" else (f"{NAMES[v].split(' (')[0]} {k}" if k.startswith("w/o") else k)
            rows.append([label, f"{np.mean(L):.4g} ± {np.std(L):.2g}", pct(imp[k]),
                         "—" if k == "variant" else pct(sm.gap(imp["variant"], imp[k]))])
        opts = pl.variant_options(v)
        doc.p(f"{NAMES[v]}'s own ablation: the paper's ablations run with its options ({json.dumps(opts)}), and PFO "
              "under the same loss scaling."
              + (" Its step does not use C (shrinkage 1), so w/o P2 (the kept eigenvalues fall from n to 1) would "
                 "equal it and is not run." if opts.get("shrinkage") == 1.0 else
                 f" C has rank at most P = {sc.particles}, so w/o P2 equals the variant while k >= P."))
        doc.table(["variant", "confirmed best (mean ± std)", "improvement", f"gap to {NAMES[v]}"], rows)
        summary.setdefault("variant_ablation", {})[v] = {k: imp[k] for k in imp}
