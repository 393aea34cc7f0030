"""The benchmark grid and its tuning: the grid per task, its extensions past an edge, and the
selection of each algorithm's setting, all as functions of the scale and of what has finished.

``finished`` is a mapping ``cell id -> CellResult`` (:class:`~.results.CellResult`):
:class:`~.results.OnDisk` while the study runs, :class:`~.results.Results` when it is
reported. The runner's stage 2 and 3 and the summary take their selection from the one function here, :func:`selection`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from .. import optim
from . import definitions as sm
from .cells import Cell
from .scales import Scale

__all__ = ["BASELINES", "VARIANTS", "ALGORITHMS", "grid", "benchmark_cells", "extensions", "benchmark",
           "benchmark_rows", "Selection", "selection", "best_designs", "run_cell", "population_of", "algorithms",
           "tuned_of", "compared", "check_added", "along"]

#: the paper's state-of-the-art baselines (GC-PFO's margin is over the best of these): the role ``"baseline"``
BASELINES = tuple(optim.names("baseline"))
#: codescape's own GC-PFO variants that every study benchmarks beside the paper's algorithms
VARIANTS = tuple(optim.names("variant", in_study=True))
#: every study's algorithms (each class's ``in_study``), in their order; a study adds more
#: (``Scale.algorithms``, ``--algorithm``)
ALGORITHMS = tuple(optim.names(in_study=True))


def algorithms(scale: Scale) -> tuple[str, ...]:
    """The study's algorithms: the paper's, codescape's variants and those added to it."""
    return (*ALGORITHMS, *scale.algorithms)


def compared(scale: Scale) -> tuple[str, ...]:
    """The algorithms compared with GC-PFO at their selected setting beyond the benchmark
    (sample efficiency): the paper's baselines and the algorithms added to the study."""
    return (*BASELINES, *scale.algorithms)


def tuned_of(algo: str) -> str | None:
    """The hyperparameter whose grid the study extends past an edge (the algorithm declares it)."""
    return optim.resolve(algo).tuned


def check_added(scale: Scale, added) -> tuple[str, ...]:
    """The algorithms ``added`` to a study at ``scale`` (beside those it has), checked: each
    resolves to an algorithm, is not one of the study's own, and has a non-empty grid on every task."""
    out = list(scale.algorithms)
    for name in added:
        optim.resolve(name)  # a clear error: unknown name, a path that does not import, no such class, no interface
        if name in ALGORITHMS:
            raise ValueError(f"--algorithm {name}: it is one of the study's own algorithms ({', '.join(ALGORITHMS)})")
        if name in out:
            continue  # already added: this run resumes it
        grids = {t: optim.resolve(name).study_grid(scale, t) for t in scale.tasks}
        empty = [t for t, grid in grids.items() if not grid]
        if empty:
            raise ValueError(f"--algorithm {name}: its study grid is empty on {', '.join(empty)} (study_grid / tuning, "
                             "docs/your-algorithm.md)")
        for t, grid in grids.items():  # every setting of its grid builds, before any cell runs
            for hp, pop in grid:
                try:
                    optim.check_algorithm(name, {**hp, **({"population": pop} if pop is not None else {})})
                except ValueError as e:
                    raise ValueError(f"--algorithm {name}: its study grid on {t} sets {hp}: {e}") from None
        out.append(name)
    return tuple(out)


def population_of(scale: Scale, task: str):
    """The scale's population on ``task`` (None: the task's default)."""
    return scale.population.get(task)


def run_cell(scale, task, algo, hp, seed, budget=None, population=None, **kw) -> Cell:
    """An optimisation cell on ``task`` at the scale's task settings (budget: the benchmark's)."""
    return Cell("optimize", task, dict(scale.tasks[task]), algo, dict(hp), int(seed),
                int(budget or scale.budget[task]), population, **kw)


def _keep(scale: Scale, task: str) -> int:
    return scale.exploration_keep if task == scale.exploration_task else 0


def grid(scale: Scale, task: str) -> list[tuple[str, dict, int | None]]:
    """``(algo, hyperparameters, population)`` of the benchmark on ``task``: every algorithm of the
    study (:func:`algorithms`) at each setting it declares (``Algorithm.study_grid``). The paper's:
    GC-PFO and PFO with P particles per region and sigma; SGD (momentum 0.9) and Adam over the
    learning rates; CMA-ES and GA over sigma x two populations; codescape's variants
    (``VARIANTS``) with GC-PFO's settings."""
    return [(a, hp, p) for a in algorithms(scale) for hp, p in optim.resolve(a).study_grid(scale, task)]


def benchmark_cells(scale: Scale, task: str) -> list[Cell]:
    """The grid's cells on ``task``, every seed (on the exploration task they keep designs)."""
    return [run_cell(scale, task, a, hp, s, population=p, keep=_keep(scale, task))
            for a, hp, p in grid(scale, task) for s in scale.seeds]


def _grid_value(v: float) -> float:
    return float(f"{v:.6g}")


def extensions(scale: Scale, task: str, rows: list[dict], cells: list[Cell]) -> list[Cell]:
    """The next wave of grid extensions: for each baseline whose selected value of its tuned
    hyperparameter (``Algorithm.tuned``) is the smallest or the largest of those run at its selected
    population, the next value beyond it with the grid's spacing there (the ratio of the two
    outermost values: the grids are geometric), every seed; at most
    ``scale.grid_extensions`` values beyond each end of the scale's grid."""
    best = sm.select_best([r for r in rows if r["task"] == task])
    tuned = {a: k for a in algorithms(scale) if (k := tuned_of(a)) is not None}
    base = {a: sorted({float(c.hparams[k]) for c in benchmark_cells(scale, task) if c.algo == a and k in c.hparams})
            for a, k in tuned.items()}
    out = []
    for algo, key in tuned.items():
        b = best.get((task, algo))
        if b is None or key not in b["hparams"] or len(base[algo]) < 2 or not math.isfinite(b["mean"]):
            continue
        ran = sorted({float(c.hparams[key]) for c in along(cells, algo, key, b)})
        v, lo, hi = float(b["hparams"][key]), ran[0], ran[-1]
        g = base[algo]
        if v == lo and sum(x < g[0] for x in ran) < scale.grid_extensions:
            new = _grid_value(lo * g[0] / g[1])
        elif v == hi and sum(x > g[-1] for x in ran) < scale.grid_extensions:
            new = _grid_value(hi * g[-1] / g[-2])
        else:
            continue
        out += [run_cell(scale, task, algo, {**b["hparams"], key: new}, s, population=b["population"],
                         keep=_keep(scale, task)) for s in scale.seeds]
    return out


def along(cells, algo: str, key: str, best: dict) -> list[Cell]:
    """The cells of ``algo`` on the line through its selected setting ``best`` along ``key``: its
    population, its other hyperparameters, any value of ``key``."""
    others = {k: v for k, v in best["hparams"].items() if k != key}
    return [c for c in cells if c.algo == algo and c.population == best["population"] and key in c.hparams
            and set(c.hparams) == set(best["hparams"]) and all(c.hparams[k] == v for k, v in others.items())]


def benchmark(scale: Scale, task: str, finished: Mapping | None = None) -> list[Cell]:
    """The benchmark's cells on ``task``: the grid (:func:`benchmark_cells`) and, once they
    have finished (``finished``: cell id -> CellResult), its extensions past an edge, wave by
    wave (:func:`extensions`), up to the first wave not yet finished."""
    cells = benchmark_cells(scale, task)
    if finished is None:
        return cells
    while all(c.id in finished for c in cells):
        rows = benchmark_rows([finished[c.id] for c in cells])
        new = extensions(scale, task, rows, cells)
        if not new:
            break
        cells = cells + new
    return cells


def benchmark_rows(results) -> list[dict]:
    """Flat rows (task, algo, hparams, population, seed, best_loss, id) of finished optimisation
    cells (:class:`~.results.CellResult`)."""
    return [{"task": r.task, "algo": r.algo, "hparams": r.hparams, "population": r.population, "seed": r.seed,
             "best_loss": r.best_loss, "id": r.id} for r in results if r.kind == "optimize"]


class Selection:
    """Each algorithm's best hyperparameters per task, by mean confirmed best loss
    over seeds (ties: the first in grid order). ``rows``: the benchmark records."""

    def __init__(self, rows: list[dict]):
        self.best = sm.select_best(rows)

    def get(self, task: str, algo: str):
        return self.best.get((task, algo))


def selection(scale: Scale, tasks, finished: Mapping, bench: dict | None = None) -> Selection:
    """Each algorithm's selected setting per task over every finished cell of its benchmark,
    the grid's extensions included (however many runs they took); ``bench`` (task -> its
    benchmark's cells, :func:`benchmark`) where the caller has them already."""
    bench = bench if bench is not None else {t: benchmark(scale, t, finished) for t in tasks}
    return Selection(benchmark_rows([finished[c.id] for t in tasks for c in bench[t] if c.id in finished]))


def best_designs(scale: Scale, tasks, finished: Mapping, bench: dict | None = None) -> dict:
    """task -> ``best.npz`` of the lowest confirmed loss among its finished benchmark cells
    (``bench`` as in :func:`selection`)."""
    bench = bench if bench is not None else {t: benchmark(scale, t, finished) for t in tasks}
    out = {}
    for t in tasks:
        best = None
        for c in bench[t]:
            if c.id not in finished:
                continue
            L = finished[c.id].best_loss
            if best is None or L < best[0]:
                best = (L, c.best)
        if best is not None:
            out[t] = best[1]
    return out
