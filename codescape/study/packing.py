"""Packing: cells small enough to share a device, run as one ``optimize_many`` program.

The grouping rule: optimisation cells that differ only in their seed and in
the value of (at most) one numeric hyperparameter of one algorithm, on one
task with one configuration, population and budget, without restarts,
exploration subsampling or extra confirmation points, are packed, up to
``max_runs`` runs per pack: every seed of a configuration goes in the same
pack (so a pack is the product ``values x seeds`` that ``optimize_many``
runs), configurations are added in grid order while they fit. A pack's batch
is ``runs x population`` designs, large enough to fill a GPU.

A packed run equals the same run alone up to float32 batch effects
(``docs/performance.md``), so whether a study packs is part of its
configuration: the in-process and the Ray executors pack the same way and give
the same numbers. Packs are not checkpointed: a killed pack reruns whole.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

from .. import io as cio
from .cells import Cell, cell_dir, register_kind
from .jobs import result_of, task_of

__all__ = ["pack", "members", "run_pack"]


def _key(c: Cell):
    if c.kind != "optimize" or c.restarts or c.keep or c.confirm_points != 12 or c.extra:
        return None  # a pack's members are plain runs
    from .. import optim

    numeric = set(type(optim.make(c.algo)).numeric)
    names = sorted(k for k in c.hparams if k in numeric)
    if len(names) > 1:
        return None
    static = {k: v for k, v in c.hparams.items() if k not in numeric}
    return (c.task, json.dumps(c.task_config, sort_keys=True), c.algo, json.dumps(static, sort_keys=True),
            tuple(names), c.population, c.budget)


def pack(cells: list[Cell], max_runs: int) -> list[Cell]:
    """``cells`` with packable groups replaced by pack cells (kind ``"pack"``); order kept."""
    if max_runs < 2:
        return list(cells)
    groups: dict = {}
    order: list = []
    for c in cells:
        k = _key(c)
        if k is None:
            order.append(c)
            continue
        if k not in groups:
            groups[k] = {}
            order.append(k)
        hp_value = c.hparams[k[4][0]] if k[4] else None
        groups[k].setdefault(json.dumps(hp_value), []).append(c)
    out = []
    for item in order:
        if isinstance(item, Cell):
            out.append(item)
            continue
        by_value = groups[item]
        seeds_of = {v: sorted(m.seed for m in ms) for v, ms in by_value.items()}
        chunk: list = []
        for v, ms in by_value.items():
            # a product needs the same seeds for every value in the pack
            if chunk and (seeds_of[v] != seeds_of[chunk[0]] or (len(chunk) + 1) * len(ms) > max_runs):
                out.extend(_make(item, by_value, chunk))
                chunk = []
            chunk.append(v)
        if chunk:
            out.extend(_make(item, by_value, chunk))
    return out


def _make(key, by_value, values) -> list[Cell]:
    ms = [m for v in values for m in by_value[v]]
    if len(ms) == 1:
        return ms
    task, _, algo, static, names, population, budget = key
    first = ms[0]
    extra = {"seeds": sorted({m.seed for m in ms}), "values": {names[0]: [json.loads(v) for v in values]} if names else {}}
    return [Cell("pack", task, dict(first.task_config), algo, json.loads(static), 0, budget, population, extra=extra)]


def members(c: Cell) -> list[Cell]:
    """The cells a pack computes, in ``optimize_many``'s order (values outer, seeds inner)."""
    names = list(c.extra["values"])
    values = c.extra["values"][names[0]] if names else [None]
    out = []
    for v in values:
        hp = dict(c.hparams, **({names[0]: v} if names else {}))
        out += [Cell("optimize", c.task, dict(c.task_config), c.algo, hp, int(s), c.budget, c.population)
                for s in c.extra["seeds"]]
    return out


def pack_id(c: Cell) -> str:
    h = hashlib.sha1(json.dumps(c.spec(), sort_keys=True).encode()).hexdigest()[:12]
    return f"{c.task}/pack/{c.algo}-{h}/seed0"


def run_pack(cell: Cell, d: Path, root: Path) -> dict:
    """Run a pack with ``optimize_many`` and write each member's cell as if it had run alone."""
    from ..optim import optimize_many

    task = task_of(cell)
    runs_dir = d / "runs"
    results = optimize_many(task, cell.algo, seeds=cell.extra["seeds"], hparams=cell.extra["values"] or None,
                            budget=cell.budget, population=cell.population, out=runs_dir,
                            compiled_loop=False, progress=False, **cell.hparams)
    from ..optim.many import run_name

    ids = []
    for m, res in zip(members(cell), results):
        numeric = {k: v for k, v in m.hparams.items() if k in cell.extra["values"]}
        src = runs_dir / run_name(m.seed, numeric)
        md = cell_dir(root, m)
        if md.exists():
            shutil.rmtree(md)
        shutil.copytree(src, md)
        rec = {"id": m.id, "spec": m.spec(), "status": "done", "result": result_of(res), "seconds": 0.0,
               "packed_in": cell.id, "versions": cio.versions()}
        cio.save_json(md / "cell.json", rec)
        ids.append(m.id)
    shutil.rmtree(runs_dir, ignore_errors=True)
    return {"members": ids}


register_kind("pack", run_pack, id=pack_id, cost=lambda c: sum(m.cost() for m in members(c)), members=members)
