"""The study's report: every figure and table from the finished cells, beside the paper's numbers.

:func:`write_report` reads ``DIR/study.json`` and the cells, and writes

* ``DIR/figures/*.png`` (and the best designs' GIFs under their cells),
* ``DIR/summary.json``: every number of the report, machine-readable,
* ``DIR/report.md``: the tables, linking the figures,
* ``DIR/report.html``: one self-contained page, figures embedded.

Every loss in it is a confirmed (float64, single-design) loss unless a column
says "as found". Missing cells (a partial study, or ``--only``) leave their
tables out and say so; failed cells are listed.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from .. import io as cio
from . import comparisons as cmp
from . import plan as pl
from . import summarise as sm
from .cells import cell_dir, cell_seconds, is_done, load
from .document import (NAMES, PAPER, Doc, best_config_records, curves, machine, machines, panels, pct, plot_curves,
                       population, records, rows_of, save)
from .scales import Scale
from .sections import landscape, readings, timestep, tsne

__all__ = ["write_report", "PAPER"]


def write_report(root) -> Path:
    """Write the report of the study in ``root``; returns ``root/report.html``."""
    root = Path(root)
    info = cio.load_json(root / "study.json")
    sc = Scale(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in info["scale"].items()})
    sc = _tuplify(sc)
    parts, tasks = info["only"]["parts"], info["only"]["tasks"]
    failed = cio.load_json(root / "failed.json") if (root / "failed.json").exists() else {}
    figs = root / "figures"
    doc = Doc(root)
    summary: dict = {"scale": sc.name, "tasks": list(tasks), "parts": list(parts)}
    plan = cmp.planned(sc, parts, tasks, root)
    every = {c.id: c for cs in plan.values() for c in cs}.values()
    finished = [load(root, c) for c in every if is_done(root, c)]
    seconds = sum(cell_seconds(r) for r in finished)
    summary["cell_seconds"] = seconds

    doc.h(1, f"Scale: {sc.name} — codescape study report")
    here = cio.source_commit()
    made = [r.get("versions", {}) for r in finished]
    commits = sorted({f"{v.get('git_commit', 'unknown')[:10]}{' (dirty)' if v.get('git_dirty') == 'yes' else ''}"
                      for v in made} - {"unknown"})
    summary["commit"] = {"report": here, "cells": commits}
    doc.p(f"Report written at codescape commit {here['git_commit'][:10]}"
          + {"yes": " (with uncommitted changes to the source)", "no": " (clean source)"}.get(here["git_dirty"], "")
          + "; cells computed at " + (", ".join(commits) if commits else "unrecorded commits (older records)") + ".")
    cmp.progress(doc, root, plan, summary)
    doc.p(f"What was run: the study of Vaish & Brock (RA-L 2026) at the '{sc.name}' scale on {', '.join(tasks)} "
          f"(parts: {', '.join(parts)}). Every loss is a confirmed loss: the design re-evaluated alone in float64 "
          f"(codescape.confirm), not the float32 value it was found with. Cells took {seconds / 60:.1f} min of "
          f"compute in total, on {machines(finished)}. This report was written on {machine()}.")
    doc.p("Sizes: " + "; ".join(f"{t}: B = {sc.budget[t]} evaluations, task settings {sc.tasks[t] or 'as the paper'}, "
                                 f"population {sc.population.get(t) or 'task default'}" for t in tasks)
          + f"; seeds {list(sc.seeds)}; SGD/Adam learning rates {[float(f'{v:.3g}') for v in sc.learning_rates]}; "
          f"CMA-ES/GA sigma {list(sc.evo_sigmas)} x populations {dict((t, list(sc.evo_populations[t])) for t in tasks)}; "
          f"GC-PFO/PFO {sc.particles} particles per region, sigma {sc.sigma}.")
    cmp.deviations(doc, sc, tasks, summary)
    _time_table(doc, root, sc, parts, tasks, summary)

    # ---------------------------------------------------------------- benchmark
    init = {}
    for c in pl.init_cells(sc, tasks):
        if is_done(root, c):
            init[c.task] = load(root, c)["result"]
    rows_all = []
    for t in tasks:
        rows_all += [r for r in rows_of(records(root, pl.benchmark(sc, t, root)))]
    sel = sm.select_best(rows_all)
    bench = {}
    if {"benchmark", "efficiency", "designs"} & set(parts):
        doc.h(2, "Benchmark (paper: Benchmarks and Results)")
        doc.p("L_init is the mean confirmed loss of designs drawn from the distribution every algorithm starts from "
              f"(uniform in [-0.5, 0.5]^n, {sc.init_designs} designs, seed 0). Improvement = (L_init - L_best) / |L_init|; "
              "each algorithm at its best hyperparameters (lowest mean confirmed best loss over seeds). GC-PFO's margin = "
              "(imp_GC-PFO - imp_next) / |imp_next| over the best of SGD, Adam, CMA-ES and GA.")
        head = ["task", "algorithm", "best hyperparameters", "population", "confirmed best (mean ± std)",
                "as found (mean)", "improvement", "frozen region-iterations (all seeds)"]
        rows, margin_rows, variant_rows = [], [], []
        fig, axes = panels(len(tasks))
        for ax, t in zip(axes, tasks):
            if t not in init:
                continue
            Li = init[t]["L_init"]
            groups, imps = {}, {}
            for algo in pl.ALGORITHMS:
                best = sel.get((t, algo))
                if best is None:
                    continue
                recs = best_config_records(root, sc, t, algo, best)
                groups[algo] = recs
                found = float(np.mean([r["result"]["found_best_loss"] for r in recs]))
                imp = float(np.mean(sm.improvement(Li, best["losses"])))
                imps[algo] = imp
                edge = _grid_edge(sc, root, t, algo, best)
                rows.append([t, NAMES[algo], json.dumps(best["hparams"]) + edge, best["population"],
                             f"{best['mean']:.4g} ± {best['std']:.2g}", found, pct(imp), _frozen(recs)])
            plot_curves(ax, groups, f"{t} (B = {sc.budget[t]}, {len(sc.seeds)} seeds; band: min-max)")
            bench[t] = {"L_init": Li, "improvement": imps, "selection": {a: sel[(t, a)] for a in groups}}
            base = {a: v for a, v in imps.items() if a in pl.BASELINES}
            if "gc-pfo" in imps and base:
                nxt = max(base, key=base.get)
                m = sm.margin(imps["gc-pfo"], base[nxt])
                p, palgo = PAPER["margin"][t]
                bench[t]["margin"] = {"next": nxt, "margin": m}
                margin_rows.append([t, pct(imps["gc-pfo"]), f"{NAMES[nxt]} {pct(base[nxt])}", pct(m),
                                    f"{p:.0f}%" + (f" ({NAMES[palgo]})" if palgo else ""),
                                    f"{100 * m - p:+.1f} points"])
                for v in (v for v in pl.VARIANTS if v in imps):
                    mv = sm.margin(imps[v], base[nxt])
                    bench[t].setdefault("variant_margin", {})[v] = mv
                    variant_rows.append([t, NAMES[v], pct(imps[v]), f"{NAMES[nxt]} {pct(base[nxt])}", pct(mv),
                                         pct(sm.margin(imps[v], imps["gc-pfo"]))])
        path = save(fig, figs / "benchmark.png")
        doc.h(3, "Headline: GC-PFO's margin over the next best baseline (literal reading)")
        doc.table(["task", "GC-PFO improvement", "next best (improvement)", "margin (ours)", "margin (paper)",
                   "ours - paper"], margin_rows)
        ms = [bench[t]["margin"]["margin"] for t in bench if "margin" in bench[t]]
        n_edge = sum(1 for r in rows if str(r[2]).endswith("(edge of the grid)"))
        n_tuned = sum(1 for r in rows if r[1] in {NAMES[a] for a in pl.TUNED})
        if ms:
            summary["margin_mean"] = float(np.mean(ms))
            iters = ", ".join(f"{t}: B = {sc.budget[t]}, {sc.budget[t] // population(sc, t)} iterations"
                              for t in bench if "margin" in bench[t])
            doc.p(f"Mean margin over the tasks run: {pct(float(np.mean(ms)))} (paper: {PAPER['margin_mean']:.0f}% over "
                  f"all four tasks). "
                  + ("GC-PFO is not the best algorithm on every task here; the table says where. " if min(ms) < 0 else
                     "GC-PFO leads on every task run. ")
                  + f"Caveats: the {sc.name} scale ({iters} of GC-PFO per run); {len(sc.seeds)} seed{'s' if len(sc.seeds) != 1 else ''}; {n_edge} of "
                  f"{n_tuned} tuned baseline selections sit on an edge of their grid after its extension"
                  + ("; every loss is the paper's model at its time step, and the time-step check below says how much "
                     "of it the step gives." if sc.timestep_factors else "."))
        summary["selections_on_an_edge"] = {"edge": n_edge, "tuned": n_tuned}
        cmp.compare(doc, sc, tasks, bench, sel, init, summary)
        if variant_rows:
            doc.h(3, "codescape's own variant (not the paper's algorithm)")
            doc.p("Options beyond the paper (codescape/optim/pfo.py), frozen as a preset on tuning seeds 0-4 "
                  "(benchmarks/tune_variant.py, docs/study.md). These are the study's seeds, so this table is not the "
                  "held-out evidence: docs/results/variant/held-out.jsonl is (seeds 100-104).")
            doc.table(["task", "variant", "improvement", "next best baseline (improvement)", "margin",
                       "margin over literal GC-PFO"], variant_rows)
        cmp.held_out(doc, summary)
        doc.table(head, rows)
        ext = _extension_rows(sc, root, tasks, sel)
        summary["grid_extensions"] = ext
        doc.p(f"Grid extensions: a tuned baseline whose selected value was the smallest or largest of its grid was run "
              f"at the next value beyond it (the grid's spacing, every seed), until the selected value was inside or "
              f"{sc.grid_extensions} value{'s' if sc.grid_extensions != 1 else ''} beyond the grid's end had been run. "
              + ("Every extension:" if ext else "None was needed."))
        if ext:
            doc.table(["task", "algorithm", "hyperparameter", "values added", "not finished yet", "selected",
                       "still on an edge"], ext)
        doc.figure(path, "Confirmed best loss vs evaluations, each algorithm at its best hyperparameters: mean over "
                         f"seeds, band min-max ({sc.name} scale).")
        for t in tasks:
            if t in init:
                doc.p(f"{t}: L_init = {init[t]['L_init']:.4g} (nominal design: {init[t]['nominal_loss']:.4g}).")
        timestep(doc, root, sc, tasks, rows_all, summary)
    summary["benchmark"] = bench

    # ---------------------------------------------------------------- efficiency
    if "efficiency" in parts:
        doc.h(2, "Sample efficiency (paper: Co-Design Space Exploration)")
        doc.p(f"Each baseline at its best hyperparameters with the restart rule (patience 10, at most 250 iterations "
              f"per restart) up to M x B = {sc.efficiency_factor} x B evaluations; the factor is the evaluations it "
              "needed until its confirmed best-so-far reached GC-PFO's mean final confirmed loss, over B (an upper "
              "bound at the 40 log-spaced confirmation points); '> M' if it never did.")
        rows, eff = [], {}
        eff_tasks = [t for t in tasks if sc.efficiency_tasks is None or t in sc.efficiency_tasks]
        fig, axes = panels(max(1, len(eff_tasks)))
        sel_obj = pl.Selection(rows_all)
        for ax, t in zip(axes, eff_tasks):
            gc = bench.get(t, {}).get("selection", {}).get("gc-pfo")
            if gc is None:
                continue
            target = float(gc["mean"])
            groups = {"gc-pfo": best_config_records(root, sc, t, "gc-pfo", sel[(t, "gc-pfo")])}
            for c_algo in pl.BASELINES:
                cells = [c for c in pl.efficiency_cells(sc, [t], sel_obj) if c.algo == c_algo]
                recs = records(root, cells)
                if not recs:
                    continue
                groups[c_algo] = recs
                f = sm.efficiency_factor(curves(recs), target, sc.budget[t])
                eff.setdefault(t, {})[c_algo] = f
                ours = f"{f['median']:.3g}x" if f["median"] is not None else f"> {f['max_factor']:.3g}x (never)"
                if f["median"] is not None and f["median"] < 1:
                    ours += " (below 1: this baseline beat GC-PFO within B)"
                seeds = [r["spec"]["seed"] for r in recs]
                per_seed = ", ".join(f"seed {s_}: " + (f"{v:.3g}x" if v is not None else "never")
                                     for s_, v in zip(seeds, f["factors"]))
                paper = PAPER["efficiency"].get(c_algo)
                if t != PAPER["efficiency_task"]:
                    paper_cell = "— (the paper measures it on Locomotion_155 only)"
                else:
                    paper_cell = f"{paper:.0f}x" if paper else "— (paper: not stated)"
                rows.append([t, NAMES[c_algo], ours, f"{f['reached']}/{f['runs']}", per_seed, paper_cell])
            plot_curves(ax, groups, f"{t}: baselines up to {sc.efficiency_factor} x B", budget_line=sc.budget[t],
                         target=target)
        doc.table(["task", "baseline", "evaluations / B to reach GC-PFO (ours, median over seeds that did)",
                   "runs that reached it", "per seed", "paper (Locomotion_155, M = 1000)"], rows)
        doc.figure(save(fig, figs / "efficiency.png"), f"Sample efficiency ({sc.name} scale): dotted line B, dashed "
                                                        "line GC-PFO's mean final confirmed loss.")
        summary["efficiency"] = eff

    # ---------------------------------------------------------------- exploration
    if "exploration" in parts and sc.exploration_task in tasks:
        doc.h(2, f"Exploration (paper: Co-Design Space Exploration), {sc.exploration_task}")
        p = tsne(root, sc, sel, figs)
        if p is not None:
            doc.figure(p, f"t-SNE of designs evaluated by each algorithm at its best hyperparameters (seed 0; "
                          f"{sc.exploration_keep} designs kept per iteration), coloured by algorithm and by their loss as "
                          "evaluated (float32, not confirmed).")
        else:
            doc.p("(the exploration cells have not finished)")

    # ---------------------------------------------------------------- ablation
    if "ablation" in parts and sc.ablation_task in tasks:
        t = sc.ablation_task
        doc.h(2, f"Ablation (paper: Ablation), {t}")
        recs = records(root, pl.ablation_cells(sc))
        base_hp = {"particles": sc.particles, "sigma": sc.sigma}
        by = {}
        for r in recs:
            if r["spec"]["hparams"] == base_hp and r["spec"]["algo"] in pl.ABLATIONS:
                by.setdefault(r["spec"]["algo"], []).append(r)
        Li = init.get(t, {}).get("L_init")
        rows, gaps = [], {}
        if Li is not None and "gc-pfo" in by:
            imp_gc = float(np.mean(sm.improvement(Li, [r["result"]["best_loss"] for r in by["gc-pfo"]])))
            kp = [r for r in recs if r["spec"]["algo"] == "gc-pfo-no-p2"
                  and r["spec"]["hparams"] == {**base_hp, **pl.NO_P2_FROM_P}]
            groups = [(algo, NAMES[algo], by[algo]) for algo in pl.ABLATIONS if algo in by]
            groups += [("gc-pfo-no-p2-from-p", f"GC-PFO w/o P2, k from P = {sc.particles} (codescape)", kp)] if kp else []
            for key, label, g_recs in groups:
                L = [r["result"]["best_loss"] for r in g_recs]
                imp = float(np.mean(sm.improvement(Li, L)))
                g = sm.gap(imp_gc, imp) if key != "gc-pfo" else None
                if g is not None:
                    gaps[key] = g
                paper = PAPER["ablation_gap"].get(key)
                rows.append([label, f"{np.mean(L):.4g} ± {np.std(L):.2g}", pct(imp), pct(g) if g is not None else "—",
                             f"{paper}%" if paper else "—"])
        doc.table(["variant", "confirmed best (mean ± std)", "improvement", "gap to GC-PFO (ours)", "gap (paper)"], rows)
        cmp.variant_ablation(doc, sc, recs, Li, base_hp, summary)
        fig, axes = panels(1)
        plot_curves(axes[0], by, f"{t} (B = {sc.ablation_budget or sc.budget[t]}, {len(sc.seeds)} seeds)")
        iters = (sc.ablation_budget or sc.budget[t]) // population(sc, t)
        n = cmp.dim(sc, t)
        if n > sc.particles:
            doc.p(f"C has rank at most P = {sc.particles} (particles per region), so the paper's w/o P2 (k falls "
                  f"from n = {n} to 1) cuts nothing while k >= P: it equals GC-PFO for the first "
                  f"{(n - sc.particles) / (n - 1):.0%} of the run. The row 'k from P' lets k fall from P instead.")
        if iters <= 20:
            doc.p(f"Note: these runs have {iters} iterations; w/o P3 restricts the steps only from iteration 20 on "
                  "(the paper's rule), so at this scale it equals GC-PFO.")
        doc.figure(save(fig, figs / "ablation.png"), "Ablation: confirmed best loss vs evaluations (mean, band min-max).")
        summary["ablation_gap"] = gaps

    # ---------------------------------------------------------------- landscape
    if "landscape" in parts:
        landscape(doc, root, sc, tasks, figs, summary)

    # ---------------------------------------------------------------- readings
    if "readings" in parts:
        readings(doc, root, sc, tasks, figs, summary, sel, init)

    # ---------------------------------------------------------------- designs
    if "designs" in parts:
        doc.h(2, "Best co-designs (paper: Results)")
        from .runner import best_designs

        checked = {r["source"]: r["losses"] for r in (load(root, c)["result"] for c in
                   pl.timestep_cells(sc, tasks, pl.Selection(rows_all)) if is_done(root, c))}
        for c in pl.stage3(sc, parts, tasks, best_designs(root, sc, tasks)):
            if not is_done(root, c):
                continue
            r = load(root, c)["result"]
            d = cell_dir(root, c)
            src = r["source"].split("/")
            refined = "".join(f", at dt / {f}: {v:.4g}" for f, v in checked.get(r["source"], {}).items() if f != "1")
            doc.figure(d / r["png"], f"{c.task}: the best confirmed design of the benchmark ({src[2]}, {src[-2]}), "
                                     f"loss {r['loss']:.4g}" + (f" (time-step check{refined})" if refined else ""))
            doc.figure(d / r["gif"], f"{c.task}: the same design moving")

    # ---------------------------------------------------------------- failures, configuration
    doc.h(2, "Failed cells")
    if failed:
        doc.table(["cell", "error"], [[k, v["error"]] for k, v in failed.items()])
    else:
        doc.p("None.")
    doc.h(2, "Configuration, versions, machine")
    doc.pre(json.dumps({"scale": info["scale"], "versions": info["versions"], "machine": machine(),
                        "executor": info.get("executor")}, indent=1, default=str))
    cio.save_json(root / "summary.json", summary)
    md = "".join(s if s.endswith("\n") else s + "\n" for s in doc.md)
    cio.atomic_write(root / "report.md", md.encode())
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>codescape study: " + html.escape(sc.name)
            + "</title><style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
              "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;font-size:13px}"
              "img.fig{max-width:100%}figcaption{font-size:13px;color:#444}pre{background:#f4f4f4;padding:1em;"
              "overflow:auto;font-size:12px}</style></head><body>" + "\n".join(doc.html) + "</body></html>")
    return cio.atomic_write(root / "report.html", page.encode())


def _frozen(recs) -> str:
    """``frozen of all`` region-iterations over the records (regions whose gradients were all zero)."""
    got = [r["result"] for r in recs if "region_iterations" in r["result"]]
    total = sum(g["region_iterations"] for g in got)
    if not got or total == 0:
        return "—"
    return f"{sum(g['frozen_region_iterations'] for g in got)} of {total}"


def _tuplify(sc: Scale) -> Scale:
    import dataclasses

    ev = {k: tuple(v) for k, v in sc.evo_populations.items()}
    return dataclasses.replace(sc, evo_populations=ev)


def _grid(sc, root, task, algo, population, pending: bool = False) -> tuple[str, list[float], list[float]]:
    """``(hyperparameter, the scale's grid, the values run past it)`` of a tuned baseline at
    one population; a value counts as run once every seed of it has finished (``pending``:
    the values planned past the grid that have not)."""
    key = pl.TUNED[algo]
    cells = [c for c in pl.benchmark(sc, task, root) if c.algo == algo and set(c.hparams) == {key}
             and c.population == population]
    base = sorted({float(c.hparams[key]) for c in pl.benchmark_cells(sc, task) if c.algo == algo})
    done = {}
    for c in cells:
        v = float(c.hparams[key])
        done[v] = done.get(v, True) and is_done(root, c)
    ran = sorted(v for v, ok in done.items() if ok != pending)
    return key, base, [v for v in ran if v not in base]


def _grid_edge(sc, root, task, algo, best) -> str:
    """' (edge of the grid)' when the selected value is still the smallest or largest run
    (after any extension: then the limit of ``grid_extensions`` was reached)."""
    if algo not in pl.TUNED or pl.TUNED[algo] not in best["hparams"]:
        return ""
    key, base, ext = _grid(sc, root, task, algo, best["population"])
    ran = sorted(base + ext)
    if len(ran) < 2:
        return ""
    v = float(best["hparams"][key])
    return " (edge of the grid)" if v in (ran[0], ran[-1]) else ""


def _extension_rows(sc, root, tasks, sel) -> list[list]:
    rows = []
    for t in tasks:
        for algo in pl.TUNED:
            best = sel.get((t, algo))
            if best is None:
                continue
            key, base, ext = _grid(sc, root, t, algo, best["population"])
            waiting = _grid(sc, root, t, algo, best["population"], pending=True)[2]
            if ext or waiting:
                edge = _grid_edge(sc, root, t, algo, best)
                still = (f"yes: the limit ({sc.grid_extensions} beyond the grid) was reached" if edge and not waiting
                         else "yes: its extension has not finished" if edge else "no")
                rows.append([t, NAMES[algo], key, ", ".join(f"{v:.3g}" for v in ext) or "—",
                             ", ".join(f"{v:.3g}" for v in waiting) or "—", f"{best['hparams'][key]:.3g}", still])
    return rows


def _time_table(doc, root, sc, parts, tasks, summary):
    """Compute minutes per task: the optimisation runs of stage 1, the landscape, stage 2, the rest."""
    from .runner import best_designs, selection

    sel = selection(root, sc, tasks)
    runs = [c for c in pl.stage1(sc, parts, tasks) if c.kind == "optimize"]
    runs += [c for t in tasks for c in pl.benchmark(sc, t, root) if c.id not in {r.id for r in runs}]
    groups = {"runs (benchmark, ablation, readings)": runs,
              "landscape": [c for c in pl.stage1(sc, parts, tasks) if c.kind == "landscape"],
              "time-step check, efficiency and bounds": pl.stage2(sc, parts, tasks, sel),
              "L_init and renderings": [c for c in pl.stage1(sc, parts, tasks) if c.kind == "init"]
              + pl.stage3(sc, parts, tasks, best_designs(root, sc, tasks))}
    rows, out = [], {}
    for t in tasks:
        mins = {g: sum(cell_seconds(load(root, c)) for c in cs if c.task == t and is_done(root, c)) / 60
                for g, cs in groups.items()}
        out[t] = mins
        rows.append([t, *[f"{v:.1f}" for v in mins.values()], f"{sum(mins.values()):.1f}"])
    summary["minutes"] = out
    doc.table(["task (compute minutes)", *groups, "total"], rows)
