"""What round two's GC-PFO options cost: one compiled ``tell`` with each option against the
literal one, beside the value-and-gradient evaluation of the same batch that every iteration
pays anyway (issue 39: the chaos trust is meant to be cheap enough for every iteration).

Each row times ``tell`` on a fixed batch (random designs of the task's dimension, their real
losses and gradients): the fastest of ``--repeats`` calls after one to compile, the calls of
every option interleaved.

    python benchmarks/guidance_cost.py
    python benchmarks/guidance_cost.py --task locomotion_155 --population 250 --repeats 20
"""

from __future__ import annotations

import argparse
import platform
import time

import jax

import codescape as cs
from codescape import optim

#: the options measured, each alone at round two's values, and all of them together
OPTIONS = {"literal": {}, "chaos_trust": {"chaos_trust": 1.0}, "selection_cov": {"selection_cov": 0.2},
           "momentum": {"momentum": 0.02},
           "all three": {"chaos_trust": 1.0, "selection_cov": 0.2, "momentum": 0.02}}


def fastest(calls: dict, repeats: int) -> dict:
    """name -> the fastest of ``repeats`` timed calls, the calls interleaved round by round (on a
    loaded machine the minimum is the least disturbed; interleaving spreads the load evenly)."""
    for f in calls.values():
        jax.block_until_ready(f())  # compile
    best = {k: float("inf") for k in calls}
    for _ in range(repeats):
        for k, f in calls.items():
            t0 = time.perf_counter()
            jax.block_until_ready(f())
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="locomotion_84")
    ap.add_argument("--population", type=int, default=250)
    ap.add_argument("--particles", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=10)
    a = ap.parse_args()
    task = cs.tasks.make(a.task)
    n = task.space.dim
    key = jax.random.PRNGKey(0)
    X = jax.random.uniform(key, (a.population, n), minval=-0.5, maxval=0.5)
    L, G = task.batch_value_and_grad(X)
    calls = {"evaluation": lambda: task.batch_value_and_grad(X)}
    for name, opts in OPTIONS.items():
        algo = optim.make("gc-pfo", particles=a.particles, population=a.population, iterations=100, **opts)
        state = algo.init(key, n, task.space.morphology)
        _, state = optim.jitted(algo, "ask")(key, state)
        calls[name] = (lambda tell, state: lambda: tell(state, X, L, G))(optim.jitted(algo, "tell"), state)
    t = fastest(calls, a.repeats)
    print(f"# {platform.processor() or platform.machine()}, jax {jax.__version__}; {a.task} (n = {n}), "
          f"population {a.population}, {a.particles} particles per region; fastest of {a.repeats}")
    print(f"value and gradient of the batch: {t['evaluation'] * 1e3:.1f} ms")
    print(f"{'options':<14} {'tell (ms)':>10} {'over literal (ms)':>18} {'of the evaluation':>18}")
    for name in OPTIONS:
        extra = t[name] - t["literal"]
        print(f"{name:<14} {t[name] * 1e3:>10.2f} {extra * 1e3:>18.2f} {extra / t['evaluation']:>17.1%}")


if __name__ == "__main__":
    main()
