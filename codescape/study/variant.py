"""codescape's GC-PFO variant on held-out seeds: the comparison that decides whether it wins.

The runs are ``benchmarks/tune_variant.py --phase held-out`` (one JSON line each, in
``docs/results/variant/held-out.jsonl``): the frozen preset, literal GC-PFO and every
baseline at the laptop benchmark's tuned settings, PFO under both loss scalings, on seeds
100-104 that no choice saw. :func:`held_out` reads them off per task and budget, on the seeds
every configuration has finished (so a sweep in progress compares like with like).
"""

from __future__ import annotations

import numpy as np

from . import definitions as sm

__all__ = ["BASELINES", "held_out"]

#: what the preset must beat: the tuned baselines, PFO under both loss scalings among them
BASELINES = ("sgd", "adam", "cma-es", "ga", "pfo", "pfo-std")


def held_out(records: list[dict], l_init: dict, preset: str = "gc-pfo+") -> list[dict]:
    """Per ``(task, budget)`` with the preset and at least one baseline: the preset's and the best
    baseline's mean confirmed loss and improvement over ``l_init[task]``, the preset's margin
    over that baseline and over literal GC-PFO (``(imp - imp_other) / |imp_other|``), on the
    seeds every configuration of that task and budget has run."""
    out = []
    for task, B in sorted({(r["task"], r["budget"]) for r in records}):
        if task not in l_init:
            continue
        rs = [r for r in records if r["task"] == task and r["budget"] == B]
        names = sorted({r["name"] for r in rs})
        base = [n for n in names if n in BASELINES]
        if preset not in names or not base:
            continue
        seeds = sorted(set.intersection(*({r["seed"] for r in rs if r["name"] == n} for n in names)))
        if not seeds:
            continue
        L = {n: float(np.mean([r["loss"] for r in rs if r["name"] == n and r["seed"] in seeds])) for n in names}
        imp = {n: float(sm.improvement(l_init[task], L[n])) for n in names}
        best = max(base, key=lambda n: imp[n])
        out.append({
            "task": task, "budget": B, "seeds": seeds, "preset": preset, "loss": L[preset], "improvement": imp[preset],
            "best": best, "best_loss": L[best], "best_improvement": imp[best],
            "margin": sm.margin(imp[preset], imp[best]),
            "over_literal": sm.margin(imp[preset], imp["gc-pfo"]) if "gc-pfo" in imp else None,
            "missing": [n for n in BASELINES if n not in names],
        })
    return out
