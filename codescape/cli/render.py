"""``codescape render``: a design's rollout as a GIF or a still."""

from __future__ import annotations

from .options import add_set, add_task, make_task, parse_sets


def add_parser(p):
    add_task(p, default=None)
    p.add_argument("--design", required=True, help="design file (.npz with 'x', .npy, .json, .txt)")
    p.add_argument("--out", default="robot.gif", help=".gif (animation) or .png / .pdf / .svg (still)")
    add_set(p)
    p.add_argument("--fps", type=int, default=30, help="frames per second of a GIF")
    p.add_argument("--frames", type=int, default=120, help="frames drawn, spread evenly over the rollout")
    p.set_defaults(fn=run)


def run(args) -> int:
    from .. import io as cio
    from ..render import render

    task = make_task(args.task, parse_sets(args.set))
    x = task.space.check(cio.load_design(args.design, task.dim))
    print(f"wrote {render(task, x, args.out, fps=args.fps, frames=args.frames)}")
    return 0
