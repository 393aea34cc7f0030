"""``codescape analyze`` and ``codescape plot``."""

from __future__ import annotations

from pathlib import Path


def add_commands(sub):
    s = sub.add_parser("analyze", help="sample regions along a PFO trajectory and characterise their gradients")
    s.add_argument("--task", default="locomotion_84")
    s.add_argument("--regions", type=int, default=1000, help="regions = PFO iterations (paper: 1000)")
    s.add_argument("--samples", type=int, default=None, help="points per region (paper: 100/200/250/350)")
    s.add_argument("--sigma", type=float, default=0.2, help="sampling std in box units (paper: 0.2)")
    s.add_argument("--population", type=int, default=None, help="PFO candidates per iteration")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help="task config override")
    s.add_argument("--out", default=None, help="directory (default runs/analysis-<task>-seed<seed>); reruns resume")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(fn=run_analyze)

    s = sub.add_parser("plot", help="write every analysis figure (PNG and PDF) for analysis directories")
    s.add_argument("dirs", nargs="+")
    s.add_argument("--out", default=None, help="figure directory (default <first dir>/figures)")
    s.add_argument("--bins", type=int, default=10)
    s.add_argument("--grid", type=int, default=50, help="slice grid points per axis (paper: 50)")
    s.add_argument("--span", type=float, default=1.0, help="eigenvector slice half-width in box units")
    s.add_argument("--no-slices", action="store_true")
    s.set_defaults(fn=run_plot)


def run_analyze(args) -> int:
    from .. import tasks
    from ..cli import _parse_sets
    from .regions import sample_regions

    task = tasks.make(args.task, **_parse_sets(args.set))
    out = Path(args.out or f"runs/analysis-{task.name}-seed{args.seed}")
    rs = sample_regions(task, n_regions=args.regions, n_samples=args.samples, sigma=args.sigma, seed=args.seed,
                        out=out, population=args.population, progress=not args.quiet)
    ed = rs.column("effective_dimensionality")
    print(f"{task.name}: {len(rs.rows)} regions, ED median {float(__import__('numpy').median(ed)):.2f}; "
          f"wrote {out}/regions.csv (one row per region), {out}/regions/ (spectra), {out}/means.npz")
    return 0


def run_plot(args) -> int:
    from .figures import plot_all

    out = Path(args.out or Path(args.dirs[0]) / "figures")
    paths = plot_all(args.dirs, out, bins=args.bins, grid=args.grid, span=args.span, slices=not args.no_slices)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
