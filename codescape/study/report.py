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

import base64
import html
import json
import math
import os
import platform
from pathlib import Path

import numpy as np

from .. import io as cio
from . import plan as pl
from . import summarise as sm
from .cells import cell_dir, is_done, load
from .scales import READINGS, TASKS, Scale

__all__ = ["write_report", "PAPER"]

#: the paper's headline numbers (sections "Results", "Co-Design Space Exploration", "Ablation")
PAPER = {
    "margin": {"locomotion_84": (29.0, "ga"), "locomotion_155": (54.0, "cma-es"), "manipulation_216": (25.0, None),
               "manipulation_320": (39.0, None)},
    "margin_mean": 36.0,
    "efficiency": {"cma-es": 80.0, "ga": 270.0, "adam": 950.0},
    "ablation_gap": {"pfo": 58.0, "gc-pfo-no-p2": 50.1, "gc-pfo-no-p3": 14.9},
    "patterns": [
        "1. within a region quality varies along a low-dimensional manifold (a steep eigenspectrum)",
        "2. higher-quality regions have a greater effective dimensionality",
        "3. morphology and control contributions become more balanced as quality improves",
    ],
}

NAMES = {"gc-pfo": "GC-PFO", "pfo": "PFO", "sgd": "SGD", "adam": "Adam", "cma-es": "CMA-ES", "ga": "GA",
         "gc-pfo-no-p2": "GC-PFO w/o P2", "gc-pfo-no-p3": "GC-PFO w/o P3"}
COLOURS = {"gc-pfo": "tab:red", "pfo": "tab:orange", "sgd": "tab:green", "adam": "tab:olive", "cma-es": "tab:blue",
           "ga": "tab:purple", "gc-pfo-no-p2": "tab:brown", "gc-pfo-no-p3": "tab:pink"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _fmt(v, digits=4):
    if v is None:
        return "—"
    if isinstance(v, str):
        return v
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if not np.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
    return f"{v:.{digits}g}"


def _pct(v):
    return "—" if v is None or not np.isfinite(v) else f"{100 * v:.1f}%"


class _Doc:
    """Sections of markdown and HTML written side by side."""

    def __init__(self, root: Path):
        self.root = root
        self.md: list[str] = []
        self.html: list[str] = []
        self.figures: list[str] = []

    def h(self, level: int, text: str):
        self.md.append(f"{'#' * level} {text}\n")
        self.html.append(f"<h{level}>{html.escape(text)}</h{level}>")

    def p(self, text: str):
        self.md.append(text + "\n")
        self.html.append(f"<p>{html.escape(text)}</p>")

    def table(self, header: list[str], rows: list[list]):
        if not rows:
            self.p("(no finished cells for this table)")
            return
        cells = [[_fmt(c) if not isinstance(c, str) else c for c in r] for r in rows]
        self.md.append("| " + " | ".join(header) + " |\n| " + " | ".join("---" for _ in header) + " |\n"
                       + "".join("| " + " | ".join(r) + " |\n" for r in cells))
        self.html.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"
                         + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in cells)
                         + "</table>")

    def figure(self, path: Path, caption: str):
        rel = os.path.relpath(path, self.root)
        self.figures.append(rel)
        self.md.append(f"![{caption}]({rel})\n\n*{caption}*\n")
        mime = "image/gif" if path.suffix == ".gif" else "image/png"
        data = base64.b64encode(path.read_bytes()).decode()
        self.html.append(f'<figure><img class="fig" alt="{html.escape(caption)}" src="data:{mime};base64,{data}">'
                         f"<figcaption>{html.escape(caption)}</figcaption></figure>")

    def pre(self, text: str):
        self.md.append("```\n" + text + "\n```\n")
        self.html.append(f"<pre>{html.escape(text)}</pre>")


def _records(root: Path, cells) -> list[dict]:
    return [load(root, c) for c in cells if is_done(root, c)]


def _curves(records):
    return [r["result"]["curve"] for r in records]


def _best_config_records(root, sc, task, algo, best):
    """Benchmark records of ``algo`` at its selected configuration."""
    cells = [c for c in pl.benchmark_cells(sc, task) if c.algo == algo and c.hparams == best["hparams"]
             and c.population == best["population"]]
    return _records(root, cells)


def _plot_curves(ax, groups: dict, title: str, budget_line=None, target=None):
    for algo, recs in groups.items():
        e, m, lo, hi = sm.curve_band(_curves(recs))
        if e.size == 0:
            continue
        ax.plot(e, m, color=COLOURS.get(algo), label=f"{NAMES.get(algo, algo)} ({len(recs)})")
        ax.fill_between(e, lo, hi, color=COLOURS.get(algo), alpha=0.15)
    if target is not None:
        ax.axhline(target, color="k", ls="--", lw=1, label="GC-PFO's final loss")
    if budget_line is not None:
        ax.axvline(budget_line, color="grey", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("evaluations")
    ax.set_ylabel("confirmed best loss")
    ax.legend(fontsize=7)


def _panels(n):
    plt = _plt()
    cols = min(n, 2)
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 4.2 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    return fig, list(axes.flat[:n])


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    _plt().close(fig)
    return path


def write_report(root) -> Path:
    """Write the report of the study in ``root``; returns ``root/report.html``."""
    root = Path(root)
    info = cio.load_json(root / "study.json")
    sc = Scale(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in info["scale"].items()})
    sc = _tuplify(sc)
    parts, tasks = info["only"]["parts"], info["only"]["tasks"]
    failed = cio.load_json(root / "failed.json") if (root / "failed.json").exists() else {}
    figs = root / "figures"
    doc = _Doc(root)
    summary: dict = {"scale": sc.name, "tasks": list(tasks), "parts": list(parts)}
    seconds = sum(load(root, c)["seconds"] for c in _all_cells(sc, parts, tasks, root) if is_done(root, c))
    summary["cell_seconds"] = seconds

    doc.h(1, f"Scale: {sc.name} — codescape study report")
    doc.p(f"What was run: the study of Vaish & Brock (RA-L 2026) at the '{sc.name}' scale on {', '.join(tasks)} "
          f"(parts: {', '.join(parts)}). Every loss is a confirmed loss: the design re-evaluated alone in float64 "
          f"(codescape.confirm), not the float32 value it was found with. Cells took {seconds / 60:.1f} min of "
          f"compute in total on this machine ({_machine()}).")
    doc.p("Sizes: " + "; ".join(f"{t}: B = {sc.budget[t]} evaluations, task settings {sc.tasks[t] or 'as the paper'}, "
                                 f"population {sc.population.get(t) or 'task default'}" for t in tasks)
          + f"; seeds {list(sc.seeds)}; SGD/Adam learning rates {[float(f'{v:.3g}') for v in sc.learning_rates]}; "
          f"CMA-ES/GA sigma {list(sc.evo_sigmas)} x populations {dict((t, list(sc.evo_populations[t])) for t in tasks)}; "
          f"GC-PFO/PFO {sc.particles} particles per region, sigma {sc.sigma}.")

    # ---------------------------------------------------------------- benchmark
    init = {}
    for c in pl.init_cells(sc, tasks):
        if is_done(root, c):
            init[c.task] = load(root, c)["result"]
    rows_all = []
    for t in tasks:
        rows_all += [r for r in _rows(_records(root, pl.benchmark_cells(sc, t)))]
    sel = sm.select_best(rows_all)
    bench = {}
    if {"benchmark", "efficiency", "designs"} & set(parts):
        doc.h(2, "Benchmark (paper: Results, Fig. 4)")
        doc.p("L_init is the mean confirmed loss of designs drawn from the distribution every algorithm starts from "
              f"(uniform in [-0.5, 0.5]^n, {sc.init_designs} designs, seed 0). Improvement = (L_init - L_best) / |L_init|; "
              "each algorithm at its best hyperparameters (lowest mean confirmed best loss over seeds). GC-PFO's margin = "
              "(imp_GC-PFO - imp_next) / |imp_next| over the best of SGD, Adam, CMA-ES and GA.")
        head = ["task", "algorithm", "best hyperparameters", "population", "confirmed best (mean ± std)",
                "as found (mean)", "improvement"]
        rows, margin_rows = [], []
        fig, axes = _panels(len(tasks))
        for ax, t in zip(axes, tasks):
            if t not in init:
                continue
            Li = init[t]["L_init"]
            groups, imps = {}, {}
            for algo in pl.ALGORITHMS:
                best = sel.get((t, algo))
                if best is None:
                    continue
                recs = _best_config_records(root, sc, t, algo, best)
                groups[algo] = recs
                found = float(np.mean([r["result"]["found_best_loss"] for r in recs]))
                imp = float(np.mean(sm.improvement(Li, best["losses"])))
                imps[algo] = imp
                rows.append([t, NAMES[algo], json.dumps(best["hparams"]), best["population"],
                             f"{best['mean']:.4g} ± {best['std']:.2g}", found, _pct(imp)])
            _plot_curves(ax, groups, f"{t} (B = {sc.budget[t]}, {len(sc.seeds)} seeds; band: min-max)")
            bench[t] = {"L_init": Li, "improvement": imps, "selection": {a: sel[(t, a)] for a in groups}}
            base = {a: v for a, v in imps.items() if a in pl.BASELINES}
            if "gc-pfo" in imps and base:
                nxt = max(base, key=base.get)
                m = sm.margin(imps["gc-pfo"], base[nxt])
                p, palgo = PAPER["margin"][t]
                bench[t]["margin"] = {"next": nxt, "margin": m}
                margin_rows.append([t, _pct(imps["gc-pfo"]), f"{NAMES[nxt]} {_pct(base[nxt])}", _pct(m),
                                    f"{p:.0f}%" + (f" ({NAMES[palgo]})" if palgo else ""),
                                    f"{100 * m - p:+.1f} points"])
        path = _save(fig, figs / "benchmark.png")
        doc.h(3, "Headline: GC-PFO's margin over the next best baseline (literal reading)")
        doc.table(["task", "GC-PFO improvement", "next best (improvement)", "margin (ours)", "margin (paper)",
                   "ours - paper"], margin_rows)
        ms = [bench[t]["margin"]["margin"] for t in bench if "margin" in bench[t]]
        if ms:
            summary["margin_mean"] = float(np.mean(ms))
            doc.p(f"Mean margin over the tasks run: {_pct(float(np.mean(ms)))} (paper: {PAPER['margin_mean']:.0f}% over "
                  f"all four tasks). "
                  + ("GC-PFO is not the best algorithm on every task here; the table says where." if min(ms) < 0 else
                     "GC-PFO leads on every task run."))
        doc.table(head, rows)
        doc.figure(path, "Confirmed best loss vs evaluations, each algorithm at its best hyperparameters: mean over "
                         f"seeds, band min-max ({sc.name} scale).")
        for t in tasks:
            if t in init:
                doc.p(f"{t}: L_init = {init[t]['L_init']:.4g} (nominal design: {init[t]['nominal_loss']:.4g}).")
    summary["benchmark"] = bench

    # ---------------------------------------------------------------- efficiency
    if "efficiency" in parts:
        doc.h(2, "Sample efficiency (paper: Fig. 5b)")
        doc.p(f"Each baseline at its best hyperparameters with the restart rule (patience 10, at most 250 iterations "
              f"per restart) up to M x B = {sc.efficiency_factor} x B evaluations; the factor is the evaluations it "
              "needed until its confirmed best-so-far reached GC-PFO's mean final confirmed loss, over B (an upper "
              "bound at the 40 log-spaced confirmation points); '> M' if it never did.")
        rows, eff = [], {}
        fig, axes = _panels(len(tasks))
        sel_obj = pl.Selection(rows_all)
        for ax, t in zip(axes, tasks):
            gc = bench.get(t, {}).get("selection", {}).get("gc-pfo")
            if gc is None:
                continue
            target = float(gc["mean"])
            groups = {"gc-pfo": _best_config_records(root, sc, t, "gc-pfo", sel[(t, "gc-pfo")])}
            for c_algo in pl.BASELINES:
                cells = [c for c in pl.efficiency_cells(sc, [t], sel_obj) if c.algo == c_algo]
                recs = _records(root, cells)
                if not recs:
                    continue
                groups[c_algo] = recs
                f = sm.efficiency_factor(_curves(recs), target, sc.budget[t])
                eff.setdefault(t, {})[c_algo] = f
                ours = f"{f['median']:.3g}x" if f["median"] is not None else f"> {f['max_factor']:.3g}x (never)"
                paper = PAPER["efficiency"].get(c_algo)
                rows.append([t, NAMES[c_algo], ours, f"{f['reached']}/{f['runs']}",
                             f"{paper:.0f}x" if paper else "— (paper: plateaus)"])
            _plot_curves(ax, groups, f"{t}: baselines up to {sc.efficiency_factor} x B", budget_line=sc.budget[t],
                         target=target)
        doc.table(["task", "baseline", "evaluations / B to reach GC-PFO (ours)", "runs that reached it",
                   "paper (all tasks)"], rows)
        doc.figure(_save(fig, figs / "efficiency.png"), f"Sample efficiency ({sc.name} scale): dotted line B, dashed "
                                                        "line GC-PFO's mean final confirmed loss.")
        summary["efficiency"] = eff

    # ---------------------------------------------------------------- exploration
    if "exploration" in parts and sc.exploration_task in tasks:
        doc.h(2, f"Exploration (paper: Fig. 5a), {sc.exploration_task}")
        p = _tsne(root, sc, sel, figs)
        if p is not None:
            doc.figure(p, f"t-SNE of designs evaluated by each algorithm at its best hyperparameters (seed 0; "
                          f"{sc.exploration_keep} designs kept per iteration), by algorithm and by confirmed-precision-"
                          "free float32 loss as evaluated (colour).")
        else:
            doc.p("(the exploration cells have not finished)")

    # ---------------------------------------------------------------- ablation
    if "ablation" in parts and sc.ablation_task in tasks:
        t = sc.ablation_task
        doc.h(2, f"Ablation (paper: Fig. 5c), {t}")
        recs = _records(root, pl.ablation_cells(sc))
        by = {}
        for r in recs:
            by.setdefault(r["spec"]["algo"], []).append(r)
        Li = init.get(t, {}).get("L_init")
        rows, gaps = [], {}
        if Li is not None and "gc-pfo" in by:
            imp_gc = float(np.mean(sm.improvement(Li, [r["result"]["best_loss"] for r in by["gc-pfo"]])))
            for algo in pl.ABLATIONS:
                if algo not in by:
                    continue
                L = [r["result"]["best_loss"] for r in by[algo]]
                imp = float(np.mean(sm.improvement(Li, L)))
                g = sm.gap(imp_gc, imp) if algo != "gc-pfo" else None
                if g is not None:
                    gaps[algo] = g
                paper = PAPER["ablation_gap"].get(algo)
                rows.append([NAMES[algo], f"{np.mean(L):.4g} ± {np.std(L):.2g}", _pct(imp), _pct(g) if g is not None else "—",
                             f"{paper}%" if paper else "—"])
        doc.table(["variant", "confirmed best (mean ± std)", "improvement", "gap to GC-PFO (ours)", "gap (paper)"], rows)
        fig, axes = _panels(1)
        _plot_curves(axes[0], by, f"{t} (B = {sc.ablation_budget or sc.budget[t]}, {len(sc.seeds)} seeds)")
        doc.figure(_save(fig, figs / "ablation.png"), "Ablation: confirmed best loss vs evaluations (mean, band min-max).")
        summary["ablation_gap"] = gaps

    # ---------------------------------------------------------------- landscape
    if "landscape" in parts:
        _landscape(doc, root, sc, tasks, figs, summary)

    # ---------------------------------------------------------------- readings
    if "readings" in parts:
        _readings(doc, root, sc, tasks, figs, summary, sel, init)

    # ---------------------------------------------------------------- designs
    if "designs" in parts:
        doc.h(2, "Best co-designs (paper: Fig. 4)")
        from .runner import best_designs

        for c in pl.stage3(sc, parts, tasks, best_designs(root, sc, tasks)):
            if not is_done(root, c):
                continue
            r = load(root, c)["result"]
            d = cell_dir(root, c)
            src = r["source"].split("/")
            doc.figure(d / r["png"], f"{c.task}: the best confirmed design of the benchmark ({src[2]}, {src[-2]}), "
                                     f"loss {r['loss']:.4g}")
            doc.figure(d / r["gif"], f"{c.task}: the same design moving")

    # ---------------------------------------------------------------- failures, configuration
    doc.h(2, "Failed cells")
    if failed:
        doc.table(["cell", "error"], [[k, v["error"]] for k, v in failed.items()])
    else:
        doc.p("None.")
    doc.h(2, "Configuration, versions, machine")
    doc.pre(json.dumps({"scale": info["scale"], "versions": info["versions"], "machine": _machine(),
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


def _tuplify(sc: Scale) -> Scale:
    import dataclasses

    ev = {k: tuple(v) for k, v in sc.evo_populations.items()}
    return dataclasses.replace(sc, evo_populations=ev)


def _rows(records):
    from .runner import benchmark_rows

    return benchmark_rows(records)


def _all_cells(sc, parts, tasks, root):
    from .runner import best_designs

    cells = pl.stage1(sc, parts, tasks)
    sel = pl.Selection([r for t in tasks for r in _rows(_records(root, pl.benchmark_cells(sc, t)))])
    cells += pl.stage2(sc, parts, tasks, sel)
    cells += pl.stage3(sc, parts, tasks, best_designs(root, sc, tasks))
    return cells


def _machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} CPU cores, {platform.platform()}"


def _tsne(root, sc, sel, figs):
    from sklearn.manifold import TSNE

    t = sc.exploration_task
    X, L, A = [], [], []
    for algo in pl.ALGORITHMS:
        best = sel.get((t, algo))
        if best is None:
            continue
        cells = [c for c in pl.benchmark_cells(sc, t) if c.algo == algo and c.hparams == best["hparams"]
                 and c.population == best["population"] and c.seed == sc.seeds[0]]
        for c in cells:
            f = cell_dir(root, c) / "explored.npz"
            if is_done(root, c) and f.exists():
                z = cio.load_npz(f)
                X.append(z["X"])
                L.append(z["loss"])
                A += [algo] * len(z["loss"])
    if not X:
        return None
    X, L, A = np.concatenate(X), np.concatenate(L), np.asarray(A)
    perplexity = float(min(30.0, max(2.0, (len(X) - 1) / 3.0)))
    Y = TSNE(n_components=2, perplexity=perplexity, init="pca", random_state=0).fit_transform(X)
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5))
    for algo in dict.fromkeys(A):
        m = A == algo
        a1.scatter(Y[m, 0], Y[m, 1], s=5, color=COLOURS.get(algo), label=NAMES.get(algo, algo), alpha=0.6)
    a1.legend(fontsize=8, markerscale=3)
    a1.set_title(f"{t}: designs evaluated, by algorithm ({len(X)} points)")
    Lc = np.clip(L, np.nanpercentile(L, 1), np.nanpercentile(L, 99))
    s = a2.scatter(Y[:, 0], Y[:, 1], s=5, c=Lc, cmap="viridis_r")
    fig.colorbar(s, ax=a2, label="loss as evaluated (float32)")
    a2.set_title("by loss (lower is better)")
    return _save(fig, figs / "exploration_tsne.png")


def _landscape(doc, root, sc, tasks, figs, summary):
    from ..analysis import figures as af
    from ..analysis.regions import RegionSet

    doc.h(2, "Landscape structure (paper: Identifying Landscape Structure, Figs. 2-3)")
    doc.p(f"Regions along a PFO trajectory ({sc.landscape_regions} per task at this scale; paper 1,000), N samples per "
          "region with sigma = 0.2. Each pattern is stated as numbers under three readings of the gradients: raw (the "
          "paper), unit-normalised (every sample weighs the same in C) and norm-clipped (norms above the region's "
          "median scaled down to it). The tail columns say how much one gradient dominates a region.")
    dirs, rows, pats, sets_dim = {}, [], {}, {}
    for c in pl.landscape_cells(sc, tasks):
        if is_done(root, c):
            dirs[c.task] = cell_dir(root, c)
    if not dirs:
        doc.p("(no landscape cells have finished)")
        return
    for t, d in dirs.items():
        rs = RegionSet.load(d)
        sets_dim[t] = rs.means.shape[1]
        tail = rs.column("grad_norm_tail")
        share = rs.column("top_trace_share")
        for reading in ("raw", "unit", "clipped"):
            p = sm.patterns(rs.rows, reading)
            pats.setdefault(t, {})[reading] = p
            rows.append([t, reading, f"{p['k90_median']:.3g} ({p['k90_min']:.0f}-{p['k90_max']:.0f}) of {rs.means.shape[1]}",
                         p["ed_median"], p["ed_slope"], p["ed_spearman"], p["morph_low"], p["morph_high"],
                         f"{np.nanmedian(tail):.3g} (max {np.nanmax(tail):.3g})" if reading == "raw" else "",
                         f"{np.nanmedian(share):.2f}" if reading == "raw" else ""])
    doc.table(["task", "reading", "eigenvectors for 90% (median, range)", "ED median", "ED vs quality slope",
               "ED vs quality Spearman", "morphology share, lowest-quality bin", "highest-quality bin",
               "max/median gradient norm (median over regions)", "share of tr C of the largest gradient"], rows)
    verdict = []
    for t, by in pats.items():
        dim = sets_dim[t]
        for reading, p in by.items():
            v2 = "holds" if p["ed_spearman"] > 0 else "does not hold"
            v3 = "holds" if abs(p["morph_high"] - 0.5) < abs(p["morph_low"] - 0.5) else "does not hold"
            verdict.append([t, reading, f"{p['k90_median']:.3g} of {dim} dimensions",
                            f"{v2} (Spearman {p['ed_spearman']:+.2f})",
                            f"{v3} (morphology {p['morph_low']:.2f} -> {p['morph_high']:.2f})"])
    doc.p("Paper: " + "; ".join(PAPER["patterns"]) + ". Pattern 2 is read as a positive rank correlation of ED with "
          "quality; pattern 3 as the highest-quality bin closer to a 50/50 morphology/control balance than the lowest.")
    doc.table(["task", "reading", "pattern 1: median eigenvectors for 90%", "pattern 2", "pattern 3"], verdict)
    summary["patterns"] = pats
    sets = {t: RegionSet.load(d) for t, d in dirs.items()}
    bins = max(2, min(10, sc.landscape_regions // 4))
    for stem, fn, cap in (("eigenspectrum", af.plot_eigenspectrum, "cumulative explained variance per eigenvector "
                                                                    "(mean, min-max over regions; raw gradients)"),
                          ("dimensionality", lambda s, o: af.plot_dimensionality(s, o, bins), "ED vs region quality "
                                                                                              "(binned; raw gradients)"),
                          ("coupling", lambda s, o: af.plot_coupling(s, o, bins), "morphology / control contribution vs "
                                                                                   "region quality (binned; raw)")):
        paths = fn(sets, figs)
        png = [p for p in paths if str(p).endswith(".png")]
        if png:
            doc.figure(Path(png[0]), f"Landscape: {cap}, {sc.name} scale.")
    plt = _plt()
    fig, axes = _panels(len(sets))
    for ax, (t, rs) in zip(axes, sets.items()):
        q = rs.column("quality")
        for reading, colour in (("raw", "tab:blue"), ("unit", "tab:red"), ("clipped", "tab:green")):
            ax.scatter(q, rs.column(f"ed_{reading}"), s=8, color=colour, label=reading)
        ax.set_xlabel("region quality (-best loss, confirmed)")
        ax.set_ylabel("effective dimensionality")
        ax.set_yscale("log")
        ax.set_title(t)
        ax.legend(fontsize=8)
    doc.figure(_save(fig, figs / "landscape_readings.png"), "ED of every region under each reading of its gradients.")
    for t, rs in sets.items():
        region = int(np.nanargmax(rs.column("quality")))
        from .. import tasks as tk

        task = tk.from_record(rs.config["task"], rs.config["task_config"])
        mc, eig = af._region_panels(task, rs, region)
        grid = sc.slice_grid
        paths = af.plot_slices(task, rs.means[region], mc, figs, f"slices_{t}", n=grid)[0]
        png = [p for p in paths if str(p).endswith(".png")]
        if png:
            doc.figure(Path(png[0]), f"{t}: loss slices through the best region along the strongest / weakest "
                                     f"morphology and control coordinates ({grid} x {grid} grid).")


def _readings(doc, root, sc, tasks, figs, summary, sel, init):
    doc.h(2, "The choices the paper leaves open")
    out = {}
    for t in sc.readings_tasks:
        if t not in tasks:
            continue
        recs = _records(root, pl.readings_cells(sc, t))
        by: dict = {}
        for r in recs:
            s = r["spec"]
            key = (s["algo"], s["hparams"].get("cov_from", "resampled"), s["hparams"].get("loss_scaling", "raw"),
                   s["hparams"].get("grad_norm", "raw"))
            by.setdefault(key, []).append(r["result"]["best_loss"])
        rows = []
        for reading in READINGS:
            c, s_, g = reading
            vals = [by.get((a, c, s_, g)) for a in ("gc-pfo", "gc-pfo-no-p2", "gc-pfo-no-p3")]
            pfo = by.get(("pfo", "resampled", s_, "raw"))
            cells = [f"{np.mean(v):.4g}" if v else "—" for v in vals]
            diff = (np.mean(vals[0]) - np.mean(pfo)) if vals[0] and pfo else None
            rows.append([pl.reading_label(reading), *cells, f"{np.mean(pfo):.4g}" if pfo else "—",
                         f"{diff:+.4g}" if diff is not None else "—"])
            out.setdefault(t, {})[pl.reading_label(reading)] = {"gc-pfo": vals[0], "pfo": pfo}
        doc.p(f"{t}: mean confirmed best loss over {len(sc.seeds)} seeds (B = {sc.budget[t]}); PFO under the same loss "
              "scaling (it has no C). The first row is the literal reading (the benchmark's).")
        doc.table(["reading", "GC-PFO", "w/o P2", "w/o P3", "PFO", "GC-PFO - PFO (negative: GC-PFO better)"], rows)
        brow = []
        sel_obj = pl.Selection([r for r in _rows(_records(root, pl.benchmark_cells(sc, t)))])
        groups: dict = {}
        for c in pl.bounds_cells(sc, t, sel_obj):
            if is_done(root, c):
                groups.setdefault((c.algo, c.hparams.get("bounds", "clip")), []).append(load(root, c)["result"]["best_loss"])
        for (algo, bounds), L in groups.items():
            brow.append([NAMES[algo], bounds, json.dumps(sel_obj.get(t, algo)["hparams"]), f"{np.mean(L):.4g} ± {np.std(L):.2g}"])
        doc.p("CMA-ES and GA at their selected hyperparameters, told the clipped samples ('clip') or their own "
              "unclipped samples, evaluated clipped ('evaluate-clipped').")
        doc.table(["algorithm", "bounds", "hyperparameters", "confirmed best (mean ± std)"], brow)
    summary["readings"] = out
    # GC-PFO's diagnostics over iterations (benchmark, literal reading)
    plt = _plt()
    cols = ["survivors", "ed", "lam_max", "step_rms", "on_bounds", "diverged"]
    fig, axes = plt.subplots(2, 3, figsize=(14, 7))
    any_ = False
    for t in tasks:
        best = sel.get((t, "gc-pfo"))
        if best is None:
            continue
        for r in _best_config_records(root, sc, t, "gc-pfo", best):
            h = cio.read_table(root / "cells" / r["id"] / "history.csv")
            e = [row["evaluations"] for row in h]
            for ax, col in zip(axes.flat, cols):
                ax.plot(e, [row[col] for row in h], color=f"C{TASKS.index(t)}", alpha=0.6,
                        label=t if r["spec"]["seed"] == sc.seeds[0] else None)
            any_ = True
    if any_:
        for ax, col in zip(axes.flat, cols):
            ax.set_title({"survivors": "distinct survivors per region (mean)", "ed": "ED of C (median over regions)",
                          "lam_max": "largest normalised eigenvalue (max)", "step_rms": "RMS step length (box units)",
                          "on_bounds": "fraction of coordinates on the bounds", "diverged": "fraction diverged"}[col],
                         fontsize=9)
            ax.set_xlabel("evaluations")
        axes.flat[0].legend(fontsize=7)
        doc.figure(_save(fig, figs / "gcpfo_diagnostics.png"), "GC-PFO's inner workings over iterations (literal "
                                                               "reading, benchmark runs, every seed).")
    else:
        plt.close(fig)
