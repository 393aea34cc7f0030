"""Throughput of every task's batched paths.

Prints, per task and batch size, loss evaluations/s and value-and-gradient
evaluations/s (best of ``--repeat`` timed calls after one compile call) and the
process's peak resident memory after the task's runs. Run it once as is (all
cores as one XLA device) and once with the batch sharded over host devices:

    python benchmarks/bench_tasks.py
    XLA_FLAGS=--xla_force_host_platform_device_count=2 python benchmarks/bench_tasks.py

``taskset -c 0`` pins it to one core. ``--tasks``, ``--batches`` and
``--steps`` shrink the workload. Manipulation tasks default to batches 50 and
500 with value-and-grad only (``--loss`` adds the loss), timed once (a batch of
500 takes minutes). ``--draw`` picks where the designs are drawn; ``--set``
overrides task settings (``--set skip_inactive=false``, ``--set fidelity=converged``);
``--confirm`` adds the float64 confirmation's time per design.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import time

import jax
import jax.numpy as jnp
import numpy as np

from codescape import tasks


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def timeit(fn, X, repeat, warm=True):
    if not warm:  # one call, compile included
        t0 = time.perf_counter()
        jax.block_until_ready(fn(X))
        return time.perf_counter() - t0
    jax.block_until_ready(fn(X))
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(X))
        best = min(best, time.perf_counter() - t0)
    return best


DRAWS = ("uniform", "init", "corner")


def draw(rng, n: int, dim: int, kind: str):
    """``n`` designs ``(n, dim)`` in float32: uniform in the box, uniform in [-0.5, 0.5]
    (``init``), or the box's corners (the signs of uniform draws)."""
    X = rng.uniform(-1, 1, (n, dim))
    return jnp.asarray({"uniform": X, "init": X / 2, "corner": np.sign(X)}[kind], jnp.float32)


def overrides(pairs):
    """``KEY=VALUE`` strings -> a dict (values read as JSON where they parse: numbers, true/false)."""
    out = {}
    for kv in pairs:
        if "=" not in kv:
            raise SystemExit(f"--set takes KEY=VALUE, got {kv!r}")
        k, v = kv.split("=", 1)
        try:
            out[k] = json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--tasks", nargs="*", default=None)
    p.add_argument("--batches", nargs="*", type=int, default=None,
                   help="default: 1 50 250 500 (locomotion), 50 500 (manipulation)")
    p.add_argument("--steps", type=int, default=None, help="override the horizon")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--no-loss", action="store_true", help="time value-and-grad only")
    p.add_argument("--loss", action="store_true", help="time the loss of the manipulation tasks too (skipped by default)")
    p.add_argument("--once", action="store_true", help="one call per batch, compile time included (for huge batches)")
    p.add_argument("--draw", choices=DRAWS, default="uniform",
                   help="uniform in the box (default), uniform in [-0.5, 0.5] (the optimisers' start), or the "
                        "box's corners (signs of uniform draws; the manipulation tasks' contacts and "
                        "buckling act more there, so their skips of inactive projections save less)")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="task configuration overrides, e.g. skip_inactive=false or fidelity=converged")
    p.add_argument("--confirm", action="store_true",
                   help="also time the float64 confirmation of 8 designs (each alone; what a reported loss costs)")
    args = p.parse_args()
    names = args.tasks or tasks.names()
    print(f"# designs: {args.draw}; overrides: {overrides(args.set)}")
    print(f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"devices: {len(jax.devices())} x {jax.devices()[0].platform}; "
          f"affinity: {len(os.sched_getaffinity(0))} cores; jax {jax.__version__}")
    print(f"{'task':16s} {'batch':>6s} {'loss/s':>10s} {'vg/s':>10s} {'vg s/call':>10s} {'peak MB':>9s}")
    for name in names:
        cfg = {} if args.steps is None else {"steps": args.steps}
        t = tasks.make(name, **cfg, **overrides(args.set))
        rng = np.random.default_rng(0)
        heavy = name.startswith("manipulation")
        batches = args.batches or ([50, 500] if heavy else [1, 50, 250, 500])
        repeat = 1 if heavy else args.repeat
        for b in batches:
            X = draw(rng, b, t.dim, args.draw)
            skip_loss = args.no_loss or (heavy and not args.loss)
            tl = float("nan") if skip_loss else timeit(t.batch_loss, X, repeat, warm=not args.once)
            tg = timeit(t.batch_value_and_grad, X, repeat, warm=not args.once)
            print(f"{name:16s} {b:6d} {b / tl:10.1f} {b / tg:10.1f} {tg:10.3f} {peak_rss_mb():9.0f}", flush=True)
        if args.confirm:
            X = draw(rng, 8, t.dim, args.draw)
            t.confirm(X)  # the compile
            t0 = time.perf_counter()
            t.confirm(X)
            print(f"{name:16s} float64 confirmation: {(time.perf_counter() - t0) / 8:.3f} s per design "
                  f"({t.config.steps} steps, dt {t.time_step:g})", flush=True)


if __name__ == "__main__":
    main()
