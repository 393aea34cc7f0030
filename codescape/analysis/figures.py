"""The paper's analysis figures (matplotlib; each saved as PNG and PDF).

* :func:`plot_eigenspectrum`: mean, min and max of the cumulative explained
  variance per eigenvector index, one panel per task (Fig. eigenspectrum).
* :func:`plot_dimensionality`: ED against binned region quality, mean and std
  per bin (Fig. dimensionality).
* :func:`plot_coupling`: morphology and control contributions against binned
  quality (Fig. coupling).
* :func:`plot_slices`: 2-D landscape slices (Figs. subspace and eigvecs).
* :func:`plot_all`: all of them for one or more analysis directories.

Choices: quality bins are equal-width over the observed range (default 10;
empty bins are skipped). For the M/C slices, M1/C1 are the morphology/control
coordinates with the largest diagonal entry of the region's C (quality varies
most along them) and M2/C2 those with the smallest; coordinate slices span the
whole box along each coordinate; eigenvector slices span ``+-span`` (default 1.0).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .regions import RegionSet, region_key, sample_region, slice_2d

__all__ = ["plot_eigenspectrum", "plot_dimensionality", "plot_coupling", "plot_slices", "plot_all", "bin_by_quality", "region_panels"]


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out: Path, stem: str) -> list[Path]:
    from ..io import atomic_write
    import io

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        buf = io.BytesIO()
        # no creation date: the same figure gives the same bytes (a committed store does not churn)
        fig.savefig(buf, format=ext, dpi=150, bbox_inches="tight", metadata={"CreationDate": None} if ext == "pdf" else None)
        paths.append(atomic_write(out / f"{stem}.{ext}", buf.getvalue()))
    _plt().close(fig)
    return paths


def _panels(n):
    plt = _plt()
    fig, axes = plt.subplots(1, n, figsize=(3.8 * n, 3.2), squeeze=False, constrained_layout=True)
    return fig, axes[0]


def bin_by_quality(quality, values, bins: int = 10):
    """Equal-width bins of ``quality``; returns ``(centres, mean, std, count)`` of ``values`` per non-empty bin."""
    q, v = np.asarray(quality, float), np.asarray(values, float)
    ok = np.isfinite(q) & np.isfinite(v)
    q, v = q[ok], v[ok]
    if q.size == 0:
        return (np.zeros(0),) * 4
    edges = np.linspace(q.min(), q.max() + 1e-12, bins + 1)
    idx = np.clip(np.digitize(q, edges) - 1, 0, bins - 1)
    c, m, s, n = [], [], [], []
    for b in range(bins):
        sel = idx == b
        if sel.any():
            c.append(0.5 * (edges[b] + edges[b + 1]))
            m.append(v[sel].mean())
            s.append(v[sel].std())
            n.append(sel.sum())
    return np.asarray(c), np.asarray(m), np.asarray(s), np.asarray(n)


def plot_eigenspectrum(sets: dict[str, RegionSet], out, stem="eigenspectrum", max_index: int | None = None):
    fig, axes = _panels(len(sets))
    for ax, (name, rs) in zip(axes, sets.items()):
        ev = rs.explained
        k = ev.shape[1] if max_index is None else min(max_index, ev.shape[1])
        i = np.arange(1, k + 1)
        ax.plot(i, ev[:, :k].mean(0), color="tab:blue", label="mean")
        ax.fill_between(i, ev[:, :k].min(0), ev[:, :k].max(0), color="tab:blue", alpha=0.25, label="min-max")
        ax.set_xscale("log")
        ax.set_ylim(0, 1.02)
        ax.set_title(f"{name} ({len(rs.rows)} regions)")
        ax.set_xlabel("eigenvector index")
        ax.set_ylabel("cumulative explained variance")
        ax.legend(loc="lower right", fontsize=8)
    return _save(fig, Path(out), stem)


def plot_dimensionality(sets: dict[str, RegionSet], out, bins: int = 10, stem="dimensionality"):
    fig, axes = _panels(len(sets))
    for ax, (name, rs) in zip(axes, sets.items()):
        c, m, s, _ = bin_by_quality(rs.column("quality"), rs.column("effective_dimensionality"), bins)
        ax.errorbar(c, m, yerr=s, marker="o", capsize=3)
        ax.set_title(name)
        ax.set_xlabel("region quality (-best loss)")
        ax.set_ylabel("effective dimensionality")
    return _save(fig, Path(out), stem)


def plot_coupling(sets: dict[str, RegionSet], out, bins: int = 10, stem="coupling"):
    fig, axes = _panels(len(sets))
    for ax, (name, rs) in zip(axes, sets.items()):
        q = rs.column("quality")
        for col, colour, label in (("morphology_contribution", "tab:blue", "morphology"),
                                   ("control_contribution", "tab:red", "control")):
            c, m, s, _ = bin_by_quality(q, rs.column(col), bins)
            ax.errorbar(c, m, yerr=s, marker="o", capsize=3, color=colour, label=label)
        ax.set_ylim(0, 1)
        ax.set_title(name)
        ax.set_xlabel("region quality (-best loss)")
        ax.set_ylabel("contribution to the gradient")
        ax.legend(fontsize=8)
    return _save(fig, Path(out), stem)


def plot_slices(task, center, panels, out, stem, n: int = 50, span: float = 1.0):
    """``panels``: list of ``(title, u, v, xlabel, ylabel, coordinate_pair)`` where
    ``coordinate_pair`` is ``(i, j)`` for a coordinate slice (full box) or None."""
    data = {}
    for title, u, v, xl, yl, pair in panels:
        c = np.array(center, dtype=np.float64)
        if pair is not None:
            c[list(pair)] = 0.0
            data[title] = slice_2d(task, c, u, v, n=n, span=1.0)
        else:
            data[title] = slice_2d(task, c, u, v, n=n, span=span)
    allv = np.concatenate([d[2].ravel() for d in data.values()])
    allv = allv[np.isfinite(allv)]
    # one colour scale for all panels, so flat directions look flat
    vmin, vmax = (allv.min(), allv.max()) if allv.size else (0, 1)
    fig, axes = _panels(len(panels))
    im = None
    for ax, (title, u, v, xl, yl, pair) in zip(axes, panels):
        a, b, vals = data[title]
        im = ax.pcolormesh(a, b, vals.T, shading="auto", cmap="viridis", vmin=vmin, vmax=vmax)
        ax.set_title(title)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
    if im is not None:
        fig.colorbar(im, ax=list(axes), label="loss")
    return _save(fig, Path(out), stem), {k: d[2] for k, d in data.items()}


def region_panels(task, rs: RegionSet, region: int):
    """M/C and eigenvector slice panels around one region's mean."""
    cfg = rs.config
    res = sample_region(task, rs.means[region], cfg["n_samples"], cfg["sigma"], region_key(cfg["seed"], region))
    G = res["grads"]
    diag = np.mean(G**2, axis=0)
    morph = np.flatnonzero(task.space.morphology)
    ctrl = np.flatnonzero(task.space.control)
    m1, m2 = morph[np.argmax(diag[morph])], morph[np.argmin(diag[morph])]
    c1, c2 = ctrl[np.argmax(diag[ctrl])], ctrl[np.argmin(diag[ctrl])]
    e = np.eye(task.dim)
    names = task.space.names
    mc = []
    for (mi, ml), (ci, cl) in (((m1, "M1"), (c1, "C1")), ((m1, "M1"), (c2, "C2")), ((m2, "M2"), (c1, "C1")), ((m2, "M2"), (c2, "C2"))):
        mc.append((f"{ml}-{cl}", e[mi], e[ci], f"{ml} = {names[mi]}", f"{cl} = {names[ci]}", (mi, ci)))
    V = res["eigvecs"]
    eig = [(f"v1-v{j}", V[:, 0], V[:, j - 1], "v1", f"v{j}", None) for j in (2, 3, 10, 20) if j <= task.dim]
    return mc, eig


def plot_all(dirs, out, bins: int = 10, grid: int = 50, span: float = 1.0, slices: bool = True) -> list[Path]:
    """Every figure for the analysis directories ``dirs`` (one panel per task)."""
    from .. import tasks

    dirs = [Path(d) for d in ([dirs] if isinstance(dirs, (str, Path)) else dirs)]
    sets = {}
    for d in dirs:
        rs = RegionSet.load(d)
        name = rs.config["task"]
        sets[name if name not in sets else f"{name} ({d.name})"] = rs
    out = Path(out)
    paths = []
    paths += plot_eigenspectrum(sets, out)
    paths += plot_dimensionality(sets, out, bins)
    paths += plot_coupling(sets, out, bins)
    if slices:
        for label, rs in sets.items():
            cfg = rs.config
            task = tasks.from_record(cfg["task"], cfg["task_config"])
            region = int(np.nanargmax(rs.column("quality")))
            mc, eig = region_panels(task, rs, region)
            stem = label.replace(" ", "_").replace("(", "").replace(")", "")
            paths += plot_slices(task, rs.means[region], mc, out, f"slices_mc_{stem}", n=grid)[0]
            paths += plot_slices(task, rs.means[region], eig, out, f"slices_eig_{stem}", n=grid, span=span)[0]
    return paths
