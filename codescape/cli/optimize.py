"""``codescape optimize``: one search run, written to a run directory."""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

import numpy as np

from .options import add_set, add_task, parse_sets, split_sets


def add_parser(p):
    from ..optim import names

    add_task(p)
    p.add_argument("--algo", default="gc-pfo", help=f"algorithm: {', '.join(names())}, or a path "
                                                    "module.path:ClassName")
    p.add_argument("--budget", type=int, default=25_000,
                   help="loss evaluations (whole iterations of the population are spent)")
    p.add_argument("--seed", type=int, default=0, help="random seed: the same seed gives the same run")
    p.add_argument("--population", type=int, default=None,
                   help="candidates per iteration (default: the task's, 250 for locomotion_84, else 500)")
    add_set(p, help="an algorithm hyperparameter (sigma=0.1) or a task configuration key (steps=400); repeatable")
    p.add_argument("--restarts", action="store_true", help="restart on stagnation (10 iterations) or after 250 iterations")
    p.add_argument("--out", default=None, help="output directory (default runs/<task>-<algo>-seed<seed>)")
    p.add_argument("--resume", action="store_true", help="continue a killed run from its checkpoint in --out")
    p.add_argument("--overwrite", action="store_true", help="start again in an --out that holds a run (its files are deleted)")
    p.add_argument("--checkpoint-every", type=int, default=5,
                   help="iterations between checkpoints (a killed run loses at most these)")
    p.add_argument("--no-render", action="store_true", help="skip rendering the best design")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(fn=run)


def _fresh(out: Path) -> Path:
    """The first of ``out-2``, ``out-3``, ... that does not exist yet."""
    i = 2
    while out.with_name(f"{out.name}-{i}").exists():
        i += 1
    return out.with_name(f"{out.name}-{i}")


def run(args) -> int:
    from .. import optim, tasks
    from ..runs import RunDir

    optim.resolve(args.algo)  # a clear error naming the valid algorithms, or what is wrong with a path
    hp, task_cfg = split_sets(args.algo, parse_sets(args.set))
    optim.check_algorithm(args.algo, hp)  # its settings next; the task's and the budget after
    try:
        task = tasks.make(args.task, **task_cfg)
    except ValueError as e:
        if "unknown key" not in str(e):
            raise
        valid_hp = sorted(set(optim.hyperparameters(args.algo)) - {"population", "iterations"})
        raise ValueError(f"{e}; or an algorithm hyperparameter of {args.algo}: {', '.join(valid_hp)}") from None
    out = Path(args.out or f"runs/{task.name}-{args.algo}-seed{args.seed}")
    if args.resume and args.overwrite:
        raise ValueError("--resume continues the run in --out and --overwrite deletes it; pass one")
    if RunDir(out).has_checkpoint() and not args.resume:
        if not args.overwrite:
            raise ValueError(f"{out} holds a run already; pass --resume to continue it, --overwrite to start again "
                             f"in it, or choose another --out (e.g. --out {_fresh(out)})")
        shutil.rmtree(out)
    pop = args.population or optim.default_population(task, optim.make(args.algo, **hp))
    if args.budget % pop and args.budget > pop:
        print(f"codescape: budget {args.budget} is not a multiple of the population ({pop}): the run spends "
              f"{args.budget // pop * pop} evaluations ({args.budget // pop} iteration{'s' * (args.budget // pop != 1)})",
              file=sys.stderr)
    t0 = time.perf_counter()
    res = optim.optimize(
        task, args.algo, budget=args.budget, seed=args.seed, population=args.population,
        restarts=args.restarts, out=out, resume=args.resume, checkpoint_every=args.checkpoint_every,
        progress=not args.quiet, **hp,
    )
    if not np.isfinite(res.best_loss):
        print(f"{task.name} / {args.algo} / seed {args.seed}: no finite loss in {res.evaluations} evaluations; "
              "best.npz holds x = NaN, loss = inf")
    else:
        print(f"{task.name} / {args.algo} / seed {args.seed}: best loss {res.best_loss:.6f} ({res.precision}, "
              f"confirmed; {res.found_loss:.6f} as found) after {res.evaluations} evaluations "
              f"({time.perf_counter() - t0:.1f} s, confirmation {res.confirm_seconds:.1f} s)")
    if res.regions:
        frozen, total = res.frozen_region_iterations
        print(f"regions: {frozen} of {total} region-iterations frozen (every gradient zero"
              + ("; zero_grad=keep leaves them where they are" if res.algorithm.uses_grad else "")
              + f"), {res.refused_moves} moves refused (not finite)")
    print(f"wrote {out}/config.json (configuration, seed, versions), {out}/history.csv (one row per iteration),")
    print(f"      {out}/best.npz (x: best confirmed design in [-1, 1]^{task.dim}, loss in float64, found_loss),")
    print(f"      {out}/diagnostics.csv (per region, GC-PFO/PFO), {out}/checkpoint.npz (for --resume)"
          if (out / "diagnostics.csv").exists() else f"      {out}/checkpoint.npz (for --resume)")
    if not args.no_render and np.all(np.isfinite(res.best_x)):
        from ..render import render

        try:
            path = render(task, res.best_x, out / "best.gif")
            print(f"      {path} (the best design moving)")
        except ValueError as e:  # task without a renderer
            print(f"      (no rendering: {e})")
    return 0
