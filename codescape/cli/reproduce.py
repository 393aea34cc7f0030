"""``codescape reproduce``: the paper's study at one of three scales, resumable, with its report."""

from __future__ import annotations


def add_parser(p):
    from ..study.scales import PARTS, SCALES, TASKS

    p.add_argument("--scale", default="smoke", choices=list(SCALES),
                   help="smoke: every part in minutes; laptop: the whole study reduced (about an hour on 2 cores); "
                        "paper: the paper's sizes")
    p.add_argument("--out", default=None, help="study directory (default runs/study-<scale>); rerun to resume")
    p.add_argument("--only", action="append", default=[], metavar="PART_OR_TASK",
                   help=f"restrict to parts ({', '.join(PARTS)}) and/or tasks ({', '.join(TASKS)}); repeatable or "
                        "comma-separated")
    p.add_argument("--no-report", action="store_true", help="run the cells only")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(fn=run)


def run(args) -> int:
    from ..study import run_study

    out = args.out or f"runs/study-{args.scale}"
    r = run_study(args.scale, out, only=args.only, progress=not args.quiet, report=not args.no_report)
    n_failed = len(r["failed"])
    print(f"study '{args.scale}': {len(r['cells'])} cells finished, {n_failed} failed; wrote {out}/cells/"
          + (f", {r['report']} and {out}/report.md" if r["report"] else ""))
    return 1 if n_failed else 0
