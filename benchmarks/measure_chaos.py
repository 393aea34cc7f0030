"""How far float32 losses are from the truth: random against optimised designs, per task.

For each task: ``|float32 - float64|`` of the loss, where float32 is the batched
search path (``task.batch_loss`` of the whole set at once) and float64 the
canonical single-design path (``task.confirm``), over random designs and over
designs that a GC-PFO run found (its archive of the best distinct designs), as
median and 95th percentile; then the spread (max - min, std) of the best
design's float64 loss under ``--perturbations`` random perturbations of size
1e-6 of the box (each coordinate moved by ``U(-1, 1) x 1e-6 x 2``).

    XLA_FLAGS=--xla_force_host_platform_device_count=2 python benchmarks/measure_chaos.py
    python benchmarks/measure_chaos.py --tasks manipulation_216 --random 8 --no-optimised
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

import codescape as cs
from codescape import tasks


def gaps(task, X) -> np.ndarray:
    f32 = np.asarray(task.batch_loss(jnp.asarray(X, jnp.float32)), np.float64)
    f64 = task.confirm(X)
    return np.abs(f32 - f64)


def line(what, g):
    return f"{what:28s} n={g.size:4d}  median {np.median(g):9.2e}  p95 {np.percentile(g, 95):9.2e}  max {g.max():9.2e}"


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--tasks", nargs="*", default=["locomotion_84", "locomotion_155"])
    p.add_argument("--random", type=int, default=100)
    p.add_argument("--seeds", type=int, default=2, help="GC-PFO runs whose archives are the optimised designs")
    p.add_argument("--budget", type=int, default=25_000)
    p.add_argument("--perturbations", type=int, default=64)
    p.add_argument("--no-optimised", action="store_true")
    args = p.parse_args()
    print(f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"devices: {len(jax.devices())} x {jax.devices()[0].platform}; jax {jax.__version__}")
    rng = np.random.default_rng(0)
    for name in args.tasks:
        task = tasks.make(name)
        t0 = time.perf_counter()
        print(f"## {name}")
        print(line("random designs", gaps(task, rng.uniform(-1, 1, (args.random, task.dim)))), flush=True)
        if args.no_optimised:
            continue
        designs, best = [], None
        for seed in range(args.seeds):
            res = cs.optimize(task, "gc-pfo", budget=args.budget, seed=100 + seed)
            designs.append(res.archive_X)
            if best is None or res.best_loss < best[1]:
                best = (res.best_x, res.best_loss)
            print(f"   run seed {100 + seed}: confirmed {res.best_loss:.4f}, as found {res.found_loss:.4f}, "
                  f"lowest as found {res.found_best_loss:.4f}", flush=True)
        print(line("optimised designs (archives)", gaps(task, np.concatenate(designs))))
        x = best[0]
        P = x[None] + rng.uniform(-1, 1, (args.perturbations, task.dim)) * 2e-6
        vals = task.confirm(np.clip(P, -1, 1))
        print(f"{'best design +- 1e-6 of box':28s} float64 loss {best[1]:.5f}: spread (max - min) {np.ptp(vals):.3e}, "
              f"std {vals.std():.3e} over {args.perturbations}  ({time.perf_counter() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
