"""How often the manipulation engine's skippable projections act.

Per step of a full-horizon rollout of one device's sub-batch (``--designs`` designs x
the task's environments), prints the fraction of steps in which the buckling passes
and the object contacts act somewhere in the sub-batch (otherwise
``pbd.Config.skip_inactive`` skips them) and the mean fraction of samples with an
object contact (those the object contacts work on):

    python benchmarks/pbd_activity.py --task manipulation_320 --draw uniform --seeds 0 1 2
    python benchmarks/pbd_activity.py --task manipulation_216 --draw corner
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from bench_tasks import DRAWS, draw
from codescape import tasks
from codescape.physics import pbd



def activity(t, X):
    params, state, _ = t.to_params(X)
    cfg, model = t.config.physics, t.model

    def body(s, i):
        p = pbd.integrate_fingers(model, cfg, params, s, i)
        c, th = pbd.predict_object(model, cfg, params, s.obj, i)
        near = pbd.object_near(model, cfg, params, p, c, th)
        s, active = pbd.step_activity(model, cfg, params, s, i)
        return s, (active["buckling"], active["object_contacts"], jnp.mean(near))

    _, out = jax.jit(lambda s: jax.lax.scan(body, s, jnp.arange(t.config.steps - 1)))(state)
    return [float(np.mean(o)) for o in out]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="manipulation_320", choices=[n for n in tasks.names() if "manipulation" in n])
    ap.add_argument("--designs", type=int, default=10, help="designs in the sub-batch (default: vg_sub_batch)")
    ap.add_argument("--draw", choices=DRAWS, default="uniform")
    ap.add_argument("--seeds", type=int, nargs="*", default=[0])
    ap.add_argument("--steps", type=int, default=None)
    args = ap.parse_args()
    t = tasks.make(args.task, **({} if args.steps is None else {"steps": args.steps}))
    print(f"# {args.task}, {args.designs} designs ({args.draw}) x {t.config.n_envs} environments, "
          f"{t.config.steps} steps")
    print(f"{'seed':>4s} {'buckling acts':>14s} {'object acts':>12s} {'samples in contact':>19s}")
    for seed in args.seeds:
        b, o, n = activity(t, draw(np.random.default_rng(seed), args.designs, t.dim, args.draw))
        print(f"{seed:4d} {b:14.3f} {o:12.3f} {n:19.3f}", flush=True)


if __name__ == "__main__":
    main()
