"""What the study runs: the cells of each part, in three stages.

Stage 1 needs nothing: the benchmark grid (which on the exploration task also
keeps the designs it evaluated), the ablation, the landscape, the GC-PFO / PFO
readings and ``L_init`` per task. Stage 2 needs the benchmark's selected
hyperparameters: the time-step check of the selected settings' best designs, the
sample-efficiency runs and CMA-ES / GA under each bound handling. Stage 3 renders
each task's best confirmed design.

Every run of every part uses the scale's seeds and sizes (:mod:`.scales`);
the paper's protocol is in the docstrings of the functions below.
"""

from __future__ import annotations

import math

from .cells import Cell
from .scales import PARTS, READINGS, TASKS, Scale

__all__ = ["Selection", "stage1", "stage2", "stage3", "parse_only", "benchmark_cells", "benchmark", "extensions",
           "timestep_cells", "exploration_cells",
           "BASELINES", "VARIANTS", "ALGORITHMS", "TUNED"]

#: the paper's state-of-the-art baselines (GC-PFO's margin is over the best of these)
BASELINES = ("sgd", "adam", "cma-es", "ga")
#: codescape's own GC-PFO variants, benchmarked beside the paper's algorithms (optim/variants.py)
VARIANTS = ("gc-pfo+",)
ALGORITHMS = ("gc-pfo", "pfo", *VARIANTS, *BASELINES)
ABLATIONS = ("gc-pfo", "pfo", "gc-pfo-no-p2", "gc-pfo-no-p3")
#: the w/o P2 reading where the kept eigenvalues fall from P, not n (optim/ablations.py)
NO_P2_FROM_P = {"k_from": "particles"}
#: the tuned hyperparameter of each baseline, the one whose grid is extended past an edge
TUNED = {"sgd": "learning_rate", "adam": "learning_rate", "cma-es": "sigma", "ga": "sigma"}


def parse_only(only, scale: Scale) -> tuple[tuple, tuple]:
    """``--only`` items -> (parts, tasks); each item a part or a task name (none: all)."""
    parts, tasks = [], []
    for item in only or ():
        for name in str(item).split(","):
            name = name.strip()
            if not name:
                continue
            if name in PARTS:
                parts.append(name)
            elif name in TASKS:
                tasks.append(name)
            else:
                raise ValueError(f"--only takes parts ({', '.join(PARTS)}) or tasks ({', '.join(TASKS)}); got {name!r}")
    tasks = [t for t in (tasks or TASKS) if t in scale.tasks]
    return tuple(parts or PARTS), tuple(tasks)


def _pop(scale: Scale, task: str):
    return scale.population.get(task)


def _run(scale, task, algo, hp, seed, budget=None, population=None, **kw) -> Cell:
    return Cell("optimize", task, dict(scale.tasks[task]), algo, dict(hp), int(seed),
                int(budget or scale.budget[task]), population, **kw)


def grid(scale: Scale, task: str) -> list[tuple[str, dict, int | None]]:
    """``(algo, hyperparameters, population)`` of the benchmark on ``task`` (the paper's):
    GC-PFO and PFO with P particles per region and sigma; SGD (momentum 0.9) and
    Adam over the learning rates; CMA-ES and GA over sigma x two populations; and codescape's
    variants (``VARIANTS``) with GC-PFO's settings."""
    pfo_hp = {"particles": scale.particles, "sigma": scale.sigma}
    out = [(a, pfo_hp, _pop(scale, task)) for a in ("gc-pfo", "pfo", *VARIANTS)]
    for algo in ("sgd", "adam"):
        out += [(algo, {"learning_rate": lr}, _pop(scale, task)) for lr in scale.learning_rates]
    for algo in ("cma-es", "ga"):
        out += [(algo, {"sigma": s}, int(p)) for s in scale.evo_sigmas for p in scale.evo_populations[task]]
    return out


def benchmark_cells(scale: Scale, task: str) -> list[Cell]:
    keep = scale.exploration_keep if task == scale.exploration_task else 0
    return [_run(scale, task, a, hp, s, population=p, keep=keep) for a, hp, p in grid(scale, task) for s in scale.seeds]


def _grid_value(v: float) -> float:
    return float(f"{v:.6g}")


def extensions(scale: Scale, task: str, rows: list[dict], cells: list[Cell]) -> list[Cell]:
    """The next wave of grid extensions: for each baseline whose selected value of its tuned
    hyperparameter (``TUNED``) is the smallest or the largest of those run at its selected
    population, the next value beyond it with the grid's spacing there (the ratio of the two
    outermost values: the grids are geometric), every seed; at most
    ``scale.grid_extensions`` values beyond each end of the scale's grid."""
    from .summarise import select_best

    best = select_best([r for r in rows if r["task"] == task])
    base = {a: sorted({float(c.hparams[k]) for c in benchmark_cells(scale, task) if c.algo == a})
            for a, k in TUNED.items()}
    out = []
    for algo, key in TUNED.items():
        b = best.get((task, algo))
        if b is None or key not in b["hparams"] or len(base[algo]) < 2 or not math.isfinite(b["mean"]):
            continue
        ran = sorted({float(c.hparams[key]) for c in cells if c.algo == algo and c.population == b["population"]
                      and set(c.hparams) == {key}})
        v, lo, hi = float(b["hparams"][key]), ran[0], ran[-1]
        g = base[algo]
        if v == lo and sum(x < g[0] for x in ran) < scale.grid_extensions:
            new = _grid_value(lo * g[0] / g[1])
        elif v == hi and sum(x > g[-1] for x in ran) < scale.grid_extensions:
            new = _grid_value(hi * g[-1] / g[-2])
        else:
            continue
        keep = scale.exploration_keep if task == scale.exploration_task else 0
        out += [_run(scale, task, algo, {key: new}, s, population=b["population"], keep=keep) for s in scale.seeds]
    return out


def benchmark(scale: Scale, task: str, root=None) -> list[Cell]:
    """The benchmark's cells on ``task``: the grid (:func:`benchmark_cells`) and, once they
    have finished in the study directory ``root``, its extensions past an edge, wave by
    wave (:func:`extensions`), up to the first wave not yet finished."""
    cells = benchmark_cells(scale, task)
    if root is None:
        return cells
    from .cells import is_done, load

    while all(is_done(root, c) for c in cells):
        rows = []
        for c in cells:
            r = load(root, c)
            rows.append({"task": task, "algo": c.algo, "hparams": c.hparams, "population": c.population,
                         "seed": c.seed, "best_loss": r["result"]["best_loss"]})
        new = extensions(scale, task, rows, cells)
        if not new:
            break
        cells = cells + new
    return cells


def exploration_cells(scale: Scale, root, best: dict) -> list[Cell]:
    """The runs whose kept designs (``explored.npz``) the t-SNE reads: on the exploration
    task, each algorithm at its selected setting (``best``: (task, algo) -> row, as
    :class:`Selection`'s ``best``), the study's first seed."""
    t = scale.exploration_task
    out = []
    for algo in ALGORITHMS:
        b = best.get((t, algo))
        if b is not None:
            out += [c for c in benchmark(scale, t, root) if c.algo == algo and c.hparams == b["hparams"]
                    and c.population == b["population"] and c.seed == scale.seeds[0]]
    return out


def ablation_cells(scale: Scale) -> list[Cell]:
    """GC-PFO, PFO and the two ablations on the ablation task (GC-PFO's settings), and
    each variant's own ablation (:func:`variant_ablation`)."""
    task = scale.ablation_task
    if task not in scale.tasks:
        return []
    hp = {"particles": scale.particles, "sigma": scale.sigma}
    keep = scale.exploration_keep if task == scale.exploration_task else 0
    same_budget = (scale.ablation_budget or scale.budget[task]) == scale.budget[task]
    out = []
    for algo in ABLATIONS:
        k = keep if (algo in ("gc-pfo", "pfo") and same_budget) else 0
        out += [_run(scale, task, algo, hp, s, budget=scale.ablation_budget, population=_pop(scale, task), keep=k)
                for s in scale.seeds]
    # w/o P2 with k falling from P (C's largest rank) instead of n: it cuts from the first iteration
    out += [_run(scale, task, "gc-pfo-no-p2", {**hp, **NO_P2_FROM_P}, s, budget=scale.ablation_budget,
                 population=_pop(scale, task)) for s in scale.seeds]
    for v in VARIANTS:
        for _, algo, vhp in variant_ablation(v):
            k = keep if (algo == v and same_budget) else 0  # the variant's own cells are the benchmark's
            out += [_run(scale, task, algo, {**hp, **vhp}, s, budget=scale.ablation_budget,
                         population=_pop(scale, task), keep=k) for s in scale.seeds]
    return _unique(out)


def variant_options(variant: str) -> dict:
    """The options in which a variant's defaults differ from literal GC-PFO's."""
    import dataclasses

    from .. import optim

    v, lit = optim.make(variant), optim.make("gc-pfo")
    return {f.name: getattr(v, f.name) for f in dataclasses.fields(v)
            if f.name not in ("population", "iterations") and getattr(v, f.name) != getattr(lit, f.name, None)}


def variant_ablation(variant: str) -> list[tuple[str, str, dict]]:
    """``(row, algo, hyperparameters)`` of a variant's ablation: the variant, its w/o P2 and
    w/o P3 (the paper's ablations with the variant's options) and PFO under the same loss
    scaling. W/o P2 is left out where the variant's step does not use C (shrinkage 1)."""
    opts = variant_options(variant)
    out = [("variant", variant, {})]
    if opts.get("shrinkage") != 1.0:
        out.append(("w/o P2", "gc-pfo-no-p2", opts))
    out.append(("w/o P3", "gc-pfo-no-p3", opts))
    scaling = {k: v for k, v in opts.items() if k == "loss_scaling"}
    out.append((f"PFO, loss_scaling={scaling.get('loss_scaling', 'raw')}", "pfo", scaling))
    return out


def reading_label(reading: tuple) -> str:
    c, s, g = reading
    return f"C from {c}, {'raw' if s == 'raw' else 'standardised'} losses, {'raw' if g == 'raw' else 'unit'} gradients"


def reading_hparams(algo: str, reading: tuple) -> dict:
    c, s, g = reading
    if algo == "pfo":  # PFO has no C: only the loss scaling applies
        return {"loss_scaling": s}
    return {"cov_from": c, "loss_scaling": s, "grad_norm": g}


LITERAL = {"cov_from": "resampled", "loss_scaling": "raw", "grad_norm": "raw"}


def _readings_seeds(scale: Scale) -> tuple:
    return tuple(scale.readings_seeds) if scale.readings_seeds is not None else tuple(scale.seeds)


def readings_cells(scale: Scale, task: str) -> list[Cell]:
    """GC-PFO, PFO and both ablations under every reading (``scales.READINGS``), on the
    readings' seeds; settings at their literal defaults are left out of the
    hyperparameters, so the literal reading's cells are the benchmark's."""
    base = {"particles": scale.particles, "sigma": scale.sigma}
    keep = scale.exploration_keep if task == scale.exploration_task else 0
    out = []
    for reading in READINGS:
        for algo in ABLATIONS:
            hp = {**base, **{k: v for k, v in reading_hparams(algo, reading).items() if LITERAL[k] != v}}
            k = keep if algo in ("gc-pfo", "pfo") and hp == base else 0
            out += [_run(scale, task, algo, hp, s, population=_pop(scale, task), keep=k)
                    for s in _readings_seeds(scale)]
    return _unique(out)


def init_cells(scale: Scale, tasks) -> list[Cell]:
    return [Cell("init", t, dict(scale.tasks[t]), extra={"designs": scale.init_designs}) for t in tasks]


def landscape_cells(scale: Scale, tasks) -> list[Cell]:
    from .. import tasks as tk

    out = []
    for t in tasks:
        n = scale.landscape_samples.get(t) or tk.make(t, **scale.tasks[t]).region_samples
        out.append(Cell("landscape", t, dict(scale.tasks[t]), population=_pop(scale, t),
                        extra={"regions": scale.landscape_regions, "samples": int(n), "particles": scale.particles,
                               "sigma": scale.sigma}))
    return out


def stage1(scale: Scale, parts, tasks) -> list[Cell]:
    cells = []
    if {"benchmark", "efficiency", "designs", "readings"} & set(parts):
        cells += init_cells(scale, tasks)
    if {"benchmark", "efficiency", "designs"} & set(parts):
        for t in tasks:
            cells += benchmark_cells(scale, t)
    if "exploration" in parts and scale.exploration_task in tasks:
        cells += benchmark_cells(scale, scale.exploration_task)
    if "ablation" in parts and scale.ablation_task in tasks:
        cells += ablation_cells(scale)
        cells += init_cells(scale, [scale.ablation_task])
    if "landscape" in parts:
        cells += landscape_cells(scale, tasks)
    if "readings" in parts:
        for t in scale.readings_tasks:
            if t in tasks:
                cells += benchmark_cells(scale, t)  # CMA-ES / GA's selection for the bounds cells
                cells += readings_cells(scale, t)
    return _unique(cells)


class Selection:
    """Each algorithm's best hyperparameters per task, by mean confirmed best loss
    over seeds (ties: the first in grid order). ``rows``: the benchmark records."""

    def __init__(self, rows: list[dict]):
        from .summarise import select_best

        self.best = select_best(rows)

    def get(self, task: str, algo: str):
        return self.best.get((task, algo))


def efficiency_cells(scale: Scale, tasks, sel: Selection) -> list[Cell]:
    """Each baseline at its best hyperparameters with the restart rule, up to ``M x B``
    (on ``scale.efficiency_tasks`` only, when set)."""
    out = []
    for t in tasks:
        if scale.efficiency_tasks is not None and t not in scale.efficiency_tasks:
            continue
        for algo in BASELINES:
            best = sel.get(t, algo)
            if best is None:
                continue
            out += [_run(scale, t, algo, best["hparams"], s, budget=scale.efficiency_factor * scale.budget[t],
                         population=best["population"], restarts=True, confirm_points=40)
                    for s in scale.efficiency_seeds]
    return out


def bounds_cells(scale: Scale, task: str, sel: Selection) -> list[Cell]:
    """CMA-ES and GA at their best hyperparameters, told the clipped or the unclipped samples."""
    out = []
    for algo in ("cma-es", "ga"):
        best = sel.get(task, algo)
        if best is None:
            continue
        for bounds in ("clip", "evaluate-clipped"):
            hp = {**best["hparams"], "bounds": bounds} if bounds != "clip" else dict(best["hparams"])
            out += [_run(scale, task, algo, hp, s, population=best["population"]) for s in _readings_seeds(scale)]
    return out


def timestep_cells(scale: Scale, tasks, sel: Selection) -> list[Cell]:
    """The time-step check (codescape, beyond the paper): every algorithm's confirmed best
    design of each seed at its selected setting, re-evaluated in float64 at each of
    ``scale.timestep_factors`` (a time step that many times smaller, the same span of time),
    on the tasks with a refinement (:func:`codescape.tasks.refinable`); and ``L_init`` there,
    from the designs of :func:`init_cells`, so that improvements and margins can be taken at
    each time step."""
    from .. import tasks as tk

    if not scale.timestep_factors:
        return []
    out = []
    factors = [int(f) for f in scale.timestep_factors]
    for t in (t for t in tasks if t in tk.refinable()):
        out.append(Cell("timestep", t, dict(scale.tasks[t]), extra={"init": scale.init_designs, "factors": factors}))
        keep = scale.exploration_keep if t == scale.exploration_task else 0
        for algo in ALGORITHMS:
            best = sel.get(t, algo)
            if best is None:
                continue
            for s in scale.seeds:
                src = _run(scale, t, algo, best["hparams"], s, population=best["population"], keep=keep)
                out.append(Cell("timestep", t, dict(scale.tasks[t]), seed=int(s),
                                extra={"design": f"cells/{src.id}/best.npz", "factors": factors}))
    return out


def stage2(scale: Scale, parts, tasks, sel: Selection) -> list[Cell]:
    cells = []
    if "benchmark" in parts:
        cells += timestep_cells(scale, tasks, sel)
    if "efficiency" in parts:
        cells += efficiency_cells(scale, tasks, sel)
    if "readings" in parts:
        for t in scale.readings_tasks:
            if t in tasks:
                cells += bounds_cells(scale, t, sel)
    return _unique(cells)


def stage3(scale: Scale, parts, tasks, best_designs: dict) -> list[Cell]:
    """Render each task's best confirmed design (``best_designs``: task -> best.npz path)."""
    if "designs" not in parts:
        return []
    return [Cell("render", t, dict(scale.tasks[t]), extra={"design": str(best_designs[t]), "frames": scale.render_frames})
            for t in tasks if t in best_designs]


def _unique(cells):
    seen, out = set(), []
    for c in cells:
        if c.id not in seen:
            seen.add(c.id)
            out.append(c)
    return out
