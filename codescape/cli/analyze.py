"""``codescape analyze``: regions along a PFO trajectory and their gradient structure."""

from __future__ import annotations

from pathlib import Path

from .options import add_set, add_task, make_task, parse_sets


def add_parser(p):
    add_task(p)
    p.add_argument("--regions", type=int, default=1000, help="regions = PFO iterations (paper: 1000)")
    p.add_argument("--samples", type=int, default=None, help="points per region (default: the task's; paper: 100/200/250/350)")
    p.add_argument("--sigma", type=float, default=None, help="sampling std in box units (default: the task's; paper: 0.2)")
    p.add_argument("--population", type=int, default=None, help="PFO candidates per iteration (default: the task's)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the PFO trajectory and the sampling")
    add_set(p)
    p.add_argument("--out", default=None, help="directory (default runs/analysis-<task>-seed<seed>); reruns resume")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(fn=run)


def run(args) -> int:
    import numpy as np

    from ..analysis import sample_regions

    task = make_task(args.task, parse_sets(args.set))
    out = Path(args.out or f"runs/analysis-{task.name}-seed{args.seed}")
    rs = sample_regions(task, n_regions=args.regions, n_samples=args.samples, sigma=args.sigma, seed=args.seed,
                        out=out, population=args.population, progress=not args.quiet)
    ed = rs.column("effective_dimensionality")
    print(f"{task.name}: {len(rs.rows)} regions, ED median {float(np.median(ed)):.2f}; "
          f"wrote {out}/regions.csv (one row per region), {out}/regions/ (spectra), {out}/means.npz")
    return 0
