"""What the report's pages are made of: the paper's numbers, names and colours,
a document written as markdown and HTML side by side, and the figure helpers."""

from __future__ import annotations

import base64
import html
import math
import os
import platform
from pathlib import Path

import numpy as np

from .. import io as cio
from . import plan as pl
from . import summarise as sm
from .cells import is_done, load

#: the paper's headline numbers (sections "Results", "Co-Design Space Exploration", "Ablation")
PAPER = {
    "margin": {"locomotion_84": (29.0, "ga"), "locomotion_155": (54.0, "cma-es"), "manipulation_216": (25.0, None),
               "manipulation_320": (39.0, None)},
    "margin_mean": 36.0,
    "efficiency": {"cma-es": 80.0, "ga": 270.0, "adam": 950.0},
    "efficiency_task": "locomotion_155",
    "ablation_gap": {"pfo": 58.0, "gc-pfo-no-p2": 50.1, "gc-pfo-no-p3": 14.9},
    "patterns": [
        "1. within a region quality varies along a low-dimensional manifold (a steep eigenspectrum)",
        "2. higher-quality regions have a greater effective dimensionality",
        "3. morphology and control contributions become more balanced as quality improves",
    ],
}

NAMES = {"gc-pfo": "GC-PFO", "pfo": "PFO", "sgd": "SGD", "adam": "Adam", "cma-es": "CMA-ES", "ga": "GA",
         "gc-pfo-no-p2": "GC-PFO w/o P2", "gc-pfo-no-p3": "GC-PFO w/o P3", "gc-pfo+": "GC-PFO+ (codescape)", "pfo-std": "PFO (standardised losses)"}
COLOURS = {"gc-pfo": "tab:red", "pfo": "tab:orange", "sgd": "tab:green", "adam": "tab:olive", "cma-es": "tab:blue",
           "ga": "tab:purple", "gc-pfo-no-p2": "tab:brown", "gc-pfo-no-p3": "tab:pink", "gc-pfo+": "tab:cyan"}


def plt_():
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fmt(v, digits=4):
    if v is None:
        return "—"
    if isinstance(v, str):
        return v
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if not np.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
    return f"{v:.{digits}g}"


def pct(v):
    return "—" if v is None or not np.isfinite(v) else f"{100 * v:.1f}%"


class Doc:
    """Sections of markdown and HTML written side by side."""

    def __init__(self, root: Path):
        self.root = root
        self.md: list[str] = []
        self.html: list[str] = []
        self.figures: list[str] = []

    def h(self, level: int, text: str):
        self.md.append(f"{'#' * level} {text}\n\n")
        self.html.append(f"<h{level}>{html.escape(text)}</h{level}>")

    def p(self, text: str):
        self.md.append(text + "\n\n")
        self.html.append(f"<p>{html.escape(text)}</p>")

    def table(self, header: list[str], rows: list[list]):
        if not rows:
            self.p("(no finished cells for this table)")
            return
        cells = [[fmt(c) if not isinstance(c, str) else c for c in r] for r in rows]
        self.md.append("| " + " | ".join(header) + " |\n| " + " | ".join("---" for _ in header) + " |\n"
                       + "".join("| " + " | ".join(r) + " |\n" for r in cells) + "\n")
        self.html.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"
                         + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in cells)
                         + "</table>")

    def figure(self, path: Path, caption: str):
        rel = os.path.relpath(path, self.root)
        self.figures.append(rel)
        self.md.append(f"![{caption}]({rel})\n\n*{caption}*\n\n")
        mime = "image/gif" if path.suffix == ".gif" else "image/png"
        data = base64.b64encode(path.read_bytes()).decode()
        self.html.append(f'<figure><img class="fig" alt="{html.escape(caption)}" src="data:{mime};base64,{data}">'
                         f"<figcaption>{html.escape(caption)}</figcaption></figure>")

    def pre(self, text: str):
        self.md.append("```\n" + text + "\n```\n\n")
        self.html.append(f"<pre>{html.escape(text)}</pre>")


def records(root: Path, cells) -> list[dict]:
    return [load(root, c) for c in cells if is_done(root, c)]


def curves(records):
    return [r["result"]["curve"] for r in records]


def best_config_records(root, sc, task, algo, best):
    """Benchmark records of ``algo`` at its selected configuration."""
    cells = [c for c in pl.benchmark(sc, task, root) if c.algo == algo and c.hparams == best["hparams"]
             and c.population == best["population"]]
    return records(root, cells)


def plot_curves(ax, groups: dict, title: str, budget_line=None, target=None):
    for algo, recs in groups.items():
        e, m, lo, hi = sm.curve_band(curves(recs))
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



def rows_of(records):
    from .runner import benchmark_rows

    return benchmark_rows(records)



def population(sc, task: str) -> int:
    """GC-PFO's candidates per iteration on ``task`` at this scale (the task's default if unset)."""
    import json

    from .cells import _make_task

    return int(sc.population.get(task) or _make_task(task, json.dumps(dict(sc.tasks[task]), sort_keys=True)).info.population)


def machine() -> str:
    return f"{cio.cpu_model()}, {platform.machine()}, {os.cpu_count()} CPU cores, {platform.platform()}"


def machines(records) -> str:
    """The machines the records were computed on (their CPU, its vector features, the platform),
    with how many cells each: a store that spans sessions spans machines."""
    count: dict = {}
    for r in records:
        v = r.get("versions", {})
        key = (f"{v.get('cpu', 'CPU unrecorded')} ({v.get('cpu_features', 'features unrecorded')}), "
               f"{v.get('platform', 'platform unrecorded')}")
        count[key] = count.get(key, 0) + 1
    return "; ".join(f"{k}: {n} cell{'s' if n != 1 else ''}" for k, n in sorted(count.items(), key=lambda kv: -kv[1]))
