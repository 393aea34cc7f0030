"""Run-loop throughput against the bare batched evaluation, per algorithm and task.

For every task and algorithm: the bare evaluation (``batch_value_and_grad`` for
algorithms that use gradients, ``batch_loss`` otherwise) at the run's
population, best of ``--repeat`` calls after a compile call, on random designs
(``bare``) and on the designs of the run's last iteration (``own``: the cost depends on
the designs, diverging ones cost more); then ``optimize``
for ``--iterations`` iterations with the compiled loop, the step-by-step loop,
and the default loop with float64 confirmation, each timed on a second run
(the first compiles). Prints
evaluations per second and each loop's share of the ``own`` rate.

    XLA_FLAGS=--xla_force_host_platform_device_count=2 python benchmarks/bench_loop.py
    python benchmarks/bench_loop.py --tasks manipulation_320 --steps 200 --n-envs 2 --algos gc-pfo

``--many`` also times ``optimize_many`` over ``--many`` seeds against as many
single runs one at a time.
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
from codescape import optim, tasks


def bare_rate(task, uses_grad: bool, population: int, repeat: int, X=None) -> float:
    if X is None:
        X = np.random.default_rng(0).uniform(-1, 1, (population, task.dim))
    X = jnp.asarray(X, jnp.float32)
    fn = task.batch_value_and_grad if uses_grad else task.batch_loss
    jax.block_until_ready(fn(X))
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(X))
        best = min(best, time.perf_counter() - t0)
    return population / best


def loop_rate(task, algo: str, iterations: int, **kw) -> float:
    pop = task.info.population
    budget = iterations * pop
    cs.optimize(task, algo, budget=budget, seed=0, checkpoint_every=iterations, **kw)  # compiles
    t0 = time.perf_counter()
    cs.optimize(task, algo, budget=budget, seed=1, checkpoint_every=iterations, **kw)
    return budget / (time.perf_counter() - t0)


def last_designs(task, algo: str, iterations: int):
    """The candidates of a run's last iteration: the evaluation's cost depends on the
    designs (diverging ones cost more on XLA:CPU), so the loop is also compared with the
    bare evaluation of what it evaluates."""
    seen = {}
    cs.optimize(task, algo, budget=iterations * task.info.population, seed=1, confirm=False, compiled_loop=False,
                callback=lambda row, X, L: seen.update(X=X))
    return seen["X"]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--tasks", nargs="*", default=["locomotion_84", "locomotion_155"])
    p.add_argument("--algos", nargs="*", default=None)
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--steps", type=int, default=None, help="override the horizon")
    p.add_argument("--n-envs", type=int, default=None, help="manipulation environments")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--many", type=int, default=0, help="also time optimize_many over this many seeds")
    args = p.parse_args()
    print(f"# machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"devices: {len(jax.devices())} x {jax.devices()[0].platform}; jax {jax.__version__}")
    print(f"{'task':16s} {'algo':13s} {'bare/s':>9s} {'own/s':>9s} {'loop/s':>9s} {'share':>6s} {'step/s':>9s} "
          f"{'share':>6s} {'+conf/s':>9s} {'share':>6s}   (shares of own/s)")
    for name in args.tasks:
        cfg = {k: v for k, v in (("steps", args.steps), ("n_envs", args.n_envs)) if v is not None}
        task = tasks.make(name, **cfg)
        pop = task.info.population
        for algo in args.algos or optim.names():
            uses_grad = optim.make(algo).uses_grad
            bare = bare_rate(task, uses_grad, pop, args.repeat)
            own = bare_rate(task, uses_grad, pop, args.repeat, last_designs(task, algo, args.iterations))
            comp = loop_rate(task, algo, args.iterations, confirm=False, compiled_loop=True)
            step = loop_rate(task, algo, args.iterations, confirm=False, compiled_loop=False)
            conf = loop_rate(task, algo, args.iterations, confirm=True)  # what optimize does by default
            print(f"{name:16s} {algo:13s} {bare:9.1f} {own:9.1f} {comp:9.1f} {comp / own:6.0%} {step:9.1f} "
                  f"{step / own:6.0%} {conf:9.1f} {conf / own:6.0%}", flush=True)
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
