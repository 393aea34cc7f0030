"""Fingerprints of short runs of every registered algorithm (and of each of GC-PFO's options) at a
fixed seed: a refactor that must not move a number records them before and compares after.

    python benchmarks/fingerprint.py --out before.json        # before the change
    python benchmarks/fingerprint.py --check before.json      # after: exit 1 on any difference

A fingerprint is the SHA-256 of the run's best design, best loss and per-iteration history
(the losses and diagnostics the loop saw, its clock left out; float32, Locomotion_84 at 30 steps, three iterations of 32 or 40 candidates).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys

import numpy as np

import codescape as cs

#: GC-PFO's options, each on alone (and two together), on GC-PFO's small setting
GC_OPTIONS = [
    {"cov_from": "evaluated"}, {"loss_scaling": "standardize"}, {"grad_norm": "unit"}, {"grad_norm": "clip"},
    {"zero_grad": "isotropic"}, {"step": "sqrt"}, {"shrinkage": 0.3}, {"grad_step": 0.5}, {"trust": 0.05},
    {"dead": "reseed"}, {"chaos_trust": 1.0}, {"selection_cov": 0.5}, {"momentum": 0.05},
    {"selection_cov": 0.5, "shrinkage": 0.5, "chaos_trust": 1.0, "momentum": 0.05, "grad_step": 0.2},
]


def runs():
    """(label, algorithm name, settings) of every fingerprinted run."""
    for name in cs.optim.names():
        cls = cs.optim.resolve(name)
        gc = issubclass(cls, cs.optim.GCPFO)
        yield name, name, {"particles": 8} if gc else {}
        if name == "gc-pfo":
            for opts in GC_OPTIONS:
                yield f"gc-pfo {json.dumps(opts, sort_keys=True)}", name, {"particles": 8, **opts}


def fingerprint(name: str, hp: dict, task) -> str:
    pop = 32 if "particles" in hp else 40
    r = cs.optimize(task, cs.optim.make(name, **hp), budget=3 * pop, population=pop, seed=3, confirm=False,
                    progress=False)
    h = hashlib.sha256()
    h.update(np.asarray(r.best_x, np.float64).tobytes())
    h.update(np.float64(r.best_loss).tobytes())
    h.update(json.dumps([{k: v for k, v in row.items() if k != "wall_time"} for row in r.history], sort_keys=True,
                        default=float).encode())
    return h.hexdigest()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", help="write the fingerprints here (JSON)")
    p.add_argument("--check", help="compare with the fingerprints in this file; exit 1 on any difference")
    a = p.parse_args(argv)
    task = cs.tasks.make("locomotion_84", steps=30)
    got = {label: fingerprint(name, hp, task) for label, name, hp in runs()}
    for k, v in got.items():
        print(f"{v[:16]}  {k}")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(got, f, indent=1)
    if a.check:
        want = json.load(open(a.check))
        moved = [k for k in want if got.get(k) != want[k]]
        print(f"{len(want) - len(moved)} of {len(want)} the same" + (f"; moved: {', '.join(moved)}" if moved else ""))
        return 1 if moved else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
