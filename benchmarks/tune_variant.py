"""Choose codescape's GC-PFO variant on tuning seeds, then report it on held-out seeds.

Every run is one ``codescape.optimize`` at the laptop scale's task settings, budgets and
populations (``codescape.study.scales.LAPTOP``; ``--budget`` overrides B), and every
loss is its best design's float64 loss (``task.confirm``). Runs are appended to a JSON
lines file as they finish (one line per run, the file rewritten atomically), so a
killed or interrupted sweep resumes where it stopped; commit the file to share it.

``--phase tune`` runs the candidates (``CANDIDATES``, or ``--only NAME ...``) on the
tuning seeds 0-4. ``--phase held-out`` runs the frozen preset, literal GC-PFO and every
baseline at the hyperparameters the laptop benchmark tuned (``--tuned``: its
``summary.json``; PFO under both loss scalings) on seeds 100-104, which no choice ever
saw; it refuses tuning seeds. Both print per task the mean (std) confirmed loss of each
configuration and its margin over the best of the others it is compared with:
``(imp - imp_best) / |imp_best|``, ``imp = (L_init - L) / |L_init|`` as the study's.

    python benchmarks/tune_variant.py --phase tune --tasks locomotion_84
    python benchmarks/tune_variant.py --phase tune --only pfo-std drift-0.3 --seeds 0 1
    python benchmarks/tune_variant.py --phase held-out --budget 25000 --tasks locomotion_84 locomotion_155
    python benchmarks/tune_variant.py --phase tune --table   # print what is there, run nothing
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

import codescape as cs
from codescape import io as cio
from codescape import tasks
from codescape.study.scales import LAPTOP, TASKS

TUNING_SEEDS = (0, 1, 2, 3, 4)
HELD_OUT_SEEDS = (100, 101, 102, 103, 104)
GC = dict(particles=LAPTOP.particles, sigma=LAPTOP.sigma)
STD = dict(loss_scaling="standardize")

#: the variants tried on the tuning seeds: (algorithm, options); every GC-PFO option is in optim/pfo.py
CANDIDATES = {
    "gc-pfo": ("gc-pfo", {}),
    "pfo-std": ("pfo", STD),
    "gc-std": ("gc-pfo", STD),
    "sqrt-std": ("gc-pfo", {**STD, "step": "sqrt"}),
    "blend-0.8": ("gc-pfo", {**STD, "step": "sqrt", "shrinkage": 0.8}),
    "blend-0.8-clip": ("gc-pfo", {**STD, "step": "sqrt", "shrinkage": 0.8, "grad_norm": "clip"}),
    # PFO's isotropic step (shrinkage 1: C unused) plus a move along the gradient, as long as
    # the region's gradients agree; dead regions reseeded
    **{f"drift-{g}": ("gc-pfo", {**STD, "shrinkage": 1.0, "grad_step": g, "dead": "reseed"}) for g in (0.1, 0.3, 1.0)},
    **{f"blend-drift-{g}": ("gc-pfo", {**STD, "step": "sqrt", "shrinkage": 0.8, "grad_step": g, "dead": "reseed"})
       for g in (0.3,)},
}


def baselines(tuned: dict, task: str) -> dict:
    """The laptop benchmark's tuned settings of every baseline on ``task``, PFO under both scalings."""
    sel = tuned["benchmark"][task]["selection"]
    out = {}
    for algo, s in sel.items():
        out[algo] = (algo, {**s["hparams"], "population": s["population"]})
    out["pfo-std"] = ("pfo", {**sel["pfo"]["hparams"], **STD, "population": sel["pfo"]["population"]})
    return out


_TASKS: dict = {}


def run_one(task_name: str, algo: str, opts: dict, seed: int, budget: int) -> dict:
    if task_name not in _TASKS:  # one task object per name: its compiled programs are reused by every run
        _TASKS[task_name] = tasks.make(task_name, **LAPTOP.tasks[task_name])
    task = _TASKS[task_name]
    opts = dict(opts)
    pop = opts.pop("population", LAPTOP.population[task_name])
    if algo in ("gc-pfo", "pfo"):
        opts = {**GC, **opts}
    t0 = time.time()
    res = cs.optimize(task, algo, budget=budget, seed=seed, population=pop, **opts)
    loss = float(task.confirm(np.asarray(res.best_x)[None])[0])
    return {"task": task_name, "algo": algo, "options": opts, "population": pop, "seed": seed, "budget": budget,
            "loss": loss, "found": float(res.best_loss), "seconds": round(time.time() - t0, 1),
            "frozen_region_iterations": list(res.frozen_region_iterations)}


def l_init(tuned: dict, task: str) -> float:
    return float(tuned["benchmark"][task]["L_init"])


def table(records: list[dict], tuned: dict, phase: str):
    for task in TASKS:
        rows = [r for r in records if r["task"] == task]
        if not rows:
            continue
        L0 = l_init(tuned, task)
        by = {}
        for r in rows:
            by.setdefault((r["name"], r["budget"]), []).append(r)
        print(f"\n{task}  (L_init {L0:.4f}; {phase} seeds; float64 confirmed best losses)")
        sel = tuned["benchmark"][task]["selection"]
        base = {k: v for k, v in sel.items() if k not in ("gc-pfo", "pfo")}
        ref = max(base, key=lambda k: (L0 - base[k]["mean"]) / abs(L0))
        ref_imp = (L0 - base[ref]["mean"]) / abs(L0)
        print(f"  the laptop benchmark's best tuned baseline: {ref} {sel[ref]['hparams']}, {base[ref]['mean']:+.4f} "
              f"(imp {ref_imp:+.3f}, seeds {base[ref]['seeds']}, laptop B)")
        budgets = sorted({b for _, b in by})
        for B in budgets:
            names = [n for n, b in by if b == B]
            imp = {n: np.mean([(L0 - r["loss"]) / abs(L0) for r in by[(n, B)]]) for n in names}
            for n in sorted(names, key=lambda n: -imp[n]):
                others = [imp[m] for m in names if m != n]
                best = max(others) if others else float("nan")
                L = np.array([r["loss"] for r in by[(n, B)]])
                seeds = sorted(r["seed"] for r in by[(n, B)])
                margin = (imp[n] - best) / abs(best) if others else float("nan")
                print(f"  B={B:6d} {n:16s} {L.mean():+.4f} ({L.std():.3f})  imp {imp[n]:+.3f}  "
                      f"margin over the best other {margin:+7.1%}, over {ref} {(imp[n] - ref_imp) / abs(ref_imp):+7.1%}"
                      f"  seeds {seeds}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--phase", choices=("tune", "held-out"), required=True)
    ap.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    ap.add_argument("--only", nargs="+", help="configurations by name (default: all of the phase)")
    ap.add_argument("--seeds", nargs="+", type=int)
    ap.add_argument("--budget", type=int, help="B (default: the laptop scale's per task)")
    ap.add_argument("--preset", default="gc-pfo+", help="the frozen variant (held-out phase)")
    ap.add_argument("--tuned", default="docs/results/laptop/summary.json")
    ap.add_argument("--out", default=None, help="JSON lines file (default docs/results/variant/<phase>.jsonl)")
    ap.add_argument("--table", action="store_true", help="print the table of what is there; run nothing")
    a = ap.parse_args()
    tuned = json.loads(Path(a.tuned).read_text())
    seeds = tuple(a.seeds or (TUNING_SEEDS if a.phase == "tune" else HELD_OUT_SEEDS))
    if a.phase == "held-out" and set(seeds) & set(TUNING_SEEDS):
        raise SystemExit(f"held-out seeds must not include the tuning seeds {TUNING_SEEDS}; got {seeds}")
    out = Path(a.out or f"docs/results/variant/{a.phase}.jsonl")
    records = [json.loads(line) for line in out.read_text().splitlines()] if out.exists() else []
    done = {(r["task"], r["name"], r["seed"], r["budget"]) for r in records}
    print(f"# {platform.processor() or platform.machine()}, codescape {cs.__version__}; {len(records)} runs in {out}")
    if not a.table:
        for task in a.tasks:
            configs = dict(CANDIDATES) if a.phase == "tune" else {
                a.preset: (a.preset, {}), "gc-pfo": ("gc-pfo", {}), **baselines(tuned, task)}
            bad = sorted(set(a.only or ()) - set(configs))
            if bad:
                raise SystemExit(f"unknown configuration {bad}; choose from {', '.join(configs)}")
            B = a.budget or LAPTOP.budget[task]
            for seed in seeds:  # every configuration on a seed before the next seed: a partial sweep is paired
                for name in a.only or list(configs):
                    algo, opts = configs[name]
                    if (task, name, seed, B) in done:
                        continue
                    rec = {"name": name, **run_one(task, algo, opts, seed, B)}
                    records.append(rec)
                    cio.atomic_write(out, "".join(json.dumps(r) + "\n" for r in records).encode())
                    print(f"{task} {name} seed {seed} B {B}: {rec['loss']:+.4f} ({rec['seconds']} s)", flush=True)
    table(records, tuned, a.phase)


if __name__ == "__main__":
    main()
