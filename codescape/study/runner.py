"""Run the study: stages of cells through an executor, skipping finished cells.

:func:`run_study` writes ``DIR/study.json`` (the scale, the selection of parts
and tasks, versions), runs the three stages of :mod:`.plan` into
``DIR/cells/``, records failed cells in ``DIR/failed.json``, and finally writes
``DIR/report.html`` (:mod:`.report`). A rerun with the same ``DIR`` skips every
finished cell and resumes a partial one from its checkpoint, so a killed study
finishes with the same results as one run straight through.

Executors run a list of cells and yield each one's record as it finishes; the
default, :class:`InProcess`, runs them one after another in this process.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from pathlib import Path

from .. import io as cio
from ..runs import normalise
from . import packing
from . import plan as pl
from . import store
from .cells import Cell, execute, failure_record, finishes, is_done, load, requires
from .results import OnDisk
from .schedule import InputFailed, Waits
from .studyplan import StudyPlan
from . import tuning
from .scales import Scale, from_record, scale as get_scale

__all__ = ["run_study", "InProcess", "Progress"]


class Progress:
    """``cells done / running / left`` and an ETA on stderr, each time a cell starts or ends
    (``running``: submitted and not finished; an executor may queue more than it runs at once).

    The ETA divides each cell's remaining cost (:meth:`Cell.cost`) by the rate
    measured on the finished cells of its task and kind (seconds per cost unit
    differ by an order of magnitude between the locomotion and the manipulation
    physics, and between a run and an ``L_init`` estimate, which is mostly
    compiling), falling back to its task's rate over the optimisation runs, then
    to the rate over all runs; until a run has finished there is no ETA. The rates come from
    the cells' own compute seconds (their records), and the ETA divides the remaining compute
    by ``slots``, the cells the executor runs at once.
    """

    def __init__(self, enabled: bool, slots: int = 1):
        self.enabled = enabled
        self.slots = int(slots)
        self.t0 = time.perf_counter()
        self.cost = {}  # (task, kind) -> (cost done, seconds)

    def done(self, cell: Cell, seconds: float):
        key = (cell.task, "optimize" if cell.kind == "pack" else cell.kind)
        c, s = self.cost.get(key, (0.0, 0.0))
        self.cost[key] = (c + cell.cost(), s + seconds)

    def _rate(self, keys) -> float | None:
        c = sum(self.cost[k][0] for k in keys)
        return sum(self.cost[k][1] for k in keys) / c if c > 0 else None

    def eta(self, todo: list[Cell]) -> float | None:
        runs = [k for k in self.cost if k[1] == "optimize"]
        overall = self._rate(runs)
        if overall is None:
            return None
        out = 0.0
        for cell in todo:
            kind = "optimize" if cell.kind == "pack" else cell.kind
            rate = (self._rate([k for k in self.cost if k == (cell.task, kind)])
                    or self._rate([k for k in runs if k[0] == cell.task]) or overall)
            out += cell.cost() * rate
        return out / max(1, self.slots)

    def show(self, stage: str, done: int, running: list[str], todo: list[Cell]):
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        eta = self.eta(todo)
        now = running[0] if running else "-"
        sys.stderr.write(f"[study {stage}] done {done}, running {len(running)} ({now}), left {len(todo)}, "
                         f"ETA {'?' if eta is None else f'{eta / 60:.1f} min'} (this stage), "
                         f"elapsed {el / 60:.1f} min\n")
        sys.stderr.flush()


class InProcess:
    """Run cells one after another in this process (the default executor)."""

    name = "in-process"
    slots = 1  # cells at once

    def run(self, root: Path, cells: list[Cell], on_start=None):
        waits = Waits(root, cells)  # a cell after the cells it reads from (PlanError if one is missing)
        queue = list(cells)
        while queue:
            c = waits.take(queue)
            lost = waits.lost(c)
            if lost is not None:
                waits.failed(c)
                yield c, None, failure_record(c, lost, attempts=0)
                continue
            if on_start is not None:
                on_start(c)
            try:
                rec = execute(root, c)
            except KeyboardInterrupt:
                raise
            except Exception as e:  # recorded; the rest of the study goes on
                waits.failed(c)
                yield c, None, failure_record(c, e, attempts=1)
                continue
            waits.finished(c)
            yield c, rec, None


def _run_stage(root: Path, stage: str, cells: list[Cell], executor, progress: Progress, failed: dict,
               budget: list | None, pack: int = 0, on_done=None) -> dict:
    records = {}
    todo = []
    for c in cells:
        if is_done(root, c):
            records[c.id] = load(root, c)
        elif (src := next((s for s in requires(c).values() if s in failed and s not in records
                           and not (root / "cells" / s / "cell.json").exists()), None)) is not None:
            # it reads from a cell of an earlier stage that failed: failed too, unrun
            lost = InputFailed(f"cell {c.id} was not run: it reads from cell {src}, which failed")
            _record_failure(root, stage, c, failure_record(c, lost, attempts=0), failed, progress)
        else:
            todo.append(c)
    if not todo:
        return records
    if pack:
        todo = packing.pack(todo, pack)
    left = list(todo)
    running: list[str] = []  # submitted and not yet finished

    def on_start(c):
        if budget is not None:
            if budget[0] <= 0:
                raise KeyboardInterrupt("stopped after the requested number of cells (stop_after)")
            budget[0] -= 1
        if c in left:
            left.remove(c)
        running.append(c.id)
        progress.slots = getattr(executor, "slots", 1)
        progress.show(stage, len(records), running, left)

    for c, rec, fail in executor.run(root, todo, on_start=on_start):
        if rec is not None:
            members = finishes(c)  # a pack's members are finished cells of their own
            records.update({c.id: rec} if members == [c] else {m.id: load(root, m) for m in members})
            if on_done is not None:
                on_done([m.id for m in members])
            progress.done(c, float(rec["seconds"]))
            failed.pop(c.id, None)
        else:
            _record_failure(root, stage, c, fail, failed, progress)
        if c in left:  # a cell given up unrun never started
            left.remove(c)
        if c.id in running:
            running.remove(c.id)
        progress.show(stage, len(records), running, left)  # the line stays current when nothing more starts
    running.clear()
    progress.show(stage, len(records), running, [])
    return records


def _record_failure(root: Path, stage: str, c: Cell, fail: dict, failed: dict, progress: Progress) -> None:
    failed[c.id] = fail
    cio.save_json(root / "failed.json", failed)
    if progress.enabled:
        sys.stderr.write(f"[study {stage}] FAILED {c.id}: {fail['error']}\n")


def run_study(scale="smoke", out="study", only=None, executor=None, progress: bool = True,
              stop_after: int | None = None, pack: int = 0, results=None, commit: bool = False,
              algorithms=()) -> dict:
    """Run the study's cells at ``scale`` into ``out`` (no report: :func:`~codescape.study.reproduce`).

    Args:
      scale: ``smoke``, ``laptop``, ``paper`` or a :class:`Scale`.
      out: the study directory (rerun to resume).
      only: parts and/or task names (:data:`~codescape.study.scales.PARTS`,
        :data:`~codescape.study.scales.TASKS`); default all.
      executor: where cells run (default :class:`InProcess`).
      progress: print cells done / running / left and an ETA.
      stop_after: start at most this many cells, then raise KeyboardInterrupt
        (tests of resumption: a kill between cells).
      pack: run up to this many cells that differ only in seed and one numeric
        hyperparameter as one ``optimize_many`` program (:mod:`.packing`);
        0 (default) runs every cell alone. Packed runs equal lone runs up to
        float32 batch effects, so a study packs the same way on every executor.
      results: a results store (:mod:`.store`, e.g. ``docs/results/<scale>``): its cells
        are imported first and count as finished; every cell that finishes is exported to
        it in its compact form.
      commit: with ``results``, commit the store to git after each export.
      algorithms: algorithms to add to the study (names, or ``module.path:ClassName``): each runs
        its benchmark grid on every task and every part that takes a benchmark algorithm at its
        selected setting. Those a study in ``out`` (or its store) already has stay in it.

    Returns:
      ``{"dir", "cells", "failed"}``.
    """
    root = Path(out)
    sc: Scale = _with_algorithms(get_scale(scale), root, results, algorithms)
    parts, tasks = pl.parse_only(only, sc)
    executor = executor or InProcess()
    _write_study_json(root, sc, parts, tasks, executor, pack)
    failed = cio.load_json(root / "failed.json") if (root / "failed.json").exists() else {}
    prog = Progress(progress)
    budget = [int(stop_after)] if stop_after is not None else None
    on_done = _exporter(root, sc, results, commit, progress) if results is not None else None

    at = ["planning"]

    def stage(name, cells):
        at[0] = f"stage {name}"
        return _run_stage(root, name, cells, executor, prog, failed, budget, pack, on_done)

    done = OnDisk(root)
    failed = {k: v for k, v in failed.items() if k not in done}  # a failure since rerun (or imported) is history
    try:
        with terminate_as_interrupt():
            return _stages(root, sc, parts, tasks, stage, done, failed, results)
    except BaseException as e:  # the driver cannot go on: what it knows is written first
        cio.save_json(root / "failed.json", failed)
        _stopped(root, at[0], e, len(done), len(failed))
        raise


@contextlib.contextmanager
def terminate_as_interrupt():
    """SIGTERM (a scheduler's or ``kill``'s stop; a background job ignores Ctrl-C) raises
    ``KeyboardInterrupt`` inside the block, so that the study stops as it does on Ctrl-C: what it
    knows written, the same command resuming. Only in the main thread; the old handler comes back."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise KeyboardInterrupt("terminated (SIGTERM)")

    old = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _stopped(root: Path, at: str, e: BaseException, n_done: int, n_failed: int) -> None:
    """The study stopped in ``at``: on stderr, what is kept and, unless it was interrupted, why (traceback)."""
    import traceback

    why = (f"interrupted: {e}" if str(e) else "interrupted") if isinstance(e, KeyboardInterrupt) \
        else f"{type(e).__name__}: {e}"
    sys.stderr.write(f"[study] stopped in {at} ({why}); {n_done} finished cells are kept in {root / 'cells'} and "
                     f"{n_failed} failed ones in {root / 'failed.json'}; the same command resumes\n")
    if not isinstance(e, KeyboardInterrupt):
        sys.stderr.write("".join(traceback.format_exception(type(e), e, e.__traceback__)))
    sys.stderr.flush()


def _stages(root: Path, sc: Scale, parts, tasks, stage, done: OnDisk, failed: dict, results) -> dict:
    """The three stages, with the grid extension's waves between the first and the second."""
    r1 = stage("1/3", StudyPlan(sc, parts, tasks, done).stage1())
    # a baseline selected on an edge of its grid: the next value beyond it, wave by wave
    while wave := (plan := StudyPlan(sc, parts, tasks, done)).wave(failed):
        r1.update(stage("1/3 (grid extension)", wave))
    r1.update(plan.benchmark_done())
    if results is not None and sc.exploration_task in plan.bench_tasks \
            and not {c.id for c in plan.bench[sc.exploration_task]} & set(failed):
        # the grid is final: the store keeps the kept designs of the selected settings only
        store.prune_explored(Path(results), [c.id for c in plan.exploration()])
    r2 = stage("2/3", plan.stage2())
    r3 = stage("3/3", StudyPlan(sc, parts, tasks, done).stage3())  # the best designs' checks have finished
    cio.save_json(root / "failed.json", failed)
    return {"dir": root, "cells": {**r1, **r2, **r3}, "failed": failed}


def _with_algorithms(sc: Scale, root: Path, results, added) -> Scale:
    """``sc`` with the algorithms its study already has (in ``root`` or its store) and those
    ``added``, checked before anything is written (:func:`~.tuning.check_added`)."""
    import dataclasses

    have = list(sc.algorithms)
    for f in (root / "study.json", Path(results) / "study.json" if results is not None else None):
        if f is not None and f.exists():
            rec = cio.load_json(f)["scale"]
            if rec["name"] == sc.name:
                have += [a for a in rec.get("algorithms", []) if a not in have]
    sc = dataclasses.replace(sc, algorithms=tuple(have))
    return dataclasses.replace(sc, algorithms=tuning.check_added(sc, added))


def _write_study_json(root: Path, sc: Scale, parts, tasks, executor, pack: int) -> None:
    """``study.json``: the scale, versions, executor and selection; a scale of the same name with
    changed sizes reuses every cell still part of it (cells are named by what they compute), and
    the record keeps the sizes it changed from."""
    record = {"scale": sc.record(), "versions": cio.versions()}
    old = cio.load_json(root / "study.json") if (root / "study.json").exists() else None
    if old is not None and old["scale"]["name"] != sc.name:
        raise ValueError(f"{root} holds a study at another scale ({old['scale']['name']}); use another --out")
    root.mkdir(parents=True, exist_ok=True)
    if old is not None and normalise(from_record(old["scale"]).record()) != normalise(sc.record()):
        record["changed_from"] = old.get("changed_from", []) + [old["scale"]]
    cio.save_json(root / "study.json", {**record, "executor": executor.name, "pack": int(pack),
                                        "only": {"parts": list(parts), "tasks": list(tasks)}})


def _exporter(root: Path, sc: Scale, results, commit: bool, progress: bool):
    """Import the store's cells into ``root``; return what exports (and commits) each finished cell."""
    results = Path(results)
    n = store.import_cells(results, root)
    if progress and n:
        sys.stderr.write(f"[study] {n} finished cells taken from the results store {results}\n")

    def on_done(ids):
        for i in ids:
            store.export_cell(root, results, i, sc.seeds[0])
        if commit:
            store.commit(results, f"Study {sc.name}: {', '.join(ids)}")

    return on_done
