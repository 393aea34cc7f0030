"""The report's figures, from the summary and the arrays its results point to (curves, histories,
kept designs, regions). Each function returns ``{name: path}`` of what it drew (nothing where its
numbers are missing); :func:`draw` draws them all."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import definitions as sm
from ..jobs import make_task
from ..names import colour, label
from ..results import Results
from ..scales import TASKS, from_record

__all__ = ["draw", "plot_curves", "panels", "save", "plt_"]


def plt_():
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_curves(ax, groups: dict, title: str, budget_line=None, target=None):
    """Best-so-far curves per group (``groups``: name -> list of curves): mean, band min-max."""
    for algo, curves in groups.items():
        e, m, lo, hi = sm.curve_band(curves)
        if e.size == 0:
            continue
        ax.plot(e, m, color=colour(algo), label=f"{label(algo)} ({len(curves)})")
        ax.fill_between(e, lo, hi, color=colour(algo), alpha=0.15)
    if target is not None:
        ax.axhline(target, color="k", ls="--", lw=1, label="GC-PFO's final loss")
    if budget_line is not None:
        ax.axvline(budget_line, color="grey", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("evaluations")
    ax.set_ylabel("confirmed best loss")
    ax.legend(fontsize=7)


def panels(n):
    plt = plt_()
    cols = min(n, 2)
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 4.2 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    return fig, list(axes.flat[:n])


def save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt_().close(fig)
    return path


def _curves(res: Results, ids) -> list:
    return [res.row(i).curve for i in ids if i in res]


def benchmark(s: dict, res: Results, figs: Path) -> dict:
    bench, sc = s.get("benchmark") or {}, from_record(s["configuration"]["scale"])
    if not bench:
        return {}
    fig, axes = panels(len(s["tasks"]))
    for ax, t in zip(axes, s["tasks"]):
        if t in bench:
            groups = {a: _curves(res, r["cells"]) for a, r in bench[t]["rows"].items()}
            plot_curves(ax, groups, f"{t} (B = {sc.budget[t]}, {len(sc.seeds)} seeds; band: min-max)")
    return {"benchmark": save(fig, figs / "benchmark.png")}


def efficiency(s: dict, res: Results, figs: Path) -> dict:
    if "efficiency" not in s:
        return {}
    sc = from_record(s["configuration"]["scale"])
    tasks = [t for t in s["tasks"] if sc.efficiency_tasks is None or t in sc.efficiency_tasks]
    fig, axes = panels(max(1, len(tasks)))
    for ax, t in zip(axes, tasks):
        if t not in s["efficiency_targets"]:
            continue
        groups = {"gc-pfo": _curves(res, s["efficiency_gc_pfo_cells"][t])}
        groups.update({a: _curves(res, f["cells"]) for a, f in s["efficiency"].get(t, {}).items()})
        plot_curves(ax, groups, f"{t}: baselines up to {sc.efficiency_factor} x B", budget_line=sc.budget[t],
                    target=s["efficiency_targets"][t])
    return {"efficiency": save(fig, figs / "efficiency.png")}


def exploration(s: dict, res: Results, figs: Path) -> dict:
    from sklearn.manifold import TSNE

    ex = s.get("exploration")
    if not ex or not ex["cells"]:
        return {}
    t, sc = ex["task"], from_record(s["configuration"]["scale"])
    X, L, A = [], [], []
    for i in ex["cells"]:
        z = res.row(i).arrays("explored.npz")
        X.append(z["X"])
        L.append(z["loss"])
        A += [res.row(i).algo] * len(z["loss"])
    X, L, A = np.concatenate(X), np.concatenate(L), np.asarray(A)
    perplexity = float(min(30.0, max(2.0, (len(X) - 1) / 3.0)))
    Y = TSNE(n_components=2, perplexity=perplexity, init="pca", random_state=0).fit_transform(X)
    fig, (a1, a2) = plt_().subplots(1, 2, figsize=(12, 5))
    for algo in dict.fromkeys(A):
        m = A == algo
        a1.scatter(Y[m, 0], Y[m, 1], s=5, color=colour(algo), label=label(algo), alpha=0.6)
    a1.legend(fontsize=8, markerscale=3)
    a1.set_title(f"{t}: {len(X)} designs evaluated, by algorithm", fontsize=10)
    worst = make_task(t, sc.tasks[t]).worst_loss
    bad = ~np.isfinite(L) | (L >= worst if worst is not None else False)  # diverged: apart, not on the scale
    ok = ~bad
    if ok.any():
        sc_ = a2.scatter(Y[ok, 0], Y[ok, 1], s=5, c=L[ok], cmap="viridis_r", vmin=float(L[ok].min()),
                         vmax=float(L[ok].max()))
        fig.colorbar(sc_, ax=a2, label="loss as evaluated (float32; diverged excluded)")
    if bad.any():
        a2.scatter(Y[bad, 0], Y[bad, 1], s=6, marker="x", color="0.6", linewidths=0.6,
                   label=f"diverged ({int(bad.sum())}, loss {worst:g})")
        a2.legend(fontsize=8, loc="best")
    a2.set_title("by loss (lower is better; diverged apart)", fontsize=10)
    return {"exploration_tsne": save(fig, figs / "exploration_tsne.png")}


def ablation(s: dict, res: Results, figs: Path) -> dict:
    ab = s.get("ablation")
    if not ab:
        return {}
    fig, axes = panels(1)
    plot_curves(axes[0], {a: _curves(res, ids) for a, ids in ab["curves"].items()},
                f"{ab['task']} (B = {ab['budget']}, {ab['seeds']} seeds)")
    return {"ablation": save(fig, figs / "ablation.png")}


def landscape(s: dict, res: Results, figs: Path) -> dict:
    from ...analysis import figures as af
    from ...analysis.regions import RegionSet
    from .. import plan as pl

    if "landscape" not in s:
        return {}
    sc, bins = from_record(s["configuration"]["scale"]), s["landscape"]["bins"]
    sets = {c.task: RegionSet.load(res.row(c.id).dir) for c in pl.landscape_cells(sc, s["tasks"]) if c.id in res}
    out = {}
    for stem, fn in (("eigenspectrum", af.plot_eigenspectrum), ("dimensionality", lambda a, o: af.plot_dimensionality(a, o, bins)),
                     ("coupling", lambda a, o: af.plot_coupling(a, o, bins))):
        png = [p for p in fn(sets, figs) if str(p).endswith(".png")]
        if png:
            out[stem] = Path(png[0])
    fig, axes = panels(len(sets))
    for ax, (t, rs) in zip(axes, sets.items()):
        q = rs.column("quality")
        for reading, c in (("raw", "tab:blue"), ("unit", "tab:red"), ("clipped", "tab:green")):
            ax.scatter(q, rs.column(f"ed_{reading}"), s=8, color=c, label=reading)
        ax.set_xlabel("region quality (-best loss, confirmed)")
        ax.set_ylabel("effective dimensionality")
        ax.set_yscale("log")
        ax.set_title(t)
        ax.legend(fontsize=8)
    out["landscape_readings"] = save(fig, figs / "landscape_readings.png")
    for t, rs in sets.items():  # slices through the best region: evaluations of the task (this process compiles them)
        task = make_task(t, sc.tasks[t])
        region = s["landscape"]["tasks"][t]["best_region"]
        mc, _ = af.region_panels(task, rs, region)
        png = [p for p in af.plot_slices(task, rs.means[region], mc, figs, f"slices_{t}", n=sc.slice_grid)[0]
               if str(p).endswith(".png")]
        if png:
            out[f"slices_{t}"] = Path(png[0])
    return out


def diagnostics(s: dict, res: Results, figs: Path) -> dict:
    """GC-PFO's diagnostics over iterations (benchmark, literal reading)."""
    if "diagnostics_cells" not in s:
        return {}
    cols = {"survivors": "distinct survivors per region (mean)", "ed": "ED of C (median over regions)",
            "lam_max": "largest normalised eigenvalue (max)", "step_rms": "RMS step length (box units)",
            "on_bounds": "fraction of coordinates on the bounds", "diverged": "fraction diverged"}
    first = from_record(s["configuration"]["scale"]).seeds[0]
    plt = plt_()
    fig, axes = plt.subplots(2, 3, figsize=(14, 7))
    drawn = False
    for t, ids in s["diagnostics_cells"].items():
        for i in ids:
            r = res.row(i)
            h = r.table("history.csv")
            e = [row["evaluations"] for row in h]
            for ax, col in zip(axes.flat, cols):
                ax.plot(e, [row[col] for row in h], color=f"C{TASKS.index(t)}", alpha=0.6,
                        label=t if r.seed == first else None)
            drawn = True
    if not drawn:
        plt.close(fig)
        return {}
    for ax, (col, title) in zip(axes.flat, cols.items()):
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("evaluations")
    axes.flat[0].legend(fontsize=7)
    return {"gcpfo_diagnostics": save(fig, figs / "gcpfo_diagnostics.png")}


def draw(s: dict, res: Results, figs: Path) -> dict:
    """Every figure of the report into ``figs``; ``{name: path}``, the renderings of the best
    designs (which their cells drew) included."""
    out = {}
    for fn in (benchmark, efficiency, exploration, ablation, landscape, diagnostics):
        out.update(fn(s, res, figs))
    for d in s.get("designs", []):
        out[f"design_png_{d['cell']}"] = res.root / d["png"]
        out[f"design_gif_{d['cell']}"] = res.root / d["gif"]
    return out
