"""The report's landscape section and the choices the paper leaves open, from the summary."""

from __future__ import annotations

import json

import numpy as np

from ..names import label
from ..paper import PAPER
from ..scales import READINGS, Scale
from ..summary.landscape import WHY
from .benchmark import marked
from .doc import Doc

#: the readings' keys in the stability part's counts (cov_from/loss_scaling/grad_norm), in READINGS order
READING_KEYS = ["/".join(r) for r in READINGS]

__all__ = ["landscape", "readings"]


def _chaos(c: dict) -> str:
    if not c["measured"]:
        return "not measured"
    out = f"{c['median']:.3g} (max {c['max']:.3g})"
    if "spearman_tail" in c:
        out += f"; {c['spearman_tail']:+.2f}, {c['spearman_quality']:+.2f}"
    return out


def _ci(v) -> str:
    return f"[{v[0]:+.2f}, {v[1]:+.2f}]"


def _tables(s: dict) -> tuple[list, list]:
    rows, verdict = [], []
    for t, by in s["patterns"].items():
        info = s["landscape"]["tasks"][t]
        dim = info["dim"]
        for reading, p in by.items():
            raw = reading == "raw"
            rows.append([t, reading, f"{p['k90_median']:.3g} ({p['k90_min']:.0f}-{p['k90_max']:.0f}) of {dim}",
                         p["ed_median"], p["ed_slope"], p["ed_spearman"], p["morph_low"], p["morph_high"],
                         f"{info['tail_median']:.3g} (max {info['tail_max']:.3g})" if raw else "",
                         f"{info['share_median']:.2f}" if raw else "", _chaos(info["ftle"]) if raw else ""])
            v = p["verdict"]
            verdict.append([t, reading,
                            f"{v['1']} (median {p['k90_median']:.3g} of {dim}, 95% CI [{p['k90_ci'][0]:.3g}, "
                            f"{p['k90_ci'][1]:.3g}])",
                            f"{v['2']} (Spearman {p['ed_spearman']:+.2f}, 95% CI {_ci(p['ed_spearman_ci'])})",
                            f"{v['3']} (morphology {p['morph_low']:.2f} -> {p['morph_high']:.2f}; balance "
                            f"{p['morph_balance']:+.2f}, 95% CI {_ci(p['morph_balance_ci'])})"])
    return rows, verdict


def landscape(doc: Doc, s: dict, sc: Scale, figs: dict):
    doc.h(2, "Landscape structure (paper: Identifying Landscape Structure)")
    doc.p(f"Regions along a PFO trajectory ({sc.landscape_regions} per task at this scale; paper 1,000), N samples per "
          "region with sigma = 0.2. Each pattern is stated as numbers under three readings of the gradients: raw (the "
          "paper), unit-normalised (every sample weighs the same in C) and norm-clipped (norms above the region's "
          "median scaled down to it). The tail columns say how much one gradient dominates a region; the FTLE "
          "(finite-time Lyapunov exponent of the rollout at the region's mean, from forward-mode tangents along 4 "
          "random directions, codescape.analysis.chaos) how chaotic the rollout is there: where it is high, gradients "
          "are long-tailed and a poor guide. Its Spearman correlations with the gradient-norm tail and with quality "
          "say whether chaos is where the tails and the good designs are.")
    if "patterns" not in s:
        doc.p("(no landscape cells have finished)")
        return
    rows, verdict = _tables(s)
    doc.table(["task", "reading", "eigenvectors for 90% (median, range)", "ED median", "ED vs quality slope",
               "ED vs quality Spearman", "morphology share, lowest-quality bin", "highest-quality bin",
               "max/median gradient norm (median over regions)", "share of tr C of the largest gradient",
               "FTLE 1/s: median (max); Spearman with tail, with quality"], rows)
    ls = s["landscape"]
    doc.p("Paper: " + "; ".join(PAPER["patterns"]) + ". Each pattern is a statistic with a 95% interval from a "
          "moving-block bootstrap over the regions (blocks of consecutive regions along the trajectory, which are "
          "correlated): pattern 1 holds if the median number of eigenvectors for 90% of the variance lies below "
          f"{ls['low_dimensional']:.0%} of the dimensions; pattern 2 if Spearman's rank correlation of ED with quality "
          "is above 0; pattern 3 if the balance |m_low - 0.5| - |m_high - 0.5| of the morphology share m in the lowest "
          f"and the highest of {ls['bins']} equal-width quality bins (the figures' bins) is above 0. 'Does not hold': "
          "the whole interval on the other side; 'inconclusive': the interval straddles the threshold, or there are "
          f"fewer than {ls['min_regions']} regions to resample (no interval: 'nan').")
    doc.table(["task", "reading", "pattern 1", "pattern 2", "pattern 3"], verdict)
    for stem, cap in (("eigenspectrum", "cumulative explained variance per eigenvector (mean, min-max over regions; "
                                        "raw gradients)"),
                      ("dimensionality", "ED vs region quality (binned; raw gradients)"),
                      ("coupling", "morphology / control contribution vs region quality (binned; raw)")):
        doc.figure(figs.get(stem), f"Landscape: {cap}, {sc.name} scale.")
    doc.figure(figs.get("landscape_readings"), "ED of every region under each reading of its gradients.")
    for t in s["patterns"]:
        doc.figure(figs.get(f"slices_{t}"), f"{t}: loss slices through the best region along the strongest / weakest "
                                            f"morphology and control coordinates ({sc.slice_grid} x {sc.slice_grid} grid).")


def _mean(v):
    return f"{np.mean(v):.4g}" if v else "—"


def readings(doc: Doc, s: dict, sc: Scale, figs: dict):
    if "readings" not in s:
        return
    doc.h(2, "The choices the paper leaves open")
    seeds = s["readings_seeds"]
    counts = s.get("stability", {}).get("readings", {})
    for t, by in s["readings"].items():
        rows = []
        for (reading, v), key in zip(by.items(), READING_KEYS):
            gc, pfo = v["gc-pfo"], v["pfo"]
            diff = (np.mean(gc) - np.mean(pfo)) if gc and pfo else None
            c = counts.get(t, {})
            pfo_key = f"resampled/{key.split('/')[1]}/raw"
            rows.append([reading, _mean(gc), _mean(v["gc-pfo-no-p2"]), _mean(v["gc-pfo-no-p3"]), _mean(pfo),
                         f"{diff:+.4g}" if diff is not None else "—",
                         ", ".join(marked(c.get(pk, {}).get(a)) for a, pk in (("gc-pfo", key), ("gc-pfo-no-p2", key),
                                                                              ("gc-pfo-no-p3", key), ("pfo", pfo_key)))])
        iters = s["readings_iterations"][t]
        doc.p(f"{t}: mean confirmed best loss over {len(seeds)} seeds {seeds} (B = {sc.budget[t]}, {iters} "
              "iterations); PFO under the same loss scaling (it has no C). The first row is the literal reading (the "
              "benchmark's)." + (" w/o P3 restricts steps only from iteration 20 on (the paper's rule), so here it "
                                 "equals GC-PFO." if iters <= 20 else ""))
        doc.table(["reading", "GC-PFO", "w/o P2", "w/o P3", "PFO", "GC-PFO - PFO (negative: GC-PFO better)",
                   "designs with a spread > tolerance (GC-PFO, w/o P2, w/o P3, PFO)"], rows)
        doc.p("CMA-ES and GA at their selected hyperparameters, told the clipped samples ('clip') or their own "
              "unclipped samples, evaluated clipped ('evaluate-clipped').")
        bc = counts.get(t, {}).get("bounds", {})
        doc.table(["algorithm", "bounds", "hyperparameters", "confirmed best (mean ± std)",
                   "designs with a spread > tolerance"],
                  [[label(b["algo"]), b["bounds"], json.dumps(b["hparams"]), f"{b['mean']:.4g} ± {b['std']:.2g}",
                    marked(bc.get(f"{b['algo']}/{b['bounds']}"))] for b in s["bounds"].get(t, [])])
    doc.figure(figs.get("gcpfo_diagnostics"), "GC-PFO's inner workings over iterations (literal reading, benchmark "
                                              "runs, every seed).")
    _why(doc, s)


def _why(doc: Doc, s: dict):
    out = s.get("why_literal_loses")
    if not out:
        return
    rows = [[t, label(a), f"{m['confirmed_best']:.4g}", *(f"{m[c]:.3g}" for c in WHY), m["seeds"]]
            for t, by in out.items() for a, m in by.items()]
    doc.h(3, "Why the literal algorithm loses here")
    doc.p("Per task, literal GC-PFO beside codescape's variant at the benchmark's settings: the mean over "
          "iterations and seeds of the run diagnostics (GC-PFO's figure above). What to read: an ED of C near 1 "
          "is a rank-one C, along which the literal step beta = V Lambda~ moves; a step longer than the box's "
          "half-width (1) puts coordinates on the bounds and sends evaluations to divergence; a region whose "
          "particles all diverged stays frozen (the share of regions per iteration); few distinct survivors is "
          "strong selection. ED of C is computed by every variant, whether its step uses C or not.")
    doc.table(["task", "algorithm", "confirmed best (mean)", *WHY.values(), "seeds"], rows)
