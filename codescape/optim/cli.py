"""``codescape optimize``."""

from __future__ import annotations

import time
from pathlib import Path


def add_commands(sub):
    s = sub.add_parser("optimize", help="search a task with an optimiser within a budget of evaluations")
    s.add_argument("--task", default="locomotion_84", help="task name (see `codescape tasks`)")
    s.add_argument("--algo", default="gc-pfo", help="algorithm: gc-pfo, pfo, gc-pfo-no-p2, gc-pfo-no-p3, sgd, adam, cma-es, ga")
    s.add_argument("--budget", type=int, default=25_000, help="loss evaluations (default 25000)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--population", type=int, default=None, help="candidates per iteration (default: 250 for locomotion_84, else 500)")
    s.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="an algorithm hyperparameter (sigma=0.1) or a task config key (steps=400); repeatable")
    s.add_argument("--restarts", action="store_true", help="restart on stagnation (10 iterations) or after 250 iterations")
    s.add_argument("--out", default=None, help="output directory (default runs/<task>-<algo>-seed<seed>)")
    s.add_argument("--resume", action="store_true", help="continue a killed run from its checkpoint in --out")
    s.add_argument("--checkpoint-every", type=int, default=5)
    s.add_argument("--no-render", action="store_true", help="skip rendering the best design")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(fn=run)


def split_sets(algo: str, sets: dict) -> tuple[dict, dict]:
    """Split ``--set`` pairs into (algorithm hyperparameters, task config)."""
    from . import base

    hp_keys = set(base.hyperparameters(algo)) - {"population", "iterations"}
    return {k: v for k, v in sets.items() if k in hp_keys}, {k: v for k, v in sets.items() if k not in hp_keys}


def run(args) -> int:
    from .. import tasks
    from ..cli import _parse_sets
    from . import base
    from .loop import optimize

    if args.algo not in base.names():
        raise ValueError(f"unknown algorithm {args.algo!r}; valid algorithms: {', '.join(base.names())}")
    sets = _parse_sets(args.set)
    hp, task_cfg = split_sets(args.algo, sets)
    try:
        task = tasks.make(args.task, **task_cfg)
    except ValueError as e:
        if "unknown config key" in str(e):
            valid_hp = sorted(set(base.hyperparameters(args.algo)) - {"population", "iterations"})
            raise ValueError(
                f"unknown --set key(s) {sorted(set(task_cfg) - set(tasks.base.config_keys(args.task)))}; "
                f"valid: algorithm {args.algo}: {', '.join(valid_hp)}; "
                f"task {args.task}: {', '.join(tasks.base.config_keys(args.task))}"
            ) from None
        raise
    out = Path(args.out or f"runs/{task.name}-{args.algo}-seed{args.seed}")
    if (out / "checkpoint.npz").exists() and not args.resume:
        raise ValueError(f"{out} holds a run already; pass --resume to continue it or choose another --out")
    t0 = time.perf_counter()
    res = optimize(
        task, args.algo, budget=args.budget, seed=args.seed, population=args.population,
        restarts=args.restarts, out=out, resume=args.resume, checkpoint_every=args.checkpoint_every,
        progress=not args.quiet, **hp,
    )
    print(f"{task.name} / {args.algo} / seed {args.seed}: best loss {res.best_loss:.6f} after "
          f"{res.evaluations} evaluations ({time.perf_counter() - t0:.1f} s)")
    print(f"wrote {out}/config.json (configuration, seed, versions), {out}/history.csv (one row per iteration),")
    print(f"      {out}/best.npz (x: best design in [-1, 1]^{task.dim}, loss), {out}/checkpoint.npz (for --resume)")
    if not args.no_render:
        from ..render import render

        try:
            path = render(task, res.best_x, out / "best.gif")
            print(f"      {path} (the best design moving)")
        except ValueError as e:  # task without a renderer
            print(f"      (no rendering: {e})")
    return 0
