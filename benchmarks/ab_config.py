"""Paired A/B of task settings: whole value-and-gradient of one device's sub-batch.

Each variant is the task with some settings overridden; all are compiled first, then
called in turn for ``--rounds`` rounds, and the script prints each variant's median
time and its median ratio to the first variant's time in the same round (pairing
cancels much of a shared machine's drift). Pin it to one core to mimic one of two
host devices:

    taskset -c 1 python benchmarks/ab_config.py --draw uniform \\
        --variant off skip_inactive=false --variant on
    taskset -c 1 python benchmarks/ab_config.py --draw corner \\
        --variant off skip_inactive=false --variant c4 object_compact=0.25

``--variant NAME [KEY=VALUE ...]`` may be given many times (no pairs: the defaults).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")

import jax  # noqa: E402
import numpy as np  # noqa: E402

from bench_tasks import DRAWS, draw, overrides  # noqa: E402
from codescape import tasks  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="manipulation_320")
    ap.add_argument("--designs", type=int, default=10, help="designs (default: one sub-batch of 10)")
    ap.add_argument("--draw", choices=DRAWS, default="uniform")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--variant", nargs="+", action="append", required=True, metavar=("NAME", "KEY=VALUE"))
    args = ap.parse_args()
    base = {} if args.steps is None else {"steps": args.steps}
    T = {v[0]: tasks.make(args.task, **base, **overrides(v[1:])) for v in args.variant}
    dim = next(iter(T.values())).dim
    X = draw(np.random.default_rng(0), args.designs, dim, args.draw)
    print(f"# {args.task}, {args.designs} designs ({args.draw}), {len(os.sched_getaffinity(0))} cores, "
          f"jax {jax.__version__}")
    for k, t in T.items():
        a = time.perf_counter()
        jax.block_until_ready(t.batch_value_and_grad(X))
        print(f"{k}: first call (compile included) {time.perf_counter() - a:.1f} s", flush=True)
    times = {k: [] for k in T}
    for _ in range(args.rounds):
        for k, t in T.items():
            a = time.perf_counter()
            jax.block_until_ready(t.batch_value_and_grad(X))
            times[k].append(time.perf_counter() - a)
    first = np.asarray(times[args.variant[0][0]])
    for k, v in times.items():
        v = np.asarray(v)
        print(f"{k:12s} median {np.median(v):8.3f} s   ratio {np.median(v / first):.3f}")


if __name__ == "__main__":
    main()
