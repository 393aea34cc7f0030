"""A study's results: its directory (or a committed store) read once into plain typed rows.

:func:`load` reads ``study.json``, ``failed.json`` and every finished cell's ``cell.json``
into a :class:`Results`: one :class:`CellResult` per finished cell. Every later stage (the
summary, the documents) takes this object, never a path; the arrays a cell wrote (its
history, its designs, a landscape's regions) are reached through the paths its row holds.

A :class:`Results` is also a mapping ``cell id -> CellResult``, the form in which the plan
(:mod:`.plan`, :mod:`.tuning`) takes what has finished; :class:`OnDisk` is the same mapping
read while a study runs, so that the report and the runner walk the same plan.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from .. import io as cio
from .cells import cell_seconds
from .scales import Scale, from_record

__all__ = ["CellResult", "Results", "OnDisk", "load"]


@dataclass(frozen=True)
class CellResult:
    """One finished cell: what it computed (its spec), what it found, what it cost.

    Attributes:
      id: the cell's id (its directory under ``cells/``).
      kind, task, task_config, algo, hparams, population, seed, budget, restarts, keep,
        confirm_points, extra: the cell's spec (:class:`~.cells.Cell`).
      result: the kind's result (an optimisation: ``best_loss`` confirmed in float64,
        ``found_best_loss`` as found, ``curve``, ...).
      seconds: compute seconds (:func:`~.cells.cell_seconds`).
      versions: what computed it (versions, commit, machine).
      dir: the cell's directory, where its arrays are.
      record: ``cell.json`` as stored.
    """

    id: str
    kind: str
    task: str
    task_config: dict
    algo: str
    hparams: dict
    population: int | None
    seed: int
    budget: int
    restarts: bool
    keep: int
    confirm_points: int
    extra: dict
    result: dict
    seconds: float
    versions: dict
    dir: Path
    record: dict = field(repr=False)

    @classmethod
    def of(cls, record: dict, directory: Path) -> CellResult:
        s = record["spec"]
        return cls(record["id"], s["kind"], s["task"], s.get("task_config", {}), s.get("algo", ""),
                   s.get("hparams", {}), s.get("population"), int(s.get("seed", 0)), int(s.get("budget", 0)),
                   bool(s.get("restarts", False)), int(s.get("keep", 0)), int(s.get("confirm_points", 12)),
                   s.get("extra", {}), record.get("result") or {}, cell_seconds(record), record.get("versions", {}),
                   Path(directory), record)

    @property
    def best_loss(self) -> float:
        return float(self.result["best_loss"])

    @property
    def found_best_loss(self) -> float:
        return float(self.result["found_best_loss"])

    @property
    def curve(self) -> list:
        return self.result["curve"]

    def table(self, name: str = "history.csv") -> list[dict]:
        """One of the cell's tables (an empty list where it has none)."""
        f = self.dir / name
        return cio.read_table(f) if f.exists() else []

    def arrays(self, name: str) -> dict | None:
        """One of the cell's ``.npz`` files (None where it has none)."""
        f = self.dir / name
        return cio.load_npz(f) if f.exists() else None


class Results(Mapping):
    """Every finished cell of a study, with the study's record.

    Attributes:
      root: the directory read.
      study: ``study.json``.
      scale: the recorded :class:`~.scales.Scale`.
      parts, tasks: the parts and tasks the study ran.
      failed: ``failed.json`` (cell id -> failure record).
      rows: cell id -> :class:`CellResult`.
    """

    def __init__(self, root: Path, study: dict, failed: dict, rows: dict[str, CellResult]):
        self.root = Path(root)
        self.study = study
        self.scale: Scale = from_record(study["scale"])
        self.parts = tuple(study["only"]["parts"])
        self.tasks = tuple(study["only"]["tasks"])
        self.failed = failed
        self.rows = rows

    def __getitem__(self, cell_id: str) -> CellResult:
        return self.rows[cell_id]

    def __contains__(self, cell_id) -> bool:
        return cell_id in self.rows

    def __iter__(self):
        return iter(self.rows)

    def __len__(self) -> int:
        return len(self.rows)

    def row(self, cell_id: str) -> CellResult:
        return self.rows[cell_id]

    def of(self, cells) -> list[CellResult]:
        """The rows of those of ``cells`` that have finished, in their order."""
        return [self.rows[c.id] for c in cells if c.id in self.rows]


class OnDisk(Mapping):
    """The finished cells of the study directory ``root`` as a mapping ``cell id -> CellResult``
    (its ``cell.json``), read when asked, so that it sees cells as they finish: the form in which
    the plan (:mod:`.plan`) takes what has finished, as it takes :class:`Results`."""

    def __init__(self, root):
        self.root = Path(root)

    def __getitem__(self, cell_id: str) -> CellResult:
        f = self.root / "cells" / cell_id / "cell.json"
        if not f.exists():
            raise KeyError(cell_id)
        return CellResult.of(cio.load_json(f), f.parent)

    def __contains__(self, cell_id) -> bool:
        return (self.root / "cells" / str(cell_id) / "cell.json").exists()

    def __iter__(self):
        base = self.root / "cells"
        return (str(f.parent.relative_to(base)) for f in sorted(base.rglob("cell.json")))

    def __len__(self) -> int:
        return sum(1 for _ in self)


def load(root) -> Results:
    """Read the study directory ``root`` (``study.json``, ``failed.json``, ``cells/**/cell.json``)."""
    root = Path(root)
    if not (root / "study.json").exists():
        raise FileNotFoundError(f"{root} holds no study (no study.json); run codescape reproduce --out {root}")
    study = cio.load_json(root / "study.json")
    failed = cio.load_json(root / "failed.json") if (root / "failed.json").exists() else {}
    rows = {}
    base = root / "cells"
    for f in sorted(base.rglob("cell.json")) if base.exists() else ():
        rec = cio.load_json(f)
        rows[rec["id"]] = CellResult.of(rec, f.parent)
    return Results(root, study, failed, rows)
