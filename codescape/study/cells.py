"""Cells: the study's unit of work, one job that writes its own run directory.

A :class:`Cell` is plain data (it pickles, so an executor may run it anywhere).
Its :attr:`~Cell.id` is derived from what it computes, not from the part that
asked for it, so a run shared by two parts (GC-PFO on the ablation task is also
a benchmark run) is computed once. :func:`execute` runs a cell into
``root/cells/<id>/`` and writes ``cell.json`` (atomically) last: a directory
with ``cell.json`` is finished and is skipped by a rerun; one without it is
resumed from its checkpoint.

Kinds:

* ``optimize``: one :func:`~codescape.optimize` run (confirmed best, history,
  and with ``keep`` a deterministic subsample of the designs it evaluated, for
  the t-SNE);
* ``init``: ``L_init``, the mean float64 loss of designs drawn from the
  distribution every algorithm starts from (uniform in ``[-0.5, 0.5]^n``);
* ``landscape``: :func:`~codescape.analysis.sample_regions`;
* ``render``: a design as a GIF and a still;
* ``timestep``: a design's float64 loss at its task's time step and at smaller ones
  (:func:`codescape.tasks.refined`);
* ``stability``: a design's float64 loss with its spread under moves the size of rounding
  (:func:`codescape.tasks.stability`).

Modules beside this one add the kinds with :func:`register_kind` (:mod:`.jobs` the six above,
:mod:`.packing` ``pack``); this module knows none of them.
"""

from __future__ import annotations

import hashlib
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .. import io as cio
from ..runs import RunDir, normalise

__all__ = ["Cell", "Kind", "register_kind", "kinds", "execute", "load", "is_done", "cell_dir", "cell_file", "cell_of",
           "cell_seconds", "inputs", "requires", "finishes"]


@dataclass(frozen=True)
class Kind:
    """What a kind of cell does: ``run(cell, directory, root) -> result`` and, optionally, its own
    ``id(cell) -> str``, ``cost(cell) -> float`` (else the defaults of :class:`Cell`) and
    ``members(cell) -> list[Cell]``, the cells it finishes in its stead (a pack's runs)."""

    run: Callable
    id: Callable | None = None
    cost: Callable | None = None
    members: Callable | None = None


_KINDS: dict[str, Kind] = {}


def register_kind(name: str, run: Callable, id: Callable | None = None, cost: Callable | None = None,
                  members: Callable | None = None) -> None:
    """Make ``name`` a kind of cell (a module beside this one adds its kind this way: ``packing``)."""
    _KINDS[name] = Kind(run, id, cost, members)


def kinds() -> tuple[str, ...]:
    """The registered kinds of cell."""
    return tuple(_KINDS)


def _hp_text(hp: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in sorted(hp.items())) or "default"


@dataclass(frozen=True)
class Cell:
    """One job of the study.

    Attributes:
      kind: one of :func:`kinds`.
      task: task name; ``task_config`` its overrides (the scale's).
      algo, hparams, seed, budget, population, restarts: the run (``optimize``).
      keep: designs kept per iteration for the exploration figure (0: none).
      confirm_points: confirmation points of the run.
      extra: kind-specific settings (``optimize``: ``refined``, the factor its task's time step
        is smaller than the scale's, where it is; ``landscape``: regions, samples;
        ``init``: designs; ``render``: the design's source cell and frames;
        ``timestep``: the design's source cell, or ``init`` (the number of initial
        designs), and the refinement factors).
    """

    kind: str
    task: str
    task_config: dict = field(default_factory=dict)
    algo: str = ""
    hparams: dict = field(default_factory=dict)
    seed: int = 0
    budget: int = 0
    population: int | None = None
    restarts: bool = False
    keep: int = 0
    confirm_points: int = 12
    extra: dict = field(default_factory=dict)

    @property
    def id(self) -> str:
        """``<task>/<kind or algo>/<settings>/seed<k>``, a relative path."""
        own = _KINDS.get(self.kind)
        if own is not None and own.id is not None:
            return own.id(self)
        if self.kind == "optimize":
            parts = [self.algo.replace(":", "."), _hp_text(self.hparams), f"pop{self.population}-B{self.budget}"
                     + ("-restarts" if self.restarts else "") + (f"-keep{self.keep}" if self.keep else "")
                     + (f"-cp{self.confirm_points}" if self.confirm_points != 12 else "")
                     + (f"-{_hp_text(self.extra)}" if self.extra else "")]
        else:
            extra = {k: v for k, v in self.extra.items() if k != "design"}
            if "design" in self.extra:  # the rendered design's source, short
                extra["of"] = hashlib.sha1(str(self.extra["design"]).encode()).hexdigest()[:10]
            parts = [self.kind, _hp_text(extra)]
        return "/".join([self.task, *parts, f"seed{self.seed}"]).replace(" ", "")

    @property
    def best(self) -> str:
        """Its best design's file, ``best.npz``, relative to the study root (:func:`cell_file`)."""
        return cell_file(self.id, "best.npz")

    def spec(self) -> dict:
        return normalise(asdict(self))

    def cost(self) -> float:
        """A relative cost estimate (for the ETA): evaluations x horizon x (3 with gradients)."""
        from .. import optim

        steps = float(self.task_config.get("steps", 2048)) * float(self.task_config.get("n_envs", 1))
        if self.kind == "optimize":
            grad = 3.0 if optim.make(self.algo).uses_grad else 1.0
            return self.budget * steps * grad
        if self.kind == "landscape":
            return 3.0 * self.extra["regions"] * self.extra["samples"] * steps
        own = _KINDS.get(self.kind)
        if own is not None and own.cost is not None:
            return own.cost(self)
        return 20.0 * steps


def cell_dir(root, cell: Cell) -> Path:
    return Path(root) / cell_file(cell.id, "")


def cell_file(cell_id: str, name: str) -> str:
    """File ``name`` of the cell ``cell_id``, relative to the study root: ``cells/<id>/<name>``."""
    return f"cells/{cell_id}/{name}"


def cell_of(path: str) -> str:
    """The id of the cell whose file ``path`` is (relative to the study root, as :func:`cell_file` gives it)."""
    return str(path).removeprefix("cells/").rsplit("/", 1)[0]


def inputs(cell: Cell) -> list[str]:
    """Files of *other* cells that ``cell`` reads, relative to the study root (a
    ``render`` or ``timestep`` cell reads its source cell's ``best.npz``): an executor whose workers
    do not share the study directory must send them along."""
    return [str(cell.extra["design"])] if cell.kind in ("render", "timestep", "stability") and "design" in cell.extra else []


def requires(cell: Cell) -> dict[str, str]:
    """The cells ``cell`` reads from: ``{file: cell id}`` for each of its :func:`inputs`
    (``cells/<id>/<file>``). Each must be finished before ``cell`` starts (:mod:`.schedule`)."""
    out = {}
    for rel in inputs(cell):
        parts = Path(rel).parts
        if len(parts) < 3 or parts[0] != "cells":
            raise ValueError(f"cell {cell.id} reads {rel!r}, which is not a file of another cell (cells/<id>/<file>)")
        out[rel] = cell_of(rel)
    return out


def finishes(cell: Cell) -> list[Cell]:
    """The cells that are finished when ``cell`` is: its kind's ``members`` (a pack's runs), else itself."""
    own = _KINDS.get(cell.kind)
    return list(own.members(cell)) if own is not None and own.members is not None else [cell]


def is_done(root, cell: Cell) -> bool:
    return (cell_dir(root, cell) / "cell.json").exists()


def load(root, cell: Cell) -> dict:
    """The finished cell's ``cell.json``."""
    return cio.load_json(cell_dir(root, cell) / "cell.json")


def execute(root, cell: Cell) -> dict:
    """Run ``cell`` into its directory (resuming a partial one) unless it is finished.

    Returns the cell's record: ``{"id", "spec", "status", "result", "seconds"}``; ``seconds``
    includes the search time a resumed run had spent before it was interrupted.
    An exception propagates (the runner decides about retries); nothing is
    marked finished unless the cell completed.
    """
    if cell.kind not in _KINDS:
        raise ValueError(f"unknown cell kind {cell.kind!r}; choose one of {', '.join(_KINDS)}")
    d = cell_dir(root, cell)
    if is_done(root, cell):
        return load(root, cell)
    d.mkdir(parents=True, exist_ok=True)
    before = _resumed_seconds(d) if cell.kind == "optimize" else 0.0
    t0 = time.perf_counter()
    result = _KINDS[cell.kind].run(cell, d, Path(root))
    rec = {"id": cell.id, "spec": cell.spec(), "status": "done", "result": result,
           "seconds": time.perf_counter() - t0 + before, "versions": cio.versions()}
    if before:
        rec["resumed_seconds"] = before
    cio.save_json(d / "cell.json", rec)
    return normalise(rec)  # as a rerun will read it back


def _resumed_seconds(d: Path) -> float:
    """The time an interrupted run spent up to its checkpoint (the last wall time of the history it
    resumes from; it includes the confirmations before that row), which the clock of the process
    that finishes the cell does not see."""
    meta = RunDir(d).checkpoint_meta()
    h = meta.get("history") if meta else None
    return float(h[-1]["wall_time"]) if h else 0.0


def cell_seconds(rec: dict) -> float:
    """A finished cell's compute seconds: its record's, and for an optimisation at least its search
    time (the run's wall time over all its invocations), which also covers the records written
    before ``seconds`` counted the time a resumed run had spent before its interruption."""
    r = rec.get("result") or {}
    return max(float(rec["seconds"]), float(r.get("search_seconds", 0.0)))


def failure_record(cell: Cell, error: BaseException, attempts: int, traceback_text: str | None = None) -> dict:
    """What a failed cell leaves for the report (``traceback_text``: a remote traceback)."""
    tb = traceback_text or "".join(traceback.format_exception(type(error), error, error.__traceback__))
    return {"id": cell.id, "spec": cell.spec(), "status": "failed", "attempts": int(attempts),
            "error": f"{type(error).__name__}: {error}".splitlines()[0], "traceback": tb}
