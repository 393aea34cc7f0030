"""What a study costs: evaluations per task and part (from the study's plan) times the
measured cost of one evaluation on this machine.

    python benchmarks/study_cost.py --scale paper               # measure, then estimate
    python benchmarks/study_cost.py --scale paper --rates FILE  # reuse measured rates (JSON)

Rates are measured with the batched float32 evaluation at each task's horizon for the
scale (value-and-gradient and loss only), on all host devices of this machine, batch
``--batch`` (default: 250 for locomotion, 50 for manipulation, whose batch-500 program
costs minutes to run once). Counts are exact: every optimisation cell's budget, every
landscape cell's regions x samples (gradients) plus its PFO trajectory (losses); the
sample-efficiency runs are counted at their full M x B; the held-out part's runs at B and the
convergence part's at B times their refinement (a run at dt / k takes k times the steps); the
checks of designs (one evaluation each, a few hundred) are left out. Prints CPU-hours on this
machine and the wall time on N such machines (the cells are independent).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={min(os.cpu_count() or 1, 8)}")

import jax  # noqa: E402
import numpy as np  # noqa: E402

from codescape import optim, tasks  # noqa: E402
from codescape.study import plan as pl  # noqa: E402
from codescape.study.scales import PARTS, scale  # noqa: E402


def counts(sc):
    """``{task: {part: (grad evaluations, loss evaluations)}}`` of a whole study at scale ``sc``."""
    parts, tks = pl.parse_only(None, sc)
    out = {t: {} for t in tks}
    seen = set()

    def add(part, cells):
        for c in cells:
            if c.id in seen:
                continue
            seen.add(c.id)
            g = l = 0
            if c.kind == "optimize":
                (g, l) = (c.budget, 0) if optim.make(c.algo).uses_grad else (0, c.budget)
            elif c.kind == "landscape":
                g = c.extra["regions"] * c.extra["samples"]
                l = c.extra["regions"] * (c.population or tasks.make(c.task).info.population)
            a, b = out[c.task].get(part, (0, 0))
            out[c.task][part] = (a + g, b + l)

    for t in tks:
        add("benchmark", pl.benchmark_cells(sc, t))
    add("ablation", pl.ablation_cells(sc))
    add("landscape", pl.landscape_cells(sc, tks))
    for t in sc.readings_tasks:
        add("readings", pl.readings_cells(sc, t))
    # efficiency: each baseline at one configuration (its population from the grid's first)
    for t in tks:
        for algo in pl.BASELINES:
            g = [c for c in pl.benchmark_cells(sc, t) if c.algo == algo][0]
            n = len(sc.efficiency_seeds) * sc.efficiency_factor * sc.budget[t]
            a, b = out[t].get("efficiency", (0, 0))
            out[t]["efficiency"] = (a + n, b) if optim.make(algo).uses_grad else (a, b + n)
    # held-out and convergence: every algorithm of the study at one setting (its budget does not
    # depend on which); a run searching at dt / k costs k runs at dt (k times the steps)
    conv_seeds = sc.convergence_seeds if sc.convergence_seeds is not None else sc.seeds
    for t in tks:
        for algo in pl.algorithms(sc):
            grad = optim.make(algo).uses_grad
            for part, n in (("held-out", len(sc.held_out_seeds) * sc.budget[t]),
                            ("convergence", sum(int(k) for k in sc.convergence_factors if k != 1) * len(conv_seeds)
                             * ((sc.convergence_budget or {}).get(t) or sc.budget[t]) if t in sc.timestep_checked()
                             else 0)):
                a, b = out[t].get(part, (0, 0))
                out[t][part] = (a + n, b) if grad else (a, b + n)
    return out


def measure(sc, batch=None):
    rates = {}
    for t, cfg in sc.tasks.items():
        task = tasks.make(t, **cfg)
        b = batch or (250 if t.startswith("locomotion") else 50)
        X = np.asarray(jax.random.uniform(jax.random.PRNGKey(0), (b, task.dim), minval=-0.5, maxval=0.5))
        for name, fn in (("grad", task.batch_value_and_grad), ("loss", task.batch_loss)):
            jax.block_until_ready(fn(X))  # compile
            t0 = time.perf_counter()
            jax.block_until_ready(fn(X))
            rates.setdefault(t, {})[name] = b / (time.perf_counter() - t0)
            print(f"# {t} {name}: {rates[t][name]:.3g} designs/s (batch {b})", file=sys.stderr, flush=True)
    return rates


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scale", default="paper")
    ap.add_argument("--rates", default=None, help="JSON file of {task: {grad, loss}} designs/s")
    ap.add_argument("--batch", type=int, default=None)
    ap.add_argument("--machines", type=int, nargs="*", default=[1, 10, 100])
    args = ap.parse_args()
    sc = scale(args.scale)
    rates = json.load(open(args.rates)) if args.rates else measure(sc, args.batch)
    if not args.rates:
        print(json.dumps(rates))
    c = counts(sc)
    print(f"\n{sc.name} scale on {os.cpu_count()} CPU cores ({len(jax.devices())} host devices), parts {list(PARTS)}")
    print("| task | part | gradient evaluations | loss evaluations | hours here |")
    print("| --- | --- | ---: | ---: | ---: |")
    tot = {}
    for t, by in c.items():
        for part, (g, l) in by.items():
            h = (g / rates[t]["grad"] + l / rates[t]["loss"]) / 3600
            tot[t] = tot.get(t, 0.0) + h
            print(f"| {t} | {part} | {g:,} | {l:,} | {h:,.1f} |")
    print("\n| task | hours on this machine | " + " | ".join(f"days on {m} machines" for m in args.machines) + " |")
    print("| --- | ---: | " + " | ".join("---:" for _ in args.machines) + " |")
    for t, h in tot.items():
        print(f"| {t} | {h:,.0f} | " + " | ".join(f"{h / 24 / m:,.1f}" for m in args.machines) + " |")


if __name__ == "__main__":
    main()
