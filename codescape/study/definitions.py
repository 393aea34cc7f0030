"""The study's numbers from its cells: pure functions, each tested on constructed data.

Definitions (the report states them too):

* ``improvement = (L_init - L_best) / |L_init|``, with ``L_init`` the mean
  float64 loss of designs drawn from the distribution every algorithm starts
  from (uniform in ``[-0.5, 0.5]^n``), one value per task, and ``L_best`` a
  run's confirmed best;
* GC-PFO's **margin** over the next best baseline:
  ``(imp_GC-PFO - imp_next) / |imp_next|`` (the paper's "29 % better");
* an ablation's **gap**: ``(imp_GC-PFO - imp_variant) / |imp_GC-PFO|`` (the
  paper's "PFO yields 58 % worse improvements");
* the **sample-efficiency factor**: the evaluations a baseline needs until
  its confirmed best-so-far reaches GC-PFO's mean final confirmed loss,
  divided by GC-PFO's budget ``B``; the confirmation points are log-spaced,
  so the factor is an upper bound at that resolution; ``None`` if never
  within ``M x B``;
* a headline margin's **robustness**: the margin (on the seeds' mean, or
  their median) with a 95% percentile interval from resampling each
  algorithm's seeds with replacement (2,000 resamples, the next best baseline
  chosen again in each) and its leave-one-seed-out range (each seed dropped
  from every algorithm in turn); one seed decides the margin's sign when a
  leave-one-out margin has the other sign (or is zero);
* the **held-out** reading of an algorithm: the mean and the median of its
  confirmed bests on the seeds no selection saw (a run without a finite loss
  counts as the worst).
"""

from __future__ import annotations

import json
import math

import numpy as np

__all__ = [
    "select_best", "improvement", "margin", "gap", "evaluations_to_reach", "efficiency_factor", "curve_band",
    "patterns", "spearman", "hp_key", "block_bootstrap", "verdict", "held_out_stats", "robust_margin",
]


def hp_key(hparams: dict, population) -> str:
    return json.dumps({"hparams": hparams, "population": population}, sort_keys=True)


def select_best(rows: list[dict]) -> dict:
    """Best configuration of each ``(task, algo)`` by mean ``best_loss`` over seeds.

    Args:
      rows: dicts with ``task``, ``algo``, ``hparams``, ``population``, ``seed``
        and ``best_loss`` (confirmed), in grid order.
    Returns:
      ``{(task, algo): {"hparams", "population", "mean", "std", "losses", "seeds"}}``;
      configurations with a non-finite mean lose to any finite one; ties keep
      the first in ``rows`` order.
    """
    groups: dict = {}
    for r in rows:
        g = groups.setdefault((r["task"], r["algo"]), {}).setdefault(
            hp_key(r["hparams"], r["population"]),
            {"hparams": r["hparams"], "population": r["population"], "losses": [], "seeds": []})
        g["losses"].append(float(r["best_loss"]))
        g["seeds"].append(int(r["seed"]))
    out = {}
    for key, configs in groups.items():
        best = None
        for g in configs.values():
            L = np.asarray(g["losses"], float)
            mean = float(L.mean()) if np.all(np.isfinite(L)) else math.inf
            cand = {**g, "mean": mean, "std": float(L.std()) if np.isfinite(mean) else math.nan}
            if best is None or cand["mean"] < best["mean"]:
                best = cand
        out[key] = best
    return out


def improvement(L_init: float, L_best) -> np.ndarray | float:
    """``(L_init - L_best) / |L_init|``."""
    return (L_init - np.asarray(L_best, float)) / abs(L_init)


def margin(imp_gc: float, imp_next: float) -> float:
    """GC-PFO's margin over the next best: ``(imp_gc - imp_next) / |imp_next|``."""
    return float((imp_gc - imp_next) / abs(imp_next)) if imp_next != 0 else math.inf


def gap(imp_gc: float, imp_variant: float) -> float:
    """How much worse a variant improves: ``(imp_gc - imp_variant) / |imp_gc|``."""
    return float((imp_gc - imp_variant) / abs(imp_gc)) if imp_gc != 0 else math.nan


def evaluations_to_reach(curve, target: float):
    """First evaluation count of ``curve`` (``[(evals, best_so_far), ...]``) with loss <= target, else None."""
    for e, L in curve:
        if L <= target:
            return int(e)
    return None


def efficiency_factor(curves, target: float, budget: int) -> dict:
    """Per-seed factors ``evaluations_to_reach / budget`` and their median over the seeds that reached it.

    Returns ``{"factors": [...], "median": float | None, "reached": k, "runs": n, "max_factor": float}``
    (``max_factor``: the longest run's evaluations / budget).
    """
    f = []
    for c in curves:
        e = evaluations_to_reach(c, target)
        f.append(None if e is None else e / budget)
    got = [v for v in f if v is not None]
    longest = max((c[-1][0] for c in curves if c), default=0)
    return {"factors": f, "median": float(np.median(got)) if got else None, "reached": len(got), "runs": len(f),
            "max_factor": longest / budget}


def curve_band(curves):
    """``(evals, mean, low, high)`` of best-so-far curves on the union of their points
    (each curve held constant after its last point, undefined before its first)."""
    pts = sorted({e for c in curves for e, _ in c})
    if not pts:
        return (np.zeros(0),) * 4
    M = np.full((len(curves), len(pts)), np.nan)
    for i, c in enumerate(curves):
        j = 0
        cur = np.nan
        for k, e in enumerate(pts):
            while j < len(c) and c[j][0] <= e:
                cur = c[j][1]
                j += 1
            M[i, k] = cur
    ok = np.all(np.isfinite(M), axis=0)
    return np.asarray(pts)[ok], M[:, ok].mean(0), M[:, ok].min(0), M[:, ok].max(0)


def spearman(a, b) -> float:
    """Spearman rank correlation (average ranks for ties) over the finite pairs."""
    from scipy.stats import spearmanr

    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3 or np.ptp(a[ok]) == 0 or np.ptp(b[ok]) == 0:
        return math.nan  # undefined for a constant input
    return float(spearmanr(a[ok], b[ok]).statistic)


#: the fewest regions a bootstrap interval is drawn from
MIN_REGIONS = 10


def block_bootstrap(n: int, stat, n_boot: int = 1000, level: float = 0.95, block: int | None = None,
                    seed: int = 0) -> tuple[float, float]:
    """Percentile interval of ``stat(indices)`` under the moving-block bootstrap.

    The regions come along one trajectory, so neighbours are correlated: each resample
    concatenates blocks of ``block`` consecutive indices (default ``round(n ** (1/3))``,
    at least 1) with uniformly drawn starts, cut to ``n``. Resamples whose statistic is
    not finite are dropped; ``(nan, nan)`` if fewer than half remain, or with fewer than
    ``MIN_REGIONS`` regions (too few to resample: the verdict is then inconclusive).
    """
    if n < MIN_REGIONS:
        return math.nan, math.nan
    b = max(1, int(round(n ** (1 / 3)))) if block is None else max(1, int(block))
    rng = np.random.default_rng(seed)
    k = -(-n // b)
    vals = []
    for _ in range(n_boot):
        starts = rng.integers(0, n - b + 1, size=k)
        idx = (starts[:, None] + np.arange(b)[None]).reshape(-1)[:n]
        v = stat(idx)
        if np.isfinite(v):
            vals.append(v)
    if len(vals) < n_boot / 2:
        return math.nan, math.nan
    a = (1 - level) / 2
    return float(np.quantile(vals, a)), float(np.quantile(vals, 1 - a))


def verdict(ci: tuple[float, float], threshold: float = 0.0, holds_above: bool = True) -> str:
    """``holds`` / ``does not hold`` / ``inconclusive`` from a confidence interval: it holds if
    the whole interval lies on the pattern's side of ``threshold``, does not if the whole
    interval lies on the other side, and is inconclusive otherwise (or without an interval)."""
    lo, hi = ci
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "inconclusive"
    above, below = lo > threshold, hi < threshold
    if holds_above:
        return "holds" if above else ("does not hold" if below else "inconclusive")
    return "holds" if below else ("does not hold" if above else "inconclusive")


#: pattern 1 holds when 90 % of the gradient variance lies in at most this share of the dimensions
LOW_DIMENSIONAL = 0.1


def patterns(rows: list[dict], reading: str = "raw", bins: int = 5, dim: int | None = None,
             n_boot: int = 1000) -> dict:
    """The paper's three patterns as numbers, from region rows (``analysis.ROW_COLUMNS``,
    in trajectory order), each with a 95 % moving-block bootstrap interval
    (:func:`block_bootstrap`) and a verdict (:func:`verdict`):

    1. eigenvectors for 90 % of the gradient variance: median and range; holds if the
       interval of the median lies below ``LOW_DIMENSIONAL`` x ``dim`` (needs ``dim``);
    2. effective dimensionality against quality: least-squares slope and Spearman;
       holds if the interval of Spearman's rho lies above 0;
    3. morphology contribution in the lowest and the highest quality bin (equal-width
       bins, ``bins`` of them, as the analysis figures); ``balance`` =
       ``|low - 0.5| - |high - 0.5|``, holds if its interval lies above 0 (the
       highest-quality bin closer to 50/50).
    """
    q = np.asarray([r["quality"] for r in rows], float)
    k90 = np.asarray([r[f"k90_{reading}"] for r in rows], float)
    ed = np.asarray([r[f"ed_{reading}"] for r in rows], float)
    morph = np.asarray([r[f"morphology_{reading}"] for r in rows], float)
    ok = np.isfinite(q) & np.isfinite(ed)
    slope = float(np.polyfit(q[ok], ed[ok], 1)[0]) if ok.sum() >= 2 and np.ptp(q[ok]) > 0 else math.nan
    from ..analysis.figures import bin_by_quality

    def ends(idx):
        _, m, _, _ = bin_by_quality(q[idx], morph[idx], bins)
        return (float(m[0]), float(m[-1])) if m.size >= 2 else (math.nan, math.nan)

    def balance(idx):
        lo, hi = ends(idx)
        return abs(lo - 0.5) - abs(hi - 0.5)

    def k90_median(idx):
        v = k90[idx][np.isfinite(k90[idx])]
        return float(np.median(v)) if v.size else math.nan

    n = len(rows)
    all_idx = np.arange(n)
    m_low, m_high = ends(all_idx)
    ci_k90 = block_bootstrap(n, k90_median, n_boot)
    ci_rho = block_bootstrap(n, lambda i: spearman(q[i], ed[i]), n_boot)
    ci_bal = block_bootstrap(n, balance, n_boot)
    fk = k90[np.isfinite(k90)]
    return {
        "reading": reading,
        "regions": int(n),
        "k90_median": float(np.median(fk)) if fk.size else math.nan,
        "k90_min": float(fk.min()) if fk.size else math.nan,
        "k90_max": float(fk.max()) if fk.size else math.nan,
        "k90_ci": ci_k90,
        "ed_median": float(np.nanmedian(ed)) if ed.size else math.nan,
        "ed_slope": slope,
        "ed_spearman": spearman(q, ed),
        "ed_spearman_ci": ci_rho,
        "morph_low": m_low,
        "morph_high": m_high,
        "morph_balance": balance(all_idx),
        "morph_balance_ci": ci_bal,
        "bins": int(bins),
        "verdict": {
            "1": verdict(ci_k90, LOW_DIMENSIONAL * dim, holds_above=False) if dim else "inconclusive",
            "2": verdict(ci_rho, 0.0),
            "3": verdict(ci_bal, 0.0),
        },
    }


def held_out_stats(losses) -> dict:
    """An algorithm's reading on the held-out seeds: the ``mean`` and the ``median`` of its runs'
    confirmed best losses. A run without a finite loss counts as the worst: it makes the mean
    ``inf`` and sits above every finite loss in the median."""
    L = np.asarray(losses, float)
    L = np.where(np.isfinite(L), L, math.inf)
    if L.size == 0:
        return {"mean": math.nan, "median": math.nan}
    return {"mean": float(L.mean()) if np.all(np.isfinite(L)) else math.inf, "median": float(np.median(L))}


def robust_margin(L_init: float, gc: dict, baselines: dict, stat: str = "mean", n_boot: int = 2000,
                  seed: int = 0) -> dict:
    """GC-PFO's margin over the next best baseline with what a seed can do to it.

    Args:
      gc: GC-PFO's confirmed best loss per seed, ``{seed: loss}``; ``baselines``: the same per
        baseline, ``{algo: {seed: loss}}``.
      stat: ``"mean"`` (the paper's reading) or ``"median"`` over the seeds.
    Returns:
      ``{"margin", "next", "ci", "loo", "one_seed_decides"}``: the margin on ``stat`` over the
      baseline with the best improvement (``next``), the 95% percentile interval of the margin when
      each algorithm's seeds are resampled with replacement (the next best chosen again in every
      resample), the range of the margins with one seed left out of every algorithm, and whether
      one of those has the other sign than the margin (or is zero).
    """
    f = np.mean if stat == "mean" else np.median

    def margin_of(losses: dict) -> tuple[float, str]:
        imps = {a: float(improvement(L_init, f(L))) for a, L in losses.items()}
        nxt = max((a for a in imps if a != "gc-pfo"), key=imps.get)
        return margin(imps["gc-pfo"], imps[nxt]), nxt

    full = {"gc-pfo": list(gc.values()), **{a: list(v.values()) for a, v in baselines.items()}}
    m, nxt = margin_of(full)
    rng = np.random.default_rng(seed)
    boot = [margin_of({a: rng.choice(L, size=len(L)) for a, L in full.items()})[0] for _ in range(n_boot)]
    boot = [b for b in boot if np.isfinite(b)]
    ci = [float(np.quantile(boot, 0.025)), float(np.quantile(boot, 0.975))] if boot else [math.nan, math.nan]
    seeds = sorted(set(gc).intersection(*(set(v) for v in baselines.values())))
    loo = [margin_of({"gc-pfo": [L for s, L in gc.items() if s != k],
                      **{a: [L for s, L in v.items() if s != k] for a, v in baselines.items()}})[0]
           for k in seeds] if len(seeds) > 1 else []
    flips = any(not (x * m > 0) for x in loo)
    return {"margin": m, "next": nxt, "ci": ci, "loo": [float(min(loo)), float(max(loo))] if loo else None,
            "one_seed_decides": bool(flips)}
