"""The report's benchmark sections, from the summary: the headline, the full table with the
grid's extensions, the comparison with another scale, codescape's variant and the time-step check."""

from __future__ import annotations

import json

from ..names import label
from ..scales import Scale
from ..tuning import VARIANTS
from .doc import Doc, pct

__all__ = ["headline", "ranking", "benchmark", "comparison", "timestep", "origin", "marked"]

_HEAD = "Headline: GC-PFO's margin over the next best baseline (literal reading)"


def _margin_rows(s: dict) -> list[list]:
    rows = []
    stable = s.get("stability", {}).get("stable_margin", {})
    for t, b in s["benchmark"].items():
        if "margin" not in b:
            continue
        m, imps = b["margin"], b["improvement"]
        st = stable.get(t)
        rows.append([t, pct(imps["gc-pfo"]), f"{label(m['next'])} {pct(imps[m['next']])}", pct(m["margin"]),
                     f"{pct(st['margin'])} (next best {label(st['next'])})" if st else "—",
                     f"{m['paper']:.0f}%" + (f" ({label(m['paper_next'])})" if m["paper_next"] else ""),
                     f"{m['minus_paper_points']:+.1f} points"])
    return rows


def _seeds_rows(s: dict) -> list[list]:
    """Per task, the headline margin on the mean and on the median of the seeds, each with its 95%
    interval over resampled seeds and its leave-one-seed-out range."""
    def one(r: dict) -> list:
        loo = f"{pct(r['loo'][0])} to {pct(r['loo'][1])}" if r["loo"] else "—"
        return [f"{pct(r['margin'])} ({label(r['next'])})", f"{pct(r['ci'][0])} to {pct(r['ci'][1])}", loo,
                "yes" if r["one_seed_decides"] else "no"]

    return [[t, *one(b["margin"]["robust"]["mean"]), *one(b["margin"]["robust"]["median"])]
            for t, b in s["benchmark"].items() if "robust" in b.get("margin", {})]


def _seeds(doc: Doc, s: dict):
    rows = _seeds_rows(s)
    if not rows:
        return
    doc.p("What one seed can do to the headline: each margin on the seeds' mean (the paper's reading) and on their "
          "median, with a 95% interval from resampling each algorithm's seeds with replacement (the next best "
          "baseline chosen again in each resample) and the range of the margins with one seed left out of every "
          "algorithm in turn. 'One seed decides the sign' where a margin with one seed left out has the other sign.")
    doc.table(["task", "margin on the mean", "95% interval", "one seed left out", "one seed decides the sign",
               "margin on the median", "95% interval", "one seed left out", "one seed decides the sign"], rows)
    which = {("yes", "no"): "the mean", ("no", "yes"): "the median", ("yes", "yes"): "the mean and the median"}
    decided = [f"{r[0]} ({which[r[4], r[8]]})" for r in rows if (r[4], r[8]) in which]
    if decided:
        doc.p("One seed decides the sign of the margin on " + ", ".join(decided) + ": there the headline's winner "
              "rests on a single seed.")


def _interval(r: dict | None) -> str:
    """A robust margin as ``margin [95% interval]``, flagged where one seed decides its sign."""
    if r is None:
        return "—"
    return (f"{pct(r['margin'])} [{pct(r['ci'][0])} to {pct(r['ci'][1])}]"
            + ("; one seed decides the sign" if r["one_seed_decides"] else ""))


def _held_out_winners(doc: Doc, s: dict):
    """One line per task: the winner on the selection's seeds beside the held-out part's, and
    GC-PFO's margin on both."""
    wins = s.get("held_out_winners")
    if not wins:
        return
    seeds = ", ".join(map(str, s["held_out_seeds"]))
    rows = []
    for t, w in wins.items():
        ho, b = s["held_out"][t], s["benchmark"].get(t, {})
        ours = b.get("winner")
        held = s.get("held_out_margins", {}).get(t, {})
        rows.append([t, label(ours) if ours else "—", _interval(b.get("margin", {}).get("robust", {}).get("mean")),
                     f"{label(w['mean'])} ({ho[w['mean']]['mean']:.4g})", _interval(held.get("mean")),
                     f"{label(w['median'])} ({ho[w['median']]['median']:.4g})", _interval(held.get("median")),
                     f"{len(ho)} algorithms, {min(len(r['seeds']) for r in ho.values())} to "
                     f"{max(len(r['seeds']) for r in ho.values())} of {len(s['held_out_seeds'])} seeds each"])
    doc.p(f"The same algorithms at their selected settings on seeds {seeds}, which no selection saw (the held-out "
          "section has every row), with GC-PFO's margin over the next best of the paper's baselines on each reading "
          "and its 95% interval over resampled seeds:")
    doc.table(["task", "best on the selection's seeds (mean)", "GC-PFO's margin there", "best held-out mean",
               "GC-PFO's held-out margin (mean)", "best held-out median", "GC-PFO's held-out margin (median)",
               "held-out runs finished"], rows)


def marked(count: dict | None) -> str:
    """``k of n`` designs whose spread is wider than the tolerance (the stability part's count)."""
    if not count or not count["measured"]:
        return "—"
    return f"{count['unstable']} of {count['measured']}" + (f" ({count['of'] - count['measured']} not measured)"
                                                             if count["measured"] < count["of"] else "")


def headline(doc: Doc, s: dict, sc: Scale):
    """The margin table, its mean and its caveats: what a reader came for."""
    if not s.get("benchmark"):
        return
    doc.h(2, _HEAD)
    doc.p("An algorithm's improvement is (L_init - L) / |L_init|: how far its mean confirmed best loss L over the "
          "seeds falls below L_init, the mean loss of designs drawn from the common initial distribution. GC-PFO's "
          "margin is (its improvement - the next best's) / |the next best's|, in per cent: positive where GC-PFO "
          "leads, negative where the next best baseline does. A tuned baseline's selection is on an edge when the "
          "value it selects is still the first or last of its grid after the grid was extended past that edge.")
    doc.table(["task", "GC-PFO improvement", "next best (improvement)", "margin (ours)",
               "margin on the moved copies' medians", "margin (paper)", "ours - paper"], _margin_rows(s))
    _seeds(doc, s)
    _held_out_winners(doc, s)
    if "margin_mean" not in s:
        return
    with_margin = [t for t, b in s["benchmark"].items() if "margin" in b]
    iters = ", ".join(f"{t}: B = {sc.budget[t]}, {s['iterations'][t]} iterations" for t in with_margin)
    edge = s["selections_on_an_edge"]
    worst = min(s["benchmark"][t]["margin"]["margin"] for t in with_margin)
    doc.p(f"Mean margin over the tasks run: {pct(s['margin_mean'])} (paper: {s['margin_mean_paper']:.0f}% over "
          f"all four tasks). "
          + ("GC-PFO is not the best algorithm on every task here; the table says where. " if worst < 0 else
             "GC-PFO leads on every task run. ")
          + f"Caveats: the {sc.name} scale ({iters} of GC-PFO per run); {len(sc.seeds)} seed"
          f"{'s' if len(sc.seeds) != 1 else ''}; {edge['edge']} of {edge['tuned']} tuned baseline selections sit on an "
          "edge of their grid after its extension"
          + ("; every loss is the paper's model at its time step, and the time-step check below says how much "
             "of it the step gives." if sc.timestep_factors else "."))
    st = s.get("stability")
    if st:
        doc.p(f"Reproducibility: every reported loss is one float64 evaluation of one design. The stability part "
              f"moves each design by {st['eps']:g} (box units, the size of rounding) along {st['k']} seeded random "
              f"directions and evaluates the copies alone in float64: {st['unstable']} of the {st['measured']} reported "
              f"designs spread wider than {st['tolerance']:g} or have a diverged copy (another machine may give those "
              "another loss). The column 'margin on the moved copies' medians' is the headline again with every "
              "design's loss replaced by its copies' median; the reproducibility section lists the marked designs.")
    ranking(doc, s)


def origin(algo: str, s: dict) -> str:
    """Whose algorithm: the paper's, codescape's own variant, or one added to this study."""
    if algo in s.get("added_algorithms", []):
        return "added, not the paper's"
    return "codescape's, not the paper's" if algo in VARIANTS else "the paper's"


def marked_label(algo: str, s: dict) -> str:
    """The algorithm's name with whose it is, where it is not the paper's."""
    whose = origin(algo, s)
    return label(algo) if whose == "the paper's" else f"{label(algo).removesuffix(' (codescape)')} ({whose})"


def ranking(doc: Doc, s: dict):
    """Every algorithm of the study ranked by improvement on each task, and who wins it."""
    rows, wins = [], []
    for t, b in s["benchmark"].items():
        over = b.get("over_best_baseline")
        for i, a in enumerate(b["ranking"]):
            rows.append([t, i + 1, label(a), origin(a, s), pct(b["improvement"][a]),
                         pct(over["margin"][a]) if over else "—"])
        if b["winner"]:
            w = b["winner"]
            wins.append(f"{t}: {marked_label(w, s)}")
    if not rows:
        return
    doc.h(3, "Every algorithm in the study, ranked")
    doc.p("Each algorithm at its selected setting, by its improvement over L_init; the last column is its margin over "
          "the best of the paper's baselines on that task ((imp - imp_best) / |imp_best|). Who wins each task: "
          + "; ".join(wins) + ".")
    doc.table(["task", "rank", "algorithm", "whose", "improvement", "margin over the best paper baseline"], rows)


def _full_table(s: dict) -> list[list]:
    rows = []
    counts = s.get("stability", {}).get("selected", {})
    for t, b in s["benchmark"].items():
        for algo, r in b["rows"].items():
            best = b["selection"][algo]
            frozen = f"{r['frozen'][0]} of {r['frozen'][1]}" if r["frozen"] else "—"
            rows.append([t, marked_label(algo, s), json.dumps(best["hparams"]) + (" (edge of the grid)" if r["edge"] else ""),
                         best["population"], f"{best['mean']:.4g} ± {best['std']:.2g}", r["found_mean"],
                         pct(b["improvement"][algo]), frozen, marked(counts.get(t, {}).get(algo))])
    return rows


def _variants(doc: Doc, s: dict):
    rows = []
    for t, b in s["benchmark"].items():
        for v, mv in b.get("variant_margin", {}).items():
            nxt = b["margin"]["next"]
            rows.append([t, label(v), pct(b["improvement"][v]), f"{label(nxt)} {pct(b['improvement'][nxt])}", pct(mv),
                         pct(b["variant_over_literal"][v])])
    if not rows:
        return
    doc.h(3, "codescape's own variant (not the paper's algorithm)")
    doc.p("Options beyond the paper (codescape/optim/pfo.py), frozen as a preset on tuning seeds 0-4 "
          "(docs/study.md). These are the study's seeds, so this table is not the held-out evidence: the "
          "held-out section is, where the study has that part.")
    doc.table(["task", "variant", "improvement", "next best baseline (improvement)", "margin",
               "margin over literal GC-PFO"], rows)


def comparison(doc: Doc, s: dict, sc: Scale):
    """What moved against the committed study of another scale."""
    c = s.get("comparison")
    if not c:
        return
    other, o = s["compared_with"], c["other"]
    rows = [[r["task"], label(r["algo"]), f"{r['old_mean']:.4g} ({r['old_seeds']} seeds)",
             f"{r['mean']:.4g} ({r['seeds']} seeds)", f"{pct(r['old_improvement'])} -> {pct(r['improvement'])}",
             f"{json.dumps(r['old_hparams'])} -> {json.dumps(r['hparams'])}"] for r in c["rows"]]
    rows += [[m["task"], "GC-PFO's margin", "next best: " + label(m["old_next"]),
              "next best: " + label(m["next"]), f"{pct(m['old_margin'])} -> {pct(m['margin'])}", ""]
             for m in c["margins"]]
    tasks = s["tasks"]
    doc.h(3, f"Against the {other} scale")
    doc.p(f"What moved from the committed {other} study ({c['path']}; B = "
          + ", ".join(f"{o['budget'][t]:,} on {t}" for t in tasks if t in o["budget"])
          + f", seeds {o['seeds']}, task settings {json.dumps({t: o['tasks'][t] for t in tasks if t in o['tasks']})}) "
          f"to this one (B = " + ", ".join(f"{sc.budget[t]:,}" for t in tasks) + f", seeds {list(sc.seeds)}): each "
          "algorithm's mean confirmed best at its own selected hyperparameters, and GC-PFO's margin over the next best "
          "baseline.")
    doc.table(["task", "algorithm", other, sc.name, "improvement", "selected hyperparameters"], rows)


def benchmark(doc: Doc, s: dict, sc: Scale, figs: dict):
    """The benchmark in full: definitions, comparisons, every algorithm's row, the extensions."""
    doc.h(2, "Benchmark (paper: Benchmarks and Results)")
    doc.p("L_init is the mean confirmed loss of designs drawn from the distribution every algorithm starts from "
          f"(uniform in [-0.5, 0.5]^n, {sc.init_designs} designs, seed 0). Improvement = (L_init - L_best) / |L_init|; "
          "each algorithm at its best hyperparameters (lowest mean confirmed best loss over seeds). GC-PFO's margin = "
          "(imp_GC-PFO - imp_next) / |imp_next| over the best of SGD, Adam, CMA-ES and GA.")
    comparison(doc, s, sc)
    _variants(doc, s)
    doc.table(["task", "algorithm", "best hyperparameters", "population", "confirmed best (mean ± std)",
               "as found (mean)", "improvement", "frozen region-iterations (all seeds)",
               "designs with a spread > tolerance"], _full_table(s))
    ext = s["grid_extensions"]
    doc.p(f"Grid extensions: a tuned baseline whose selected value was the smallest or largest of its grid was run "
          f"at the next value beyond it (the grid's spacing, every seed), until the selected value was inside or "
          f"{sc.grid_extensions} value{'s' if sc.grid_extensions != 1 else ''} beyond the grid's end had been run. "
          + ("Every extension:" if ext else "None was needed."))
    if ext:
        doc.table(["task", "algorithm", "hyperparameter", "values added", "not finished yet", "selected",
                   "still on an edge"], ext)
    doc.figure(figs.get("benchmark"), "Confirmed best loss vs evaluations, each algorithm at its best hyperparameters: "
                                      f"mean over seeds, band min-max ({sc.name} scale).")
    for t, b in s["benchmark"].items():
        doc.p(f"{t}: L_init = {b['L_init']:.4g} (nominal design: {b['nominal_loss']:.4g}).")
    timestep(doc, s)


def _timestep_tables(s: dict, factors: list) -> tuple[list, list]:
    rows, lines = [], []
    by_median = s.get("stability", {}).get("timestep_rank", {})
    for t, by in s["timestep"].items():
        for algo, v in by.items():
            cols = [f"{v['mean'][f]:.4g} ± {v['std'][f]:.2g}" for f in factors]
            cols += [f"{v['further'][f]['mean']:.4g}" + (f" ({v['further'][f]['designs']} designs)"
                                                          if v["further"][f]["designs"] != len(v["losses"]["1"]) else "")
                     if f in v.get("further", {}) else "—" for f in s.get("timestep_further", [])]
            r = by_median.get(t, {}).get(algo)
            rows.append([t, label(algo), *cols, f"{v['moved']:.3g}", f"{v['rank']} of {v['of']}",
                         f"{r} of {len(by_median[t])}" if r else "—"])
        at = s["timestep_best"][t]
        lines.append(f"{t}: best at dt {label(at['1'])}, at dt / {factors[-1]} {label(at[factors[-1]])}"
                     + (f"; GC-PFO ranks {by['gc-pfo']['rank']} of {len(by)} there" if "gc-pfo" in by else ""))
    return rows, lines


def timestep(doc: Doc, s: dict):
    """The time-step check (codescape; not in the paper)."""
    if "timestep" not in s:
        return
    factors = s["timestep_factors"]
    doc.h(3, "Time-step check (codescape; not in the paper)")
    doc.p("Each algorithm's confirmed best design of every seed, at its selected setting, evaluated again alone in "
          "float64 with the time step divided by f over the same span of time: (T - 1) f + 1 positions and the "
          "damping per step raised to 1/f, so the same damping per second (codescape.tasks.refined). The benchmark "
          "is the paper's model at its time step (f = 1); a loss that moves when the step shrinks owes that part to "
          "the time discretisation, not to the robot. Where a gait is chaotic the refined losses need not settle "
          "either, so the columns are each one sample. The last columns rank the algorithms by the mean at the "
          "smallest step, and at dt by the mean of the stability part's medians (each design's loss over copies moved "
          "by rounding-sized steps), where it ran." + (" The mean columns further right evaluate the same designs at "
                                                      "still smaller steps, in cells of their own; no other number "
                                                      "reads them." if s.get("timestep_further") else ""))
    rows, lines = _timestep_tables(s, factors)
    doc.table(["task", "algorithm", *(f"dt / {f}" if f != "1" else "dt (the benchmark)" for f in factors),
               *(f"dt / {f} (mean)" for f in s.get("timestep_further", [])),
               f"largest |change| to dt / {factors[-1]}", f"rank at dt / {factors[-1]}",
               "rank at dt by the moved copies' medians"], rows)
    doc.p("By mean loss: " + "; ".join(lines) + ".")
    differs = s["timestep_recorded_differs"]
    if differs:
        big = differs[0]
        doc.p(f"The dt column evaluates each design again with the code of this check. For {len(differs)} of "
              f"{s['timestep_designs']} designs it differs from the confirmed best its run recorded by more than 1e-9; "
              f"the largest is {abs(big['recorded'] - big['now']):.3g} ({big['cell']}: {big['recorded']:.6g} recorded, "
              f"{big['now']:.6g} now). The benchmark tables keep the recorded values. "
              "Both are float64 evaluations of the same design: a chaotic gait turns a last-bit difference between two "
              f"compiled programs into a different loss. {sum(d['other_build'] for d in differs)} of the {len(differs)} "
              "were computed at another commit or on another machine than their run (the records' git_commit, "
              "platform, cpu and cpu_features); XLA compiles for the CPU it runs on, so the same code and versions can "
              "round differently on two machines.")
    rows = [[t, "dt" if f == "1" else f"dt / {f}", f"{m['L_init']:.4g}", pct(m["improvement"]),
             f"{label(m['next'])} {pct(m['next_improvement'])}", pct(m["margin"])]
            for t, by in s["timestep"].items() if "margin" in by.get("gc-pfo", {})
            for f, m in by["gc-pfo"]["margin"].items()]
    if rows:
        doc.p("The headline's margin with every loss at the same time step, L_init included (the mean loss of the "
              "benchmark's initial designs at that step)" + (": at dt it is the headline's margin but for the designs "
                                                             "whose loss at dt moved (above), which enter with their "
                                                             "loss now." if differs else ":"))
        doc.table(["task", "time step", "L_init", "GC-PFO improvement", "next best (improvement)", "margin"], rows)
