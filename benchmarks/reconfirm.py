"""A reproduction check anyone can run: re-evaluate a results store's recorded bests on this machine.

    python benchmarks/reconfirm.py docs/results/paper-locomotion --sample 100
    python benchmarks/reconfirm.py docs/results/laptop --sample 0          # every cell

For a seeded sample of the store's optimisation cells (``--sample 0``: all of them), each run's
recorded best design (``best.npz``) is evaluated again alone in float64 (``codescape.confirm``) and
compared with the loss its ``cell.json`` recorded. It prints how many give their recorded loss to
1e-9, and for those that do not, whether the spread the store recorded for that design (its
stability cell: the lowest and highest loss of copies moved by rounding-sized steps) holds the new
value. A design that differs and lies outside its recorded spread, or has none recorded, is listed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from codescape import io as cio  # noqa: E402
from codescape.study.jobs import make_task  # noqa: E402
from codescape.tasks.stability import EXACT  # noqa: E402  (a recorded loss is reproduced this close)


def _records(store: Path) -> tuple[list[dict], dict]:
    """The store's optimisation records with a best design, and its stability results by design path."""
    runs, spreads = [], {}
    for f in sorted((store / "cells").rglob("cell.json")):
        rec = cio.load_json(f)
        spec = rec["spec"]
        if spec["kind"] == "optimize" and (f.parent / "best.npz").exists():
            runs.append(rec)
        elif spec["kind"] == "stability":
            spreads[spec["extra"]["design"]] = rec["result"]
    return runs, spreads


def reconfirm(store: Path, sample: int, seed: int = 0) -> dict:
    runs, spreads = _records(store)
    if sample and sample < len(runs):
        pick = np.random.default_rng(seed).choice(len(runs), size=sample, replace=False)
        runs = [runs[i] for i in sorted(pick)]
    rows = []
    for rec in runs:
        spec = rec["spec"]
        x = np.asarray(cio.load_npz(store / "cells" / rec["id"] / "best.npz")["x"], np.float64)
        if not np.all(np.isfinite(x)):
            continue
        now = float(make_task(spec["task"], spec["task_config"]).confirm(x[None])[0])
        recorded = float(rec["result"]["best_loss"])
        sp = spreads.get(f"cells/{rec['id']}/best.npz")
        rows.append({"cell": rec["id"], "recorded": recorded, "now": now, "same": abs(now - recorded) <= EXACT,
                     "spread": [sp["low"], sp["high"]] if sp else None,
                     "held": (sp["low"] - EXACT <= now <= sp["high"] + EXACT) if sp else None})
    return {"store": str(store), "cells": len(rows), "same": sum(r["same"] for r in rows), "rows": rows,
            "versions": cio.versions()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("store", type=Path)
    p.add_argument("--sample", type=int, default=100, help="cells to re-evaluate (0: all)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, help="also write the rows here")
    args = p.parse_args(argv)
    out = reconfirm(args.store, args.sample, args.seed)
    differ = [r for r in out["rows"] if not r["same"]]
    held = [r for r in differ if r["held"]]
    v = out["versions"]
    print(f"{out['store']}: {out['same']} of {out['cells']} recorded bests give their recorded loss to {EXACT:g} on "
          f"{v['cpu']} ({v['cpu_features']}), {v['platform']}, jax {v['jax']}")
    print(f"  {len(differ)} differ: {len(held)} inside the spread the store recorded for them, "
          f"{sum(r['held'] is False for r in differ)} outside it, {sum(r['spread'] is None for r in differ)} "
          "with no spread recorded")
    for r in differ:
        where = ("inside" if r["held"] else "OUTSIDE") + f" [{r['spread'][0]:.6g}, {r['spread'][1]:.6g}]" if r["spread"] \
            else "no spread recorded"
        print(f"  {r['cell']}: recorded {r['recorded']:.9g}, now {r['now']:.9g} ({where})")
    if args.json:
        cio.save_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
