"""codescape's GC-PFO variant on held-out seeds: the comparison that decides whether it wins.

The runs are ``benchmarks/tune_variant.py --phase held-out`` (one JSON line each, in
``docs/results/variant/held-out.jsonl``): the frozen preset, literal GC-PFO and every
baseline at the laptop benchmark's tuned settings, PFO under both loss scalings, on seeds
100-104 that no choice saw; on the locomotion tasks also every baseline at the paper-locomotion
study's selection (``cma-es@paper-locomotion``), the peers among them. :func:`held_out` reads
them off per task and budget, on the seeds every configuration compared has finished (so a
sweep in progress compares like with like). :func:`horizon` reads the horizon check
(``--phase horizon``, ``docs/results/variant/horizon.jsonl``): Manipulation_216 at the paper's
horizon and environments.
"""

from __future__ import annotations

import numpy as np

from .. import optim
from . import definitions as sm

__all__ = ["BASELINES", "PRESETS", "AT_PAPER", "AIM", "is_baseline", "held_out", "verdict", "horizon"]

#: the baselines the variants were first held against: the laptop benchmark's tuned settings, PFO
#: under both loss scalings among them (the row's ``best`` / ``margin``; ``missing`` lists these)
BASELINES = ("sgd", "adam", "cma-es", "ga", "pfo", "pfo-std")
#: codescape's frozen presets (the role ``"variant"``), each reported on the held-out seeds
PRESETS = tuple(optim.names("variant"))
#: the suffix of a baseline run at the paper-locomotion study's selection (``cma-es@paper-locomotion``)
AT_PAPER = "@paper-locomotion"
#: what a preset must reach on the held-out seeds to replace literal GC-PFO as the default: a positive
#: margin over the best tuned baseline on every task and budget, and this much or more on their mean
AIM = 0.20


def is_baseline(name: str) -> bool:
    """Every configuration of the held-out runs but literal GC-PFO and the presets is a tuned
    baseline: the laptop selections, the paper-locomotion ones, the peers."""
    return name not in ("gc-pfo", *PRESETS)


def _compare(rs: list[dict], L0: float, preset: str, base: list[str]) -> dict | None:
    """The preset against the best of ``base`` (and literal GC-PFO) on the seeds all of them have run."""
    lit = preset != "gc-pfo" and any(r["name"] == "gc-pfo" for r in rs)
    names = [preset, *(["gc-pfo"] if lit else []), *base]
    seeds = sorted(set.intersection(*({r["seed"] for r in rs if r["name"] == n} for n in names)))
    if not seeds:
        return None
    L = {n: float(np.mean([r["loss"] for r in rs if r["name"] == n and r["seed"] in seeds])) for n in names}
    imp = {n: float(sm.improvement(L0, L[n])) for n in names}
    best = max(base, key=lambda n: imp[n])
    return {"seeds": seeds, "loss": L[preset], "improvement": imp[preset], "best": best, "best_loss": L[best],
            "best_improvement": imp[best], "margin": sm.margin(imp[preset], imp[best]),
            "over_literal": sm.margin(imp[preset], imp["gc-pfo"]) if lit else None}


def _diagnostics(rs: list[dict], names: list[str], seeds: list[int]) -> dict:
    """name -> each run diagnostic (a run's mean over its iterations) averaged over ``seeds``, for the
    names whose runs on those seeds all carry diagnostics (GC-PFO's family)."""
    out = {}
    for n in names:
        ds = [r.get("diagnostics") or {} for r in rs if r["name"] == n and r["seed"] in seeds]
        keys = sorted(set.intersection(*(set(d) for d in ds))) if ds else []
        if keys:
            out[n] = {k: float(np.mean([d[k] for d in ds])) for k in keys}
    return out


def held_out(records: list[dict], l_init: dict, preset: str = "gc-pfo+") -> list[dict]:
    """Per ``(task, budget)`` with the preset and at least one baseline: the preset's and the best
    laptop-tuned baseline's (``BASELINES``) mean confirmed loss and improvement over
    ``l_init[task]``, the preset's margin over that baseline and over literal GC-PFO
    (``(imp - imp_other) / |imp_other|``), on the seeds every one of them has run, with the preset's
    and literal GC-PFO's run diagnostics on those seeds (``diagnostics``); and under
    ``every``, the same against every tuned baseline run there (:func:`is_baseline`: the
    paper-locomotion selections and the peers too), on the seeds all of those have run."""
    out = []
    for task, B in sorted({(r["task"], r["budget"]) for r in records}):
        if task not in l_init:
            continue
        rs = [r for r in records if r["task"] == task and r["budget"] == B]
        names = sorted({r["name"] for r in rs})
        base = [n for n in names if n in BASELINES]
        if preset not in names or not base:
            continue
        row = _compare(rs, l_init[task], preset, base)
        if row is None:
            continue
        row = {"task": task, "budget": B, "preset": preset, **row, "missing": [n for n in BASELINES if n not in names],
               "diagnostics": _diagnostics(rs, [preset, "gc-pfo"], row["seeds"])}
        every = [n for n in names if is_baseline(n)]
        if set(every) != set(base) and (e := _compare(rs, l_init[task], preset, every)) is not None:
            row["every"] = {**e, "baselines": every}
        out.append(row)
    return out


def verdict(rows: list[dict]) -> list[dict]:
    """Per preset of the :func:`held_out` rows: its margins against :data:`AIM`, over the best
    laptop-tuned baseline and over every tuned baseline (``every``, where more have run): the
    mean, how many of the rows are positive, and whether the aim is met (every row positive and
    the mean at least ``AIM``)."""
    out = []
    for preset in dict.fromkeys(r["preset"] for r in rows):
        rs = [r for r in rows if r["preset"] == preset]
        v = {"preset": preset, "aim": AIM, "rows": len(rs)}
        for key, ms in (("laptop", [r["margin"] for r in rs]), ("every", [r.get("every", r)["margin"] for r in rs])):
            mean = float(np.mean(ms))
            v[key] = {"mean": mean, "positive": int(sum(m > 0 for m in ms)), "met": all(m > 0 for m in ms) and mean >= AIM}
        out.append(v)
    return out


def horizon(records: list[dict]) -> dict | None:
    """The horizon check's runs (``docs/results/variant/horizon.jsonl``: an ``L_init`` line, then
    one line per run) per configuration and seed: the confirmed loss and the share of the best
    design's coordinates on the box bounds (``|x| >= 1 - 1e-6``); and on the seeds every configuration
    in its comparison has run, each preset's and literal GC-PFO's margin over the best of the others (:func:`_compare`).
    ``runs`` counts the runs made; a seed a configuration has not run is absent from its ``seeds``.
    The check runs one budget and population; records of several are refused."""
    init = next((r for r in records if r["name"] == "L_init"), None)
    runs = [r for r in records if r["name"] != "L_init"]
    if init is None or not runs:
        return None
    sizes = sorted({(r["budget"], r.get("population")) for r in runs})
    if len(sizes) > 1:
        raise ValueError(f"the horizon check runs one budget and population; these records hold {sizes}")
    L0 = float(init["loss"])
    order = lambda r: (r["name"] != "gc-pfo", r["name"] not in PRESETS, r.get("algo", ""),  # noqa: E731
                       sorted((r.get("options") or {}).items()))
    rows = []
    for n in dict.fromkeys(r["name"] for r in sorted(runs, key=order)):
        rs = sorted((r for r in runs if r["name"] == n), key=lambda r: r["seed"])
        loss = [float(r["loss"]) for r in rs]
        rows.append({"name": n, "algo": rs[0].get("algo", n), "options": rs[0].get("options", {}),
                     "seeds": [r["seed"] for r in rs], "loss": loss,
                     "on_bounds": [float(np.mean(np.abs(np.asarray(r["best_x"])) >= 1 - 1e-6)) if "best_x" in r
                                   else None for r in rs],
                     "mean": float(np.mean(loss)), "improvement": float(np.mean(sm.improvement(L0, np.asarray(loss))))})
    names = [r["name"] for r in rows]
    base = [n for n in names if is_baseline(n)]
    compared = {n: c for n in names if not is_baseline(n) and base
                and (c := _compare(runs, L0, n, base)) is not None}
    return {"task": init["task"], "L_init": L0, "settings": init.get("settings", {}),
            "budget": sizes[0][0], "population": sizes[0][1],
            "seeds": sorted({r["seed"] for r in runs}), "runs": len(runs), "rows": rows, "compared": compared}
