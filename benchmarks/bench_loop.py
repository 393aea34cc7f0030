"""Run-loop throughput against the bare batched evaluation, per algorithm and task.

The share that matters is the loop's time against the time the evaluation alone
takes for the very designs the loop evaluates. On a noisy machine the two must be
timed side by side, so each algorithm is measured in paired rounds:

1. a run of ``--iterations`` iterations (seed 1) with a callback records the
   candidates of every iteration (they are deterministic for the seed);
2. ``--rounds`` times, in turn: ``optimize`` with the loop under test, then the bare
   evaluation (``batch_value_and_grad`` for algorithms that use gradients,
   ``batch_loss`` otherwise) of those same batches, one call per iteration;
3. the share of a round is the bare time over the loop time; the table gives the
   median over rounds and its range, and the median rates (evaluations per second).

Loops (``--loops``): ``compiled`` (the default loop), ``step`` (ask, evaluate and
tell as separate calls) and ``conf`` (the compiled loop with float64 confirmation, the
default of ``optimize``; with few iterations every iteration is a confirmation point,
so it overstates what confirmation costs a real run). All compile before the rounds.

    XLA_FLAGS=--xla_force_host_platform_device_count=2 python benchmarks/bench_loop.py
    XLA_FLAGS=--xla_force_host_platform_device_count=2 python benchmarks/bench_loop.py \\
        --tasks manipulation_320 --iterations 2 --rounds 2 --algos gc-pfo pfo

``--many`` also times ``optimize_many`` over ``--many`` seeds against as many
single runs one at a time.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

import codescape as cs
from codescape import optim, tasks

LOOPS = {"compiled": dict(confirm=False, compiled_loop=True),
         "step": dict(confirm=False, compiled_loop=False),
         "conf": dict(confirm=True, compiled_loop=True)}


def run_designs(task, algo: str, iterations: int) -> list[np.ndarray]:
    """The candidates of every iteration of the timed run (seed 1)."""
    seen = []
    cs.optimize(task, algo, budget=iterations * task.info.population, seed=1, confirm=False,
                checkpoint_every=iterations, callback=lambda row, X, L: seen.append(np.asarray(X, np.float32)))
    return seen


def time_bare(fn, batches) -> float:
    t0 = time.perf_counter()
    for X in batches:
        jax.block_until_ready(fn(X))
    return time.perf_counter() - t0


def time_loop(task, algo: str, iterations: int, seed: int, **kw) -> float:
    t0 = time.perf_counter()
    cs.optimize(task, algo, budget=iterations * task.info.population, seed=seed,
                checkpoint_every=iterations, **kw)
    return time.perf_counter() - t0


def measure(task, algo: str, iterations: int, rounds: int, loops: list[str]) -> dict:
    uses_grad = optim.make(algo).uses_grad
    fn = task.batch_value_and_grad if uses_grad else task.batch_loss
    batches = [jnp.asarray(X) for X in run_designs(task, algo, iterations)]
    evals = len(batches) * task.info.population
    time_bare(fn, batches[:1])  # compiles
    for name in loops:
        time_loop(task, algo, iterations, 0, **LOOPS[name])  # compiles
    shares = {name: [] for name in loops}
    rates = {name: [] for name in loops}
    bare_rates = []
    for _ in range(rounds):
        for name in loops:
            t_loop = time_loop(task, algo, iterations, 1, **LOOPS[name])
            t_bare = time_bare(fn, batches)
            shares[name].append(t_bare / t_loop)
            rates[name].append(evals / t_loop)
            bare_rates.append(evals / t_bare)
    return {"bare": statistics.median(bare_rates),
            **{name: (statistics.median(rates[name]), statistics.median(shares[name]),
                      min(shares[name]), max(shares[name])) for name in loops}}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--tasks", nargs="*", default=["locomotion_84", "locomotion_155"])
    p.add_argument("--algos", nargs="*", default=None)
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--loops", nargs="*", default=["compiled"], choices=list(LOOPS))
    p.add_argument("--steps", type=int, default=None, help="override the horizon")
    p.add_argument("--n-envs", type=int, default=None, help="manipulation environments")
    p.add_argument("--many", type=int, default=0, help="also time optimize_many over this many seeds")
    args = p.parse_args()
    print(f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"devices: {len(jax.devices())} x {jax.devices()[0].platform}; jax {jax.__version__}; "
          f"{args.iterations} iterations, {args.rounds} paired rounds")
    head = " ".join(f"{name + '/s':>11s} {'share':>6s} {'range':>9s}" for name in args.loops)
    print(f"{'task':16s} {'algo':13s} {'bare/s':>9s} {head}   (share: bare time of the same designs / loop time)")
    for name in args.tasks:
        cfg = {k: v for k, v in (("steps", args.steps), ("n_envs", args.n_envs)) if v is not None}
        task = tasks.make(name, **cfg)
        pop = task.info.population
        for algo in args.algos or optim.names():
            m = measure(task, algo, args.iterations, args.rounds, args.loops)
            cols = " ".join(f"{m[k][0]:11.1f} {m[k][1]:6.0%} {m[k][2]:4.0%}-{m[k][3]:<4.0%}" for k in args.loops)
            print(f"{name:16s} {algo:13s} {m['bare']:9.1f} {cols}", flush=True)
        if args.many:
            algo = (args.algos or ["gc-pfo"])[0]
            seeds = list(range(args.many))
            budget = args.iterations * pop
            cs.optimize_many(task, algo, seeds=seeds, budget=budget, checkpoint_every=args.iterations, confirm=False)
            t0 = time.perf_counter()
            cs.optimize_many(task, algo, seeds=seeds, budget=budget, checkpoint_every=args.iterations, confirm=False)
            many = len(seeds) * budget / (time.perf_counter() - t0)
            t0 = time.perf_counter()
            for s in seeds:
                cs.optimize(task, algo, budget=budget, seed=s, checkpoint_every=args.iterations, confirm=False)
            single = len(seeds) * budget / (time.perf_counter() - t0)
            print(f"{name:16s} {algo:13s} optimize_many x{len(seeds)}: {many:.1f}/s; one at a time: {single:.1f}/s "
                  f"({many / single:.2f}x)", flush=True)


if __name__ == "__main__":
    main()
