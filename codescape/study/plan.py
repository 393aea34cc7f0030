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

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from .. import optim
from .cells import Cell
from .checks import refined_cell, spread_cell, timestep_cell
from .convergence import convergence_cells
from .held_out import held_out_cells
from .scales import PARTS, READINGS, TASKS, Scale, in_order
from .tuning import (ALGORITHMS, BASELINES, VARIANTS, Selection, algorithms, benchmark, benchmark_cells, best_designs,
                     compared, extensions, grid, population_of, run_cell, selection, tuned_of)

__all__ = ["Selection", "stage1", "stage2", "stage3", "parse_only", "benchmark_tasks", "benchmark_cells",
           "benchmark", "extensions", "grid", "selection", "best_designs", "timestep_cells", "further_cells",
           "exploration_cells",
           "BASELINES", "VARIANTS", "ALGORITHMS", "ABLATIONS", "algorithms", "compared", "tuned_of", "stability_cells",
           "reported_cells", "selected_cells", "holding_designs", "HOLDS", "Part", "PLAN", "design_cells"]

#: the ablation part's algorithms: the paper's method and its ablations
ABLATIONS = tuple(optim.names("method", "ablation"))
#: the w/o P2 reading where the kept eigenvalues fall from P, not n (optim/ablations.py)
NO_P2_FROM_P = {"k_from": "particles"}
_pop, _run = population_of, run_cell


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


def exploration_cells(scale: Scale, finished: Mapping, best: dict) -> list[Cell]:
    """The runs whose kept designs (``explored.npz``) the t-SNE reads: on the exploration
    task, each algorithm at its selected setting (``best``: (task, algo) -> row, as
    :class:`Selection`'s ``best``), the study's first seed."""
    t = scale.exploration_task
    out = []
    for algo in algorithms(scale):
        b = best.get((t, algo))
        if b is not None:
            out += [c for c in benchmark(scale, t, finished) if c.algo == algo and c.hparams == b["hparams"]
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


def readings_seeds(scale: Scale) -> tuple:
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
                    for s in readings_seeds(scale)]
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


def efficiency_cells(scale: Scale, tasks, sel: Selection) -> list[Cell]:
    """Each baseline (and each algorithm added to the study, :func:`~.tuning.compared`) at its
    best hyperparameters with the restart rule, up to ``M x B`` (on ``scale.efficiency_tasks``
    only, when set)."""
    out = []
    for t in tasks:
        if scale.efficiency_tasks is not None and t not in scale.efficiency_tasks:
            continue
        for algo in compared(scale):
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
            out += [_run(scale, task, algo, hp, s, population=best["population"]) for s in readings_seeds(scale)]
    return out


def timestep_cells(scale: Scale, tasks, sel: Selection) -> list[Cell]:
    """The time-step check (codescape, beyond the paper): every algorithm's confirmed best
    design of each seed at its selected setting, re-evaluated in float64 at each of
    ``scale.timestep_factors`` (a time step that many times smaller, the same span of time),
    on the tasks of the check (:meth:`~.scales.Scale.timestep_checked`); and ``L_init`` there,
    from the designs of :func:`init_cells`, so that improvements and margins can be taken at
    each time step."""
    out = []
    factors = [int(f) for f in scale.timestep_factors]
    checked = scale.timestep_checked()
    for t in (t for t in tasks if t in checked):
        out.append(Cell("timestep", t, dict(scale.tasks[t]), extra={"init": scale.init_designs, "factors": factors}))
        out += [timestep_cell(scale, src) for src in selected_cells(scale, [t], sel)]
    return out


def further_cells(scale: Scale, tasks, sel: Selection) -> list[Cell]:
    """The time-step check's further factors (``scale.timestep_further``): every design of
    :func:`timestep_cells` but ``L_init``'s, at those factors, one cell each beside its check."""
    if not scale.timestep_further:
        return []
    checked = scale.timestep_checked()
    return [refined_cell(src, scale.timestep_further) for t in tasks if t in checked
            for src in selected_cells(scale, [t], sel)]


def selected_cells(scale: Scale, tasks, sel: Selection) -> list[Cell]:
    """Each algorithm's benchmark cells at its selected setting on each task, every seed."""
    out = []
    for t in tasks:
        keep = scale.exploration_keep if t == scale.exploration_task else 0
        for algo in algorithms(scale):
            best = sel.get(t, algo)
            if best is not None:
                out += [_run(scale, t, algo, best["hparams"], s, population=best["population"], keep=keep)
                        for s in scale.seeds]
    return out


def reported_cells(scale: Scale, parts, tasks, sel: Selection) -> list[Cell]:
    """The optimisation cells whose confirmed bests the report shows: each algorithm's selected
    setting on each task (every seed), and where ``parts`` hold them the ablation, the readings and
    the bounds."""
    return _unique(selected_cells(scale, tasks, sel) + [c for p in _parts(parts) for c in p.reported(scale, tasks, sel)])


def stability_cells(scale: Scale, parts, tasks, sel: Selection) -> list[Cell]:
    """The stability part (codescape, beyond the paper): every reported best design
    (:func:`reported_cells`) and ``scale.stability_k`` copies moved by ``scale.stability_eps``,
    each evaluated alone in float64; a cell of its own over the run's ``best.npz``, so that a
    committed store gains it without recomputing a run."""
    return [spread_cell(scale, c) for c in reported_cells(scale, parts, tasks, sel)]


#: a design's loss "holds" at the smallest time step when it moves by at most this share of itself
HOLDS = 0.02


def holding_designs(scale: Scale, parts, tasks, sel: Selection, finished: Mapping) -> dict:
    """task -> ``best.npz`` of the lowest confirmed loss among the selected settings' designs
    whose loss holds: at the smallest time step within :data:`HOLDS` of itself (on the tasks of the
    time-step check) and, where the plan measures its spread (the stability part), with a spread
    within :data:`codescape.tasks.stability.TOLERANCE` and no diverged copy."""
    from ..tasks.stability import TOLERANCE

    out = {}
    # the spread a design must hold to, where the plan measures it (the stability part measures every
    # reported design; the held-out part its own runs' designs only)
    measured = {c.extra["design"]: c.id for c in stage2(scale, parts, tasks, sel) if c.kind == "stability"}
    stepped = scale.timestep_checked()
    for t in tasks:
        checked = {c.extra["design"]: finished[c.id].result["losses"] for c in timestep_cells(scale, [t], sel)
                   if "design" in c.extra and c.id in finished}
        found = []
        for c in selected_cells(scale, [t], sel):
            path = c.best
            if c.id not in finished:
                continue
            L = finished[c.id].best_loss
            if t in stepped:
                f = checked.get(path)
                if f is None or not abs(f[str(int(scale.timestep_factors[-1]))] - L) <= HOLDS * abs(L):
                    continue
            if path in measured:
                r = finished[measured[path]].result if measured[path] in finished else None
                if r is None or r["diverged"] or not r["high"] - r["low"] <= TOLERANCE:
                    continue
            found.append((L, path))
        if found:
            out[t] = min(found)[1]
    return out


def design_cells(scale: Scale, tasks, best_designs: dict, holding: dict | None = None) -> list[Cell]:
    """Render each task's best confirmed design (``best_designs``: task -> best.npz path) and,
    where it is another one, its best design whose loss holds (``holding``, :func:`holding_designs`)."""
    out = []
    for t in tasks:
        for d in dict.fromkeys(x for x in ((best_designs or {}).get(t), (holding or {}).get(t)) if x):
            out.append(Cell("render", t, dict(scale.tasks[t]), extra={"design": str(d), "frames": scale.render_frames}))
    return out


def _none(*args) -> list:
    return []


@dataclass(frozen=True)
class Part:
    """What one part of the study runs, as the plan sees it: the tasks whose benchmark grid it
    runs (``grids``: ``(scale, tasks)``; the grid's extensions past an edge come with it), its own
    cells of stage 1 (``stage1``: ``(scale, tasks)``), of stage 2, which need the benchmark's
    selection (``stage2``: ``(scale, parts, tasks, selection)``), and of stage 3, which need the
    best designs (``stage3``: ``(scale, tasks, best, holding)``); ``reported``: ``(scale, tasks,
    selection)``, its runs whose bests the report shows beside the selected settings'. The summary and the documents
    declare their own column for each part."""

    name: str
    grids: Callable = _none
    reported: Callable = _none
    stage1: Callable = _none
    stage2: Callable = _none
    stage3: Callable = _none


def _all(sc: Scale, tasks) -> list:
    return list(tasks)


def _readings_tasks(sc: Scale, tasks) -> list:
    return [t for t in sc.readings_tasks if t in tasks]


#: the study's parts as the plan runs them, in the order of :data:`~.scales.PARTS`
PLAN = {p.name: p for p in (
    Part("benchmark", grids=_all, stage1=init_cells,
         stage2=lambda sc, parts, tasks, sel: timestep_cells(sc, tasks, sel) + further_cells(sc, tasks, sel)),
    Part("efficiency", grids=_all, stage1=init_cells,
         stage2=lambda sc, parts, tasks, sel: efficiency_cells(sc, tasks, sel)),
    Part("exploration", grids=lambda sc, tasks: [sc.exploration_task] if sc.exploration_task in tasks else []),
    Part("ablation", reported=lambda sc, tasks, sel: ablation_cells(sc) if sc.ablation_task in tasks else [],
         stage1=lambda sc, tasks: (ablation_cells(sc) + init_cells(sc, [sc.ablation_task])
                                               if sc.ablation_task in tasks else [])),
    Part("landscape", stage1=landscape_cells),
    Part("readings", grids=_readings_tasks,  # CMA-ES / GA's selection for the bounds cells
         reported=lambda sc, tasks, sel: [c for t in _readings_tasks(sc, tasks)
                                          for c in readings_cells(sc, t) + bounds_cells(sc, t, sel)],
         stage1=lambda sc, tasks: init_cells(sc, tasks) + [c for t in _readings_tasks(sc, tasks)
                                                            for c in benchmark_cells(sc, t) + readings_cells(sc, t)],
         stage2=lambda sc, parts, tasks, sel: [c for t in _readings_tasks(sc, tasks) for c in bounds_cells(sc, t, sel)]),
    Part("designs", grids=_all, stage1=init_cells, stage3=design_cells),
    Part("stability", stage2=lambda sc, parts, tasks, sel: stability_cells(sc, parts, tasks, sel)),
    Part("held-out", grids=_all, stage1=init_cells, stage2=lambda sc, parts, tasks, sel: held_out_cells(sc, tasks, sel)),
    Part("convergence", grids=_all, stage1=init_cells,
         stage2=lambda sc, parts, tasks, sel: convergence_cells(sc, tasks, sel)),
)}
assert tuple(PLAN) == PARTS, "every part of scales.PARTS is planned, in its order"


def _parts(parts) -> list[Part]:
    return [PLAN[p] for p in in_order(parts)]


def stage1(scale: Scale, parts, tasks) -> list[Cell]:
    """Stage 1, which needs nothing: each part's own cells and the benchmark grids it runs."""
    return _unique([c for p in _parts(parts) for c in
                    p.stage1(scale, tasks) + [c for t in p.grids(scale, tasks) for c in benchmark_cells(scale, t)]])


def stage2(scale: Scale, parts, tasks, sel: Selection) -> list[Cell]:
    """Stage 2, which needs the benchmark's selection ``sel``."""
    return _unique([c for p in _parts(parts) for c in p.stage2(scale, parts, tasks, sel)])


def stage3(scale: Scale, parts, tasks, best_designs: dict, holding: dict | None = None) -> list[Cell]:
    """Stage 3, which needs each task's best designs (:func:`best_designs`, :func:`holding_designs`)."""
    return _unique([c for p in _parts(parts) for c in p.stage3(scale, tasks, best_designs, holding)])


def benchmark_tasks(sc: Scale, parts, tasks) -> list[str]:
    """The tasks whose benchmark grid stage 1 runs (so whose grid may be extended)."""
    return list(dict.fromkeys(t for p in _parts(parts) for t in p.grids(sc, tasks)))


def _unique(cells):
    seen, out = set(), []
    for c in cells:
        if c.id not in seen:
            seen.add(c.id)
            out.append(c)
    return out
