"""``codescape plot``: every analysis figure for one or more analysis directories."""

from __future__ import annotations

from pathlib import Path


def add_parser(p):
    p.add_argument("dirs", nargs="+", help="analysis directories (written by `codescape analyze`)")
    p.add_argument("--out", default=None, help="figure directory (default <first dir>/figures)")
    p.add_argument("--bins", type=int, default=10, help="equal-width quality bins of the dimensionality and coupling plots")
    p.add_argument("--grid", type=int, default=50, help="slice grid points per axis (paper: 50)")
    p.add_argument("--span", type=float, default=1.0, help="half-width of the eigenvector slices, in box units")
    p.add_argument("--no-slices", action="store_true", help="skip the 2-D loss slices (the slowest figures)")
    p.set_defaults(fn=run)


def run(args) -> int:
    from ..analysis import plot_all

    out = Path(args.out or Path(args.dirs[0]) / "figures")
    paths = plot_all(args.dirs, out, bins=args.bins, grid=args.grid, span=args.span, slices=not args.no_slices)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
