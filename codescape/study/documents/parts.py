"""The report's sections after the benchmark, from the summary: sample efficiency, exploration,
the ablation (and each variant's own) and the best co-designs."""

from __future__ import annotations

import json

from ..cells import cell_of
from ..names import label
from ..scales import Scale
from .benchmark import marked
from .doc import Doc, pct

__all__ = ["efficiency", "exploration", "ablation", "designs", "reproducibility"]


def _efficiency_row(t: str, algo: str, f: dict, paper_task: str) -> list:
    ours = f"{f['median']:.3g}x" if f["median"] is not None else f"> {f['max_factor']:.3g}x (never)"
    if f["median"] is not None and f["median"] < 1:
        ours += " (below 1: this baseline beat GC-PFO within B)"
    per_seed = ", ".join(f"seed {s_}: " + (f"{v:.3g}x" if v is not None else "never") for s_, v in zip(f["seeds"], f["factors"]))
    if t != paper_task:
        paper_cell = "— (the paper measures it on Locomotion_155 only)"
    else:
        paper_cell = f"{f['paper']:.0f}x" if f["paper"] else "— (paper: not stated)"
    return [t, label(algo), ours, f"{f['reached']}/{f['runs']}", per_seed, paper_cell]


def efficiency(doc: Doc, s: dict, sc: Scale, figs: dict):
    if "efficiency" not in s:
        return
    doc.h(2, "Sample efficiency (paper: Co-Design Space Exploration)")
    doc.p(f"Each baseline at its best hyperparameters with the restart rule (patience 10, at most 250 iterations "
          f"per restart) up to M x B = {sc.efficiency_factor} x B evaluations; the factor is the evaluations it "
          "needed until its confirmed best-so-far reached GC-PFO's mean final confirmed loss, over B (an upper "
          "bound at the 40 log-spaced confirmation points); '> M' if it never did.")
    rows = [_efficiency_row(t, a, f, s["efficiency_paper_task"]) for t, by in s["efficiency"].items() for a, f in by.items()]
    doc.table(["task", "baseline", "evaluations / B to reach GC-PFO (ours, median over seeds that did)",
               "runs that reached it", "per seed", "paper (Locomotion_155, M = 1000)"], rows)
    doc.figure(figs.get("efficiency"), f"Sample efficiency ({sc.name} scale): dotted line B, dashed line GC-PFO's mean "
                                       "final confirmed loss.")


def exploration(doc: Doc, s: dict, sc: Scale, figs: dict):
    if "exploration" not in s:
        return
    doc.h(2, f"Exploration (paper: Co-Design Space Exploration), {sc.exploration_task}")
    if figs.get("exploration_tsne") is None:
        doc.p("(the exploration cells have not finished)")
        return
    doc.figure(figs["exploration_tsne"], f"t-SNE of designs evaluated by each algorithm at its best hyperparameters "
                                         f"(seed 0; {sc.exploration_keep} designs kept per iteration), coloured by "
                                         "algorithm and by their loss as evaluated (float32, not confirmed).")


def _variant_ablation(doc: Doc, ab: dict, sc: Scale):
    for v, d in ab["variants"].items():
        rows = []
        for k, g in d["rows"].items():
            name = label(v) if k == "variant" else (f"{label(v).split(' (')[0]} {k}" if k.startswith("w/o") else k)
            rows.append([name, f"{g['mean']:.4g} ± {g['std']:.2g}", pct(g["improvement"]),
                         "—" if k == "variant" else pct(g["gap"])])
        opts = d["options"]
        doc.p(f"{label(v)}'s own ablation: the paper's ablations run with its options ({json.dumps(opts)}), and PFO "
              "under the same loss scaling."
              + (" Its step does not use C (shrinkage 1), so w/o P2 (the kept eigenvalues fall from n to 1) would "
                 "equal it and is not run." if opts.get("shrinkage") == 1.0 else
                 f" C has rank at most P = {sc.particles}, so w/o P2 equals the variant while k >= P."))
        doc.table(["variant", "confirmed best (mean ± std)", "improvement", f"gap to {label(v)}"], rows)


def ablation(doc: Doc, s: dict, sc: Scale, figs: dict):
    ab = s.get("ablation")
    if not ab:
        return
    doc.h(2, f"Ablation (paper: Ablation), {ab['task']}")
    counts = s.get("stability", {}).get("ablation", {})
    rows = [[g["label"], f"{g['mean']:.4g} ± {g['std']:.2g}", pct(g["improvement"]),
             pct(g["gap"]) if g["gap"] is not None else "—", f"{g['paper']}%" if g["paper"] else "—",
             marked(counts.get(k))] for k, g in ab["rows"].items()]
    doc.table(["variant", "confirmed best (mean ± std)", "improvement", "gap to GC-PFO (ours)", "gap (paper)",
               "designs with a spread > tolerance"], rows)
    _variant_ablation(doc, ab, sc)
    n, p = ab["dim"], ab["particles"]
    if n > p:
        doc.p(f"C has rank at most P = {p} (particles per region), so the paper's w/o P2 (k falls "
              f"from n = {n} to 1) cuts nothing while k >= P: it equals GC-PFO for the first "
              f"{(n - p) / (n - 1):.0%} of the run. The row 'k from P' lets k fall from P instead.")
    if ab["iterations"] <= 20:
        doc.p(f"Note: these runs have {ab['iterations']} iterations; w/o P3 restricts the steps only from iteration 20 "
              "on (the paper's rule), so at this scale it equals GC-PFO.")
    doc.figure(figs.get("ablation"), "Ablation: confirmed best loss vs evaluations (mean, band min-max).")


def _which(d: dict, holds: float) -> str:
    if d["best"] and d["holds"]:
        return f"the best confirmed design of the benchmark, whose loss also holds (within {holds:.0%} at the smallest time step)"
    if d["best"]:
        return "the best confirmed design of the benchmark at the paper's time step (its loss does not hold)"
    return (f"the best design whose loss holds: within {holds:.0%} of itself at the smallest time step and with a spread "
            "within the tolerance under moves the size of rounding")


def designs(doc: Doc, s: dict, sc: Scale, figs: dict):
    if "designs" not in s:
        return
    doc.h(2, "Best co-designs (paper: Results)")
    doc.p("Per task, the best confirmed design at the paper's time step and, where it is another one, the best design "
          "whose loss holds; each with its loss at the refined time steps and its spread under moves the size of "
          "rounding (stability part: median, low - high of the moved copies).")
    for d in s["designs"]:
        refined = "".join(f", at dt / {f}: {v:.4g}" for f, v in d["refined"].items())
        sp = d.get("spread")
        spread = (f"; moved copies: median {sp['median']:.4g}, {sp['low']:.4g} to {sp['high']:.4g}, "
                  f"spread {sp['high'] - sp['low']:.2g}"
                  + (", a copy diverged" if sp["diverged"] else "")) if sp else ""
        doc.figure(figs.get(f"design_png_{d['cell']}"),
                   f"{d['task']}: {_which(d, s['holds_within'])} ({d['algo']}, {d['seed']}), loss "
                   f"{d['loss']:.4g}" + (f" (time-step check{refined}{spread})" if refined or spread else ""))
        doc.figure(figs.get(f"design_gif_{d['cell']}"), f"{d['task']}: the same design moving")


def reproducibility(doc: Doc, s: dict, sc: Scale, figs: dict):
    """The stability part: the marked designs, widest spread first."""
    st = s.get("stability")
    if not st:
        return
    doc.h(2, "Reproducibility: every reported loss under moves the size of rounding (codescape; not in the paper)")
    doc.p(f"Each reported best design (the benchmark's selected settings, the ablation, the readings, the bounds) and "
          f"{st['k']} copies moved by {st['eps']:g} along seeded random unit directions (box units: about 5,000 float64 "
          "ulps of a coordinate, the round-off that differs between two compiled programs of the model; "
          "codescape.tasks.stability), each evaluated alone in float64. A smooth design's copies agree with it to "
          f"1e-9; a design is marked when its copies spread wider than {st['tolerance']:g} or one of them diverged: "
          f"{st['unstable']} of {st['measured']} here. Its recorded loss is one sample of a loss that another machine "
          "can give differently; the median stands beside it.")
    rows = sorted(((src, d) for src, d in st["designs"].items() if d["unstable"]),
                  key=lambda kv: (-(kv[1]["high"] - kv[1]["low"]), kv[0]))
    if rows:
        doc.table(["design (its run)", "confirmed loss (recorded by its run)", "its loss where the copies ran",
                   "median of the copies", "lowest", "highest", "a copy diverged"],
                  [[cell_of(src), _g(d.get("recorded")), _g(d["loss"]),
                    _g(d["median"]), _g(d["low"]), _g(d["high"]), "yes" if d["diverged"] else "no"] for src, d in rows])
    if st.get("moved"):
        doc.p(f"{st['moved']} of the {st['measured']} designs gave the stability part, evaluated alone again, another "
              f"loss than their run recorded (by more than {st['exact']:g}; the cells' machines are listed at the end); "
              f"the spread of the moved copies holds the recorded loss for {st['moved_held']} of them. The report's "
              "other tables keep the recorded loss.")


def _g(v) -> str:
    return "—" if v is None else f"{v:.6g}"
