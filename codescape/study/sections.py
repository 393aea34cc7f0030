"""The report's longer sections: exploration (t-SNE), landscape structure, the open choices."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import io as cio
from . import plan as pl
from . import summarise as sm
from .cells import cell_dir, is_done, load
from .document import COLOURS, NAMES, PAPER, best_config_records, panels, pct, plt_, population, records, save
from .scales import READINGS, TASKS

def tsne(root, sc, sel, figs):
    from sklearn.manifold import TSNE

    t = sc.exploration_task
    X, L, A = [], [], []
    for c in pl.exploration_cells(sc, root, sel):
        f = cell_dir(root, c) / "explored.npz"
        if is_done(root, c) and f.exists():
            z = cio.load_npz(f)
            X.append(z["X"])
            L.append(z["loss"])
            A += [c.algo] * len(z["loss"])
    if not X:
        return None
    X, L, A = np.concatenate(X), np.concatenate(L), np.asarray(A)
    perplexity = float(min(30.0, max(2.0, (len(X) - 1) / 3.0)))
    Y = TSNE(n_components=2, perplexity=perplexity, init="pca", random_state=0).fit_transform(X)
    plt = plt_()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5))
    for algo in dict.fromkeys(A):
        m = A == algo
        a1.scatter(Y[m, 0], Y[m, 1], s=5, color=COLOURS.get(algo), label=NAMES.get(algo, algo), alpha=0.6)
    a1.legend(fontsize=8, markerscale=3)
    a1.set_title(f"{t}: {len(X)} designs evaluated, by algorithm", fontsize=10)
    from .cells import _make_task

    worst = _make_task(t, json.dumps(dict(sc.tasks[t]), sort_keys=True)).worst_loss
    bad = ~np.isfinite(L) | (L >= worst if worst is not None else False)  # diverged: apart, not on the scale
    ok = ~bad
    if ok.any():
        s = a2.scatter(Y[ok, 0], Y[ok, 1], s=5, c=L[ok], cmap="viridis_r", vmin=float(L[ok].min()),
                       vmax=float(L[ok].max()))
        fig.colorbar(s, ax=a2, label="loss as evaluated (float32; diverged excluded)")
    if bad.any():
        a2.scatter(Y[bad, 0], Y[bad, 1], s=6, marker="x", color="0.6", linewidths=0.6,
                   label=f"diverged ({int(bad.sum())}, loss {worst:g})")
        a2.legend(fontsize=8, loc="best")
    a2.set_title("by loss (lower is better; diverged apart)", fontsize=10)
    return save(fig, figs / "exploration_tsne.png")


def landscape(doc, root, sc, tasks, figs, summary):
    from ..analysis import figures as af
    from ..analysis.regions import RegionSet

    doc.h(2, "Landscape structure (paper: Identifying Landscape Structure)")
    doc.p(f"Regions along a PFO trajectory ({sc.landscape_regions} per task at this scale; paper 1,000), N samples per "
          "region with sigma = 0.2. Each pattern is stated as numbers under three readings of the gradients: raw (the "
          "paper), unit-normalised (every sample weighs the same in C) and norm-clipped (norms above the region's "
          "median scaled down to it). The tail columns say how much one gradient dominates a region; the FTLE "
          "(finite-time Lyapunov exponent of the rollout at the region's mean, from forward-mode tangents along 4 "
          "random directions, codescape.analysis.chaos) how chaotic the rollout is there: where it is high, gradients "
          "are long-tailed and a poor guide. Its Spearman correlations with the gradient-norm tail and with quality "
          "say whether chaos is where the tails and the good designs are.")
    dirs, rows, pats, sets_dim = {}, [], {}, {}
    for c in pl.landscape_cells(sc, tasks):
        if is_done(root, c):
            dirs[c.task] = cell_dir(root, c)
    if not dirs:
        doc.p("(no landscape cells have finished)")
        return
    bins = max(2, min(10, sc.landscape_regions // 4))  # the figures' bins too
    for t, d in dirs.items():
        rs = RegionSet.load(d)
        sets_dim[t] = rs.means.shape[1]
        tail = rs.column("grad_norm_tail")
        share = rs.column("top_trace_share")
        chaos = _chaos(rs, tail)
        for reading in ("raw", "unit", "clipped"):
            p = sm.patterns(rs.rows, reading, bins=bins, dim=sets_dim[t])
            pats.setdefault(t, {})[reading] = p
            rows.append([t, reading, f"{p['k90_median']:.3g} ({p['k90_min']:.0f}-{p['k90_max']:.0f}) of {rs.means.shape[1]}",
                         p["ed_median"], p["ed_slope"], p["ed_spearman"], p["morph_low"], p["morph_high"],
                         f"{np.nanmedian(tail):.3g} (max {np.nanmax(tail):.3g})" if reading == "raw" else "",
                         f"{np.nanmedian(share):.2f}" if reading == "raw" else "",
                         chaos if reading == "raw" else ""])
    doc.table(["task", "reading", "eigenvectors for 90% (median, range)", "ED median", "ED vs quality slope",
               "ED vs quality Spearman", "morphology share, lowest-quality bin", "highest-quality bin",
               "max/median gradient norm (median over regions)", "share of tr C of the largest gradient",
               "FTLE 1/s: median (max); Spearman with tail, with quality"], rows)
    verdict = []

    def ci(v):
        return f"[{v[0]:+.2f}, {v[1]:+.2f}]"

    for t, by in pats.items():
        dim = sets_dim[t]
        for reading, p in by.items():
            v = p["verdict"]
            verdict.append([t, reading,
                            f"{v['1']} (median {p['k90_median']:.3g} of {dim}, 95% CI [{p['k90_ci'][0]:.3g}, "
                            f"{p['k90_ci'][1]:.3g}])",
                            f"{v['2']} (Spearman {p['ed_spearman']:+.2f}, 95% CI {ci(p['ed_spearman_ci'])})",
                            f"{v['3']} (morphology {p['morph_low']:.2f} -> {p['morph_high']:.2f}; balance "
                            f"{p['morph_balance']:+.2f}, 95% CI {ci(p['morph_balance_ci'])})"])
    doc.p("Paper: " + "; ".join(PAPER["patterns"]) + ". Each pattern is a statistic with a 95% interval from a "
          "moving-block bootstrap over the regions (blocks of consecutive regions along the trajectory, which are "
          "correlated): pattern 1 holds if the median number of eigenvectors for 90% of the variance lies below "
          f"{sm.LOW_DIMENSIONAL:.0%} of the dimensions; pattern 2 if Spearman's rank correlation of ED with quality is "
          "above 0; pattern 3 if the balance |m_low - 0.5| - |m_high - 0.5| of the morphology share m in the lowest "
          f"and the highest of {bins} equal-width quality bins (the figures' bins) is above 0. 'Does not hold': the "
          "whole interval on the other side; 'inconclusive': the interval straddles the threshold, or there are "
          f"fewer than {sm.MIN_REGIONS} regions to resample (no interval: 'nan').")
    doc.table(["task", "reading", "pattern 1", "pattern 2", "pattern 3"], verdict)
    summary["patterns"] = pats
    sets = {t: RegionSet.load(d) for t, d in dirs.items()}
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
    fig, axes = panels(len(sets))
    for ax, (t, rs) in zip(axes, sets.items()):
        q = rs.column("quality")
        for reading, colour in (("raw", "tab:blue"), ("unit", "tab:red"), ("clipped", "tab:green")):
            ax.scatter(q, rs.column(f"ed_{reading}"), s=8, color=colour, label=reading)
        ax.set_xlabel("region quality (-best loss, confirmed)")
        ax.set_ylabel("effective dimensionality")
        ax.set_yscale("log")
        ax.set_title(t)
        ax.legend(fontsize=8)
    doc.figure(save(fig, figs / "landscape_readings.png"), "ED of every region under each reading of its gradients.")
    for t, rs in sets.items():
        region = int(np.nanargmax(rs.column("quality")))
        from .cells import _make_task

        task = _make_task(t, json.dumps(dict(sc.tasks[t]), sort_keys=True))  # this process's compiled task
        mc, eig = af.region_panels(task, rs, region)
        grid = sc.slice_grid
        paths = af.plot_slices(task, rs.means[region], mc, figs, f"slices_{t}", n=grid)[0]
        png = [p for p in paths if str(p).endswith(".png")]
        if png:
            doc.figure(Path(png[0]), f"{t}: loss slices through the best region along the strongest / weakest "
                                     f"morphology and control coordinates ({grid} x {grid} grid).")


def readings(doc, root, sc, tasks, figs, summary, sel, init):
    doc.h(2, "The choices the paper leaves open")
    out = {}
    for t in sc.readings_tasks:
        if t not in tasks:
            continue
        recs = records(root, pl.readings_cells(sc, t))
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
        iters = sc.budget[t] // population(sc, t)
        seeds = pl._readings_seeds(sc)
        doc.p(f"{t}: mean confirmed best loss over {len(seeds)} seeds {list(seeds)} (B = {sc.budget[t]}, {iters} "
              "iterations); PFO "
              "under the same loss scaling (it has no C). The first row is the literal reading (the benchmark's)."
              + (" w/o P3 restricts steps only from iteration 20 on (the paper's rule), so here it equals GC-PFO."
                 if iters <= 20 else ""))
        doc.table(["reading", "GC-PFO", "w/o P2", "w/o P3", "PFO", "GC-PFO - PFO (negative: GC-PFO better)"], rows)
        brow = []
        from .runner import selection

        sel_obj = selection(root, sc, [t])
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
    plt = plt_()
    cols = ["survivors", "ed", "lam_max", "step_rms", "on_bounds", "diverged"]
    fig, axes = plt.subplots(2, 3, figsize=(14, 7))
    any_ = False
    for t in tasks:
        best = sel.get((t, "gc-pfo"))
        if best is None:
            continue
        for r in best_config_records(root, sc, t, "gc-pfo", best):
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
        doc.figure(save(fig, figs / "gcpfo_diagnostics.png"), "GC-PFO's inner workings over iterations (literal "
                                                               "reading, benchmark runs, every seed).")
    else:
        plt.close(fig)
    _why_literal_loses(doc, root, sc, tasks, sel, summary)


#: diagnostics of the "why the literal algorithm loses" table: history.csv column -> heading
WHY = {"step_rms": "RMS step (box units)", "on_bounds": "on the bounds", "diverged": "diverged",
       "frozen": "frozen regions", "ed": "ED of C", "survivors": "distinct survivors"}


def _why_literal_loses(doc, root, sc, tasks, sel, summary):
    """Literal GC-PFO against codescape's variants (``plan.VARIANTS``), from the benchmark
    runs' per-iteration diagnostics: each column is the mean over iterations and seeds."""
    rows, out = [], {}
    for t in tasks:
        for algo in ("gc-pfo", *pl.VARIANTS):
            best = sel.get((t, algo))
            if best is None:
                continue
            hs = [cio.read_table(root / "cells" / r["id"] / "history.csv")
                  for r in best_config_records(root, sc, t, algo, best)]
            hs = [h for h in hs if h]
            if not hs:
                continue
            m = {c: float(np.mean([np.mean([row[c] for row in h]) for h in hs])) for c in WHY}
            out.setdefault(t, {})[algo] = {**m, "confirmed_best": best["mean"], "seeds": len(hs)}
            rows.append([t, NAMES[algo], f"{best['mean']:.4g}", *(f"{m[c]:.3g}" for c in WHY), len(hs)])
    if not any(len(v) > 1 for v in out.values()):
        return
    doc.h(3, "Why the literal algorithm loses here")
    doc.p("Per task, literal GC-PFO beside codescape's variant at the benchmark's settings: the mean over "
          "iterations and seeds of the run diagnostics (GC-PFO's figure above). What to read: an ED of C near 1 "
          "is a rank-one C, along which the literal step beta = V Lambda~ moves; a step longer than the box's "
          "half-width (1) puts coordinates on the bounds and sends evaluations to divergence; a region whose "
          "particles all diverged stays frozen (the share of regions per iteration); few distinct survivors is "
          "strong selection. ED of C is computed by every variant, whether its step uses C or not.")
    doc.table(["task", "algorithm", "confirmed best (mean)", *WHY.values(), "seeds"], rows)
    summary["why_literal_loses"] = out


def _chaos(rs, tail) -> str:
    """The FTLE column of one task's regions: median (max); Spearman with the tail and with quality."""
    from scipy.stats import spearmanr

    f = rs.column("ftle")
    ok = np.isfinite(f)
    if not ok.any():
        return "not measured"
    out = f"{np.median(f[ok]):.3g} (max {np.max(f[ok]):.3g})"
    if ok.sum() >= 3:
        q = rs.column("quality")
        both = ok & np.isfinite(tail) & np.isfinite(q)
        rt = spearmanr(f[both], np.log(tail[both]))[0] if both.sum() >= 3 else float("nan")
        rq = spearmanr(f[both], q[both])[0] if both.sum() >= 3 else float("nan")
        out += f"; {rt:+.2f}, {rq:+.2f}"
    return out


def _compiled_for(rec: dict) -> tuple:
    """What a record's float64 program was compiled from and for: commit, platform and CPU."""
    v = rec.get("versions", {})
    return tuple(v.get(k) for k in ("git_commit", "platform", "cpu", "cpu_features"))


def timestep(doc, root, sc, tasks, rows_all, summary):
    """The time-step check (``plan.timestep_cells``): each algorithm's best designs at its
    selected setting, their float64 loss at the task's time step and at smaller ones."""
    sel = pl.Selection(rows_all)
    got: dict = {}
    init: dict = {}
    differs: list = []  # designs whose loss at dt now differs from the one their cell recorded
    for c in pl.timestep_cells(sc, tasks, sel):
        if not is_done(root, c):
            continue
        rec = load(root, c)
        losses = rec["result"]["losses"]
        if "init" in c.extra:
            init[c.task] = losses
            continue
        got.setdefault(c.task, {}).setdefault(c.extra["design"].split("/")[2], []).append(losses)
        src = cio.load_json(root / Path(c.extra["design"]).parent / "cell.json")
        recorded = src["result"]["best_loss"]
        if abs(recorded - losses["1"]) > 1e-9:
            differs.append({"cell": str(Path(c.extra["design"]).parent), "recorded": recorded, "now": losses["1"],
                            "other_build": _compiled_for(src) != _compiled_for(rec)})
    if not got:
        return
    factors = ["1", *(str(int(f)) for f in sc.timestep_factors)]
    doc.h(3, "Time-step check (codescape; not in the paper)")
    doc.p("Each algorithm's confirmed best design of every seed, at its selected setting, evaluated again alone in "
          "float64 with the time step divided by f over the same span of time: (T - 1) f + 1 positions and the "
          "damping per step raised to 1/f, so the same damping per second (codescape.tasks.refined). The benchmark "
          "is the paper's model at its time step (f = 1); a loss that moves when the step shrinks owes that part to "
          "the time discretisation, not to the robot. Where a gait is chaotic the refined losses need not settle "
          "either, so the columns are each one sample. The last column ranks the algorithms by the mean at the "
          "smallest step.")
    rows, out = [], {}
    for t in tasks:
        means = {a: {f: float(np.mean([r[f] for r in rs])) for f in factors} for a, rs in got.get(t, {}).items()}
        if not means:
            continue
        last = factors[-1]
        rank = {a: i + 1 for i, a in enumerate(sorted(means, key=lambda a: means[a][last]))}
        for algo in pl.ALGORITHMS:
            if algo not in means:
                continue
            rs = got[t][algo]
            moved = max(abs(r[last] - r["1"]) for r in rs)
            cols = [f"{means[algo][f]:.4g} ± {np.std([r[f] for r in rs]):.2g}" for f in factors]
            rows.append([t, NAMES[algo], *cols, f"{moved:.3g}", f"{rank[algo]} of {len(rank)}"])
            out.setdefault(t, {})[algo] = {"losses": {f: [r[f] for r in rs] for f in factors}, "rank": rank[algo]}
    doc.table(["task", "algorithm", *(f"dt / {f}" if f != "1" else "dt (the benchmark)" for f in factors),
               f"largest |change| to dt / {factors[-1]}", f"rank at dt / {factors[-1]}"], rows)
    lines = []
    for t, by in out.items():
        at = {f: min(by, key=lambda a: np.mean(by[a]["losses"][f])) for f in ("1", factors[-1])}
        lines.append(f"{t}: best at dt {NAMES[at['1']]}, at dt / {factors[-1]} {NAMES[at[factors[-1]]]}"
                     + (f"; GC-PFO ranks {by['gc-pfo']['rank']} of {len(by)} there" if "gc-pfo" in by else ""))
    doc.p("By mean loss: " + "; ".join(lines) + ".")
    n = sum(len(v) for by in got.values() for v in by.values())
    if differs:
        differs.sort(key=lambda d: (abs(d["recorded"] - d["now"]), d["cell"]), reverse=True)
        big = differs[0]
        doc.p(f"The dt column evaluates each design again with the code of this check. For {len(differs)} of {n} designs "
              f"it differs from the confirmed best its run recorded by more than 1e-9; the largest is "
              f"{abs(big['recorded'] - big['now']):.3g} ({big['cell']}: {big['recorded']:.6g} recorded, "
              f"{big['now']:.6g} now). The benchmark tables keep the recorded values. "
              "Both are float64 evaluations of the same design: a chaotic gait turns a last-bit difference between two "
              f"compiled programs into a different loss. {sum(d['other_build'] for d in differs)} of the {len(differs)} were "
              "computed at another commit or on another machine than their run (the records' git_commit, platform, "
              "cpu and cpu_features); XLA compiles for the CPU it runs on, so the same code and versions can round "
              "differently on two machines.")
    summary["timestep_recorded_differs"] = differs
    rows = []
    for t, by in out.items():
        if t not in init or "gc-pfo" not in by:
            continue
        for f in factors:
            imp = {a: float(np.mean(sm.improvement(init[t][f], v["losses"][f]))) for a, v in by.items()}
            base = {a: v for a, v in imp.items() if a in pl.BASELINES}
            if not base:
                continue
            nxt = max(base, key=base.get)
            m = sm.margin(imp["gc-pfo"], base[nxt])
            out[t]["gc-pfo"].setdefault("margin", {})[f] = {"next": nxt, "margin": m, "L_init": init[t][f]}
            rows.append([t, "dt" if f == "1" else f"dt / {f}", f"{init[t][f]:.4g}", pct(imp["gc-pfo"]),
                         f"{NAMES[nxt]} {pct(base[nxt])}", pct(m)])
    if rows:
        doc.p("The headline's margin with every loss at the same time step, L_init included (the mean loss of the "
              "benchmark's initial designs at that step)" + (": at dt it is the headline's margin but for the designs "
              "whose loss at dt moved (above), which enter with their loss now." if differs else ":"))
        doc.table(["task", "time step", "L_init", "GC-PFO improvement", "next best (improvement)", "margin"], rows)
    summary["timestep"] = out
