"""The report's framing, from the summary: whether the plan has finished, what was run and how it
departs from the paper's protocol (at the top); what it cost, what failed and what computed it
(at the end)."""

from __future__ import annotations

import json

from ..scales import PAPER, Scale
from ..summary.provenance import MINUTE_GROUPS
from .doc import Doc

__all__ = ["scope", "progress", "overview", "compute", "failed", "provenance"]

#: below this budget per run, or with one seed, a study checks the plumbing, not the algorithms
PLUMBING_BUDGET = 1000


def scope(doc: Doc, s: dict, sc: Scale):
    """One plain sentence, first: what a study at this scale can show and what it cannot."""
    tasks = s["tasks"]
    budgets = sorted({int(sc.budget[t]) for t in tasks})
    sizes = f"B = {' to '.join(f'{b:,}' for b in dict.fromkeys([budgets[0], budgets[-1]]))} evaluations per run, " \
            f"{len(sc.seeds)} seed{'s' if len(sc.seeds) != 1 else ''}"
    reduced = [t for t in tasks if sc.tasks.get(t) or sc.budget[t] < PAPER.budget.get(t, 0)]
    if budgets[0] < PLUMBING_BUDGET or len(sc.seeds) < 2:
        doc.p(f"What this report can show: the '{sc.name}' scale ({sizes}) is a plumbing check. It shows that every "
              "part of the study runs end to end and computes its numbers as docs/study.md defines them; at these "
              "sizes its margins and rankings are noise, not findings about the algorithms.")
    elif reduced:
        doc.p(f"What this report can show: the '{sc.name}' scale ({sizes}) is the study reduced (shorter tasks or "
              f"smaller budgets on {', '.join(reduced)}). Its rankings and margins are measured, over every seed, on "
              "these reduced problems; they cannot confirm or refute the paper's numbers, which were taken on the "
              "full tasks at B = 50,000.")
    else:
        doc.p(f"What this report can show: the '{sc.name}' scale runs the paper's tasks at the paper's sizes ({sizes}), "
              "so its margins can be set beside the paper's; each rests on these seeds and on the paper's time step.")


def progress(doc: Doc, s: dict):
    p = s["progress"]
    if p["finished"] == p["planned"]:
        doc.p(f"All {p['planned']} cells of the plan have finished.")
        return
    doc.p(f"Not finished: this is an interim report, written when {p['finished']} of the {p['planned']} cells planned "
          "so far had finished. Every table is built from the finished cells only; a part without them is left out or "
          "says so. The grid extensions and the cells that follow the selection (time-step check, sample efficiency, "
          "bounds, renderings) are counted for the selection as it stands, so the plan can still grow. Run the same "
          "command again to go on.")
    doc.table(["part", "cells finished", "cells planned"], [[k, a, b] for k, (a, b) in p["parts"].items()])


def overview(doc: Doc, s: dict, sc: Scale):
    """What was run, at which sizes, and every deviation from the paper's protocol."""
    tasks = s["tasks"]
    doc.h(2, "What was run")
    doc.p(f"The study of Vaish & Brock (RA-L 2026) at the '{sc.name}' scale on {', '.join(tasks)} "
          f"(parts: {', '.join(s['parts'])}). Every loss is a confirmed loss: the design re-evaluated alone in float64 "
          f"(codescape.confirm), not the float32 value it was found with. Cells took {s['cell_seconds'] / 60:.1f} min "
          "of compute in total (per task and part below; commits, machines and versions at the end).")
    doc.p("Sizes: " + "; ".join(f"{t}: B = {sc.budget[t]} evaluations, task settings {sc.tasks[t] or 'as the paper'}, "
                                 f"population {sc.population.get(t) or 'task default'}" for t in tasks)
          + f"; seeds {list(sc.seeds)}; SGD/Adam learning rates {[float(f'{v:.3g}') for v in sc.learning_rates]}; "
          f"CMA-ES/GA sigma {list(sc.evo_sigmas)} x populations {dict((t, list(sc.evo_populations[t])) for t in tasks)}; "
          f"GC-PFO/PFO {sc.particles} particles per region, sigma {sc.sigma}.")
    doc.h(3, "Deviations from the paper's protocol")
    doc.p("The paper scale is the paper's protocol where the paper states it; where it is silent codescape chose: "
          "B = 50,000 for the benchmark (the paper gives 50,000 for its exploration and ablation runs and does not "
          "state its benchmark budget), baseline grids extended past an edge (listed under the benchmark), "
          f"{s['paper_exploration_keep']} designs kept per iteration for the t-SNE. This scale departs from it in: "
          + ("; ".join(s["deviations"]) if s["deviations"] else "nothing") + ".")


def compute(doc: Doc, s: dict):
    doc.h(2, "Compute time")
    doc.table(["task (compute minutes)", *MINUTE_GROUPS, "total"],
              [[t, *[f"{v:.1f}" for v in m.values()], f"{sum(m.values()):.1f}"] for t, m in s["minutes"].items()])


def failed(doc: Doc, s: dict):
    doc.h(2, "Failed cells")
    if s["failed"]:
        doc.table(["cell", "error"], [[k, v] for k, v in s["failed"].items()])
    else:
        doc.p("None.")


def provenance(doc: Doc, s: dict):
    """Commits, machines, versions and configuration: one table."""
    here, cells = s["commit"]["report"], s["commit"]["cells"]
    doc.h(2, "Configuration, versions, machines, commits")
    doc.p(f"Report written at codescape commit {here['git_commit'][:10]}"
          + {"yes": " (with uncommitted changes to the source)", "no": " (clean source)"}.get(here["git_dirty"], "")
          + "; cells computed at " + (", ".join(cells) if cells else "unrecorded commits (older records)") + ".")
    machines = "; ".join(f"{k}: {n} cell{'s' if n != 1 else ''}" for k, n in s["machines"].items())
    cfg = s["configuration"]
    rows = [["cells computed on", machines or "—"], ["report written on", s["machine"]],
            ["executor", str(cfg.get("executor"))]]
    rows += [[f"version: {k}", str(v)] for k, v in cfg["versions"].items()]
    rows += [[f"scale: {k}", json.dumps(v)] for k, v in cfg["scale"].items()]
    doc.table(["what", "value"], rows)
