"""What every section of the summary starts from, built once from the results."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .. import plan as pl
from ... import io as cio
from ..jobs import make_task
from ..results import CellResult, Results
from ..scales import Scale
from ..studyplan import StudyPlan
from ..tuning import Selection

__all__ = ["Context", "References", "context", "committed", "COMPARE"]

#: scale -> the scale whose committed results (``docs/results/<name>/summary.json``) its report compares with
COMPARE = {"paper-locomotion": "laptop", "paper": "laptop"}


@dataclass(frozen=True)
class References:
    """Committed results a report compares with: another scale's ``summary.json``
    (``other``: its scale's name, ``other_path``: where it was read). None where there is none."""

    other: str | None = None
    other_summary: dict | None = None
    other_path: str | None = None


@dataclass
class Context:
    """The results and the study's plan over them (:class:`~..studyplan.StudyPlan`, walked
    once), with what every section reads of the plan: each task's benchmark cells (extensions
    included), the selection over them, ``L_init`` per task and the cells per part."""

    results: Results
    references: References
    study: StudyPlan
    sc: Scale
    parts: tuple
    tasks: tuple
    init: dict = field(default_factory=dict)         # task -> the init cell's result

    @property
    def bench(self) -> dict:
        """task -> benchmark cells (grid and extensions)."""
        return self.study.bench

    @property
    def selection(self) -> Selection:
        return self.study.selection

    @property
    def sel(self) -> dict:
        """(task, algo) -> selected configuration."""
        return self.study.selection.best

    @property
    def plan(self) -> dict:
        """part -> planned cells."""
        return self.study.planned

    @property
    def best(self) -> dict:
        """task -> best.npz of its best design."""
        return self.study.best

    @property
    def holding(self) -> dict:
        """task -> best.npz of its best design whose loss holds."""
        return self.study.holding

    def of(self, cells) -> list[CellResult]:
        return self.results.of(cells)

    def config_rows(self, task: str, algo: str, best: dict) -> list[CellResult]:
        """Benchmark rows of ``algo`` at its selected configuration ``best``."""
        return self.of([c for c in self.bench[task] if c.algo == algo and c.hparams == best["hparams"]
                        and c.population == best["population"]])

    def population(self, task: str) -> int:
        """GC-PFO's candidates per iteration on ``task`` (the task's default if the scale sets none)."""
        return int(self.sc.population.get(task) or make_task(task, self.sc.tasks[task]).info.population)

    def dim(self, task: str) -> int:
        return int(make_task(task, self.sc.tasks[task]).dim)


def context(results: Results, references: References) -> Context:
    sc, tasks = results.scale, results.tasks
    ctx = Context(results, references, StudyPlan(sc, results.parts, tasks, results), sc, results.parts, tasks)
    ctx.init = {c.task: results.row(c.id).result for c in pl.init_cells(sc, tasks) if c.id in results}
    return ctx


def _committed(*parts: str) -> Path | None:
    """``docs/results/<parts>`` of the checkout in use (the working directory's, else the package's), if it exists."""
    return next((f for base in (Path.cwd(), Path(__file__).resolve().parents[3])
                 if (f := base.joinpath("docs", "results", *parts)).exists()), None)


def committed(scale_name: str) -> References:
    """The committed results a study at ``scale_name`` is compared with (:data:`COMPARE`)."""
    other = COMPARE.get(scale_name)
    f = _committed(other, "summary.json") if other else None
    if f is None:
        return References()
    return References(other, cio.load_json(f), str(f.relative_to(f.parents[3])))
