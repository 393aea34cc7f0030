"""The ``codescape`` command."""

from __future__ import annotations

import argparse
import os
import sys


def _use_all_cpu_cores():
    """On CPU, expose one XLA host device per core (at most 8) so batched
    evaluation shards over all of them. Respects an explicit setting."""
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags or os.environ.get("CODESCAPE_NO_HOST_DEVICES"):
        return
    n = min(os.cpu_count() or 1, 8)
    if n > 1:
        os.environ["XLA_FLAGS"] = (flags + f" --xla_force_host_platform_device_count={n}").strip()


def _parse_sets(items):
    out = {}
    for item in items or []:
        if "=" not in item:
            raise SystemExit(f"--set takes key=value, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def _cmd_tasks(args):
    from . import tasks

    for name in tasks.names():
        t = tasks.make(name)
        print(f"{name:18s} dim {t.dim:4d}  morphology {t.space.n_morphology:4d}  control {t.space.n_control:3d}")
    return 0


def _make_task(name, sets):
    from . import tasks

    return tasks.make(name, **sets)


def _cmd_evaluate(args):
    import numpy as np

    from . import io as cio
    from .render import render

    task = _make_task(args.task, _parse_sets(args.set))
    x = np.zeros(task.dim) if args.design is None else cio.load_design(args.design, task.dim)
    x = task.space.check(x)
    loss = float(task.loss(x))
    print(f"{task.name}: loss {loss:.6f}  (design: {'nominal (box centre)' if args.design is None else args.design})")
    if args.out:
        out = render(task, x, args.out)
        print(f"wrote {out}")
    return 0


def _cmd_render(args):
    from . import io as cio
    from .render import render

    task = _make_task(args.task, _parse_sets(args.set))
    x = task.space.check(cio.load_design(args.design, task.dim))
    out = render(task, x, args.out, fps=args.fps, frames=args.frames)
    print(f"wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="codescape", description="Robot co-design: tasks, optimisers, landscape analysis.")
    sub = p.add_subparsers(dest="cmd", required=True)

    s = sub.add_parser("tasks", help="list the registered tasks")
    s.set_defaults(fn=_cmd_tasks)

    s = sub.add_parser("evaluate", help="evaluate a design (default: the nominal one) and optionally render it")
    s.add_argument("--task", default="locomotion_84")
    s.add_argument("--design", help="design file (.npz with 'x', .npy, .json, .txt); default: box centre")
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help="task config override, e.g. steps=400")
    s.add_argument("--out", help="render to this file (.gif or .png)")
    s.set_defaults(fn=_cmd_evaluate)

    s = sub.add_parser("render", help="render a design as a GIF or PNG")
    s.add_argument("--task", required=True)
    s.add_argument("--design", required=True)
    s.add_argument("--out", default="robot.gif")
    s.add_argument("--set", action="append", metavar="KEY=VALUE")
    s.add_argument("--fps", type=int, default=30)
    s.add_argument("--frames", type=int, default=120)
    s.set_defaults(fn=_cmd_render)

    try:
        from .optim import cli as optim_cli

        optim_cli.add_commands(sub)
    except ImportError:  # pragma: no cover - during bootstrap only
        pass
    try:
        from .analysis import cli as analysis_cli

        analysis_cli.add_commands(sub)
    except ImportError:  # pragma: no cover
        pass
    return p


def main(argv=None) -> int:
    _use_all_cpu_cores()
    args = build_parser().parse_args(argv)
    try:
        return int(args.fn(args) or 0)
    except (ValueError, FileNotFoundError) as e:
        print(f"codescape: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
