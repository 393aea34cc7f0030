"""``codescape evaluate``: the loss of a design (default: the nominal one), optionally at smaller time steps
and rendered."""

from __future__ import annotations

from .options import add_set, add_task, make_task, parse_sets


def add_parser(p):
    add_task(p)
    p.add_argument("--design", help="design file (.npz with 'x', .npy, .json, .txt); default: box centre")
    add_set(p)
    p.add_argument("--refine", type=int, nargs="+", metavar="F", default=[],
                   help="also the float64 loss with the time step divided by F over the same span of time "
                        "(tasks with a refinement: the locomotion tasks)")
    p.add_argument("--out", help="render to this file (.gif, .png, .pdf, .svg)")
    p.set_defaults(fn=run)


def run(args) -> int:
    import numpy as np

    from .. import io as cio
    from .. import tasks
    from ..render import render
    from ..tasks.stability import TOLERANCE

    task = make_task(args.task, parse_sets(args.set))
    finer = [(f, tasks.make(args.task, **tasks.refined(args.task, f, **parse_sets(args.set)))) for f in args.refine]
    x = np.zeros(task.dim) if args.design is None else cio.load_design(args.design, task.dim)
    x = task.space.check(x)
    loss32 = float(task.batch_loss(np.asarray(x, np.float32)[None])[0])
    st = tasks.stability(task, x[None]).row()
    loss64 = st["loss"]
    print(f"{task.name}: loss {loss64:.6f} (float64, evaluated alone)  {loss32:.6f} (float32, batched path)  "
          f"(design: {'nominal (box centre)' if args.design is None else args.design})")
    print(f"  spread: {st['k']} copies moved by {st['eps']:g} (the size of rounding): median {st['median']:.9f}, "
          f"low {st['low']:.9f}, high {st['high']:.9f}" + ("; a copy diverged" if st["diverged"] else "")
          + ("  (reproducible: within the tolerance)" if st["high"] - st["low"] <= TOLERANCE
             and not st["diverged"] else "  (wider than the tolerance: another machine may give another loss)"))
    for f, fine in finer:
        print(f"  at dt / {f}: loss {float(fine.confirm(x[None])[0]):.6f} (float64; {fine.config.steps} positions)")
    if args.out:
        print(f"wrote {render(task, x, args.out)}")
    return 0
