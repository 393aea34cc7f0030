"""Run the study's cells as Ray tasks (``pip install -e ".[ray]"``).

Every cell is one Ray task asking for the resources its configuration names
(:meth:`RayExecutor.resources`: ``num_cpus``, ``num_gpus``, ``memory``, per
task name or for all). Where its files go (``storage``):

* ``"stream"`` (default): the worker runs the cell in a private temporary
  directory, seeded with whatever the study directory already holds for that
  cell (a partial run's checkpoint), and sends every file back with the
  result; the driver writes them into the study directory, ``cell.json`` last.
  The files a cell reads from other cells (:func:`~.cells.inputs`: a render's
  design) travel with it; it is submitted only once those cells have finished
  (:class:`~.schedule.Waits`, with either storage).
  Nothing has to be shared between the machines, and the driver is the only
  writer of the study directory, so a worker that dies mid-cell leaves nothing
  half-written there. The price: a cell whose worker dies restarts from the
  last state the driver holds (the start, for a cell never returned).
* ``"shared"``: the worker writes into the study directory itself, which every
  node must mount at the same path (NFS, a cluster file system); a cell whose
  worker dies resumes from its last checkpoint.

Failures: a worker process or node that dies is retried by Ray itself
(``max_retries`` system failures); a cell that raises is resubmitted by the
driver up to ``retries`` times with exponential backoff, then recorded as
failed with its error and traceback while the other cells go on.

Devices: a cell asking for GPUs runs in a fresh worker process
(``max_calls=1``) that sees only the GPUs Ray gave it (``CUDA_VISIBLE_DEVICES``),
so the evaluation batch is sharded over exactly those; ``gpu_memory_fraction``
below 1 sets ``XLA_PYTHON_CLIENT_MEM_FRACTION`` so several cells can share a
GPU (ask for ``num_gpus`` < 1). A CPU cell with ``num_cpus = k > 1`` gets
``k`` XLA host devices.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
import time
from pathlib import Path

from .. import io as cio
from .cells import Cell, cell_dir, cell_file, execute, failure_record, inputs
from .schedule import PlanError, Waits

__all__ = ["RayExecutor", "run_cell_remote"]


def _files(root: Path, d: Path) -> dict[str, bytes]:
    """Every file under ``d``, keyed by its path relative to the study root."""
    return {str(f.relative_to(root)): f.read_bytes() for f in sorted(d.rglob("*")) if f.is_file()}


def run_cell_remote(cell: Cell, seed_files: dict[str, bytes] | None, shared_root: str | None):
    """The Ray task: run ``cell``; return ``(record, files)`` (files None when shared).

    Streamed files are keyed relative to the study root: a cell's own directory,
    and for a pack its members' directories too."""
    if shared_root is not None:
        return execute(shared_root, cell), None
    tmp = Path(tempfile.mkdtemp(prefix="codescape-cell-"))
    try:
        for rel, data in (seed_files or {}).items():
            cio.atomic_write(tmp / rel, data)
        rec = execute(tmp, cell)
        return rec, _files(tmp, tmp / "cells")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


class RayExecutor:
    """Run cells on a Ray cluster.

    Args:
      address: ``"auto"`` (a running cluster), ``"HOST:PORT"``, or None (start a
        local one, or use the one ``ray.init`` already connected to).
      storage: ``"stream"`` or ``"shared"`` (module docstring).
      retries: resubmissions of a cell that raised (then it is recorded failed).
      backoff: seconds before the first resubmission, doubling after each.
      resources: ``{"num_cpus": 1, "num_gpus": 0, "memory": bytes}`` for every
        cell, or ``{task_name: {...}, "default": {...}}``.
      gpu_memory_fraction: ``XLA_PYTHON_CLIENT_MEM_FRACTION`` of GPU cells.
      system_retries: Ray's retries of a cell whose worker died.
      max_in_flight: cells submitted at once (default twice the cluster's CPUs).
    """

    name = "ray"
    slots = 1  # cells at once, set by run() from the cluster's resources

    def __init__(self, address=None, storage: str = "stream", retries: int = 2, backoff: float = 1.0,
                 resources: dict | None = None, gpu_memory_fraction: float | None = None, system_retries: int = 3,
                 init_kwargs: dict | None = None, max_in_flight: int | None = None):
        if storage not in ("stream", "shared"):
            raise ValueError(f"storage must be 'stream' or 'shared', got {storage!r}")
        if retries < 0 or backoff < 0:
            raise ValueError("retries and backoff must be >= 0")
        self.address, self.storage, self.retries, self.backoff = address, storage, int(retries), float(backoff)
        self._resources = dict(resources or {})
        self.gpu_memory_fraction = gpu_memory_fraction
        self.system_retries = int(system_retries)
        self.init_kwargs = dict(init_kwargs or {})
        self.max_in_flight = max_in_flight

    def resources(self, cell: Cell) -> dict:
        r = self._resources
        if any(isinstance(v, dict) for v in r.values()):
            r = {**r.get("default", {}), **r.get(cell.task, {})}
        out = {"num_cpus": float(r.get("num_cpus", 1)), "num_gpus": float(r.get("num_gpus", 0))}
        if r.get("memory"):
            out["memory"] = int(r["memory"])
        return out

    def _options(self, cell: Cell) -> dict:
        res = self.resources(cell)
        env = {}
        if res["num_gpus"] > 0:
            if self.gpu_memory_fraction is not None:
                env["XLA_PYTHON_CLIENT_MEM_FRACTION"] = str(self.gpu_memory_fraction)
                env["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
        elif res["num_cpus"] > 1:
            env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={int(res['num_cpus'])}"
        for k in ("CODESCAPE_JAX_CACHE", "CODESCAPE_JAX_CACHE_MIN_SECONDS"):
            if os.environ.get(k):
                env[k] = os.environ[k]
        opts = {**res, "max_retries": self.system_retries, "retry_exceptions": False}
        if env:
            opts["runtime_env"] = {"env_vars": env}
        if res["num_gpus"] > 0:
            opts["max_calls"] = 1  # a fresh process per GPU cell: it sees only its GPUs, and frees them after
        return opts

    def _connect(self):
        import ray

        if not ray.is_initialized():
            ray.init(address=self.address, include_dashboard=False, **self.init_kwargs)
        return ray

    def _limit(self, have: dict, cells: list[Cell]) -> int:
        """Cells in flight at most; sets :attr:`slots` (cells at once, for the ETA: as many as
        the cluster holds of the first cell's resources)."""
        limit = self.max_in_flight or max(1, 2 * int(have.get("CPU", 1)))
        if cells:
            res = self.resources(cells[0])
            asks = {"CPU": res["num_cpus"], "GPU": res["num_gpus"]}
            fits = [have.get(k, 0) / n for k, n in asks.items() if n > 0]
            self.slots = max(1, min(limit, int(min(fits)) if fits else limit))
        return limit

    def run(self, root: Path, cells: list[Cell], on_start=None):
        root = Path(root)
        waits = Waits(root, cells)  # a cell is submitted once the cells it reads from have finished
        ray = self._connect()
        remote = ray.remote(_worker_entry)
        shared = str(root.resolve()) if self.storage == "shared" else None
        limit = self._limit(ray.cluster_resources(), cells)
        attempts = {c.id: 0 for c in cells}
        queue, delayed, pending = list(cells), [], {}
        while queue or delayed or pending:
            _requeue_due(delayed, queue)
            while len(pending) < limit and (c := waits.take(queue)) is not None:
                lost = waits.lost(c)
                if lost is not None:
                    waits.failed(c)
                    yield c, None, failure_record(c, lost, attempts=0)
                    continue
                if attempts[c.id] == 0 and on_start is not None:
                    on_start(c)
                seed = None
                if not shared:
                    try:
                        seed = _seed_files(root, c)
                    except OSError as e:  # a finished source without the file: this cell fails, the rest go on
                        waits.failed(c)
                        yield c, None, failure_record(c, e, attempts[c.id] + 1)
                        continue
                pending[remote.options(**self._options(c)).remote(c, seed, shared)] = c
            next_t = min((t for t, _ in delayed), default=None)
            if not pending:
                if next_t is None and not queue:  # the last cells were given up unrun
                    break
                if next_t is None:  # cannot happen: Waits refused a batch whose cells wait in a circle
                    raise PlanError("cells wait for cells that never run: " + ", ".join(c.id for c in queue))
                time.sleep(max(0.0, next_t - time.monotonic()))
                continue
            timeout = None if next_t is None else max(0.0, next_t - time.monotonic())
            done, _ = ray.wait(list(pending), num_returns=1, timeout=timeout)
            for ref in done:
                c = pending.pop(ref)
                try:
                    rec, files = ray.get(ref)
                except Exception as e:  # the cell raised, or its worker died more often than Ray retries
                    attempts[c.id] += 1
                    if attempts[c.id] <= self.retries:
                        delayed.append((time.monotonic() + self.backoff * 2 ** (attempts[c.id] - 1), c))
                        continue
                    waits.failed(c)
                    yield c, None, _remote_failure(c, e, attempts[c.id])
                    continue
                if files is not None:
                    _write_back(root, c, files)
                waits.finished(c)
                yield c, rec, None


def _requeue_due(delayed: list, queue: list):
    """Resubmissions whose backoff has passed go to the front of the queue, earliest first."""
    now = time.monotonic()
    for t, c in sorted(delayed, key=lambda x: x[0]):
        if t <= now:
            delayed.remove((t, c))
            queue.insert(0, c)


def _remote_failure(c: Cell, e: Exception, attempts: int) -> dict:
    """The failure record of a cell that raised on its worker: the cause and Ray's remote
    traceback, without its colours."""
    tb = re.sub(r"\x1b\[[0-9;]*m", "", str(e))
    return failure_record(c, getattr(e, "cause", None) or e, attempts, traceback_text=tb)


def _seed_files(root: Path, c: Cell) -> dict[str, bytes]:
    """What a streamed cell takes with it: its own directory's files (a partial run's
    checkpoint; none for a pack) and the files it reads from other cells, whose sources
    have finished."""
    d = cell_dir(root, c)
    seed = {} if c.kind == "pack" or not d.exists() else _files(root, d)
    seed.update({rel: (root / rel).read_bytes() for rel in inputs(c)})
    return seed


def _write_back(root: Path, c: Cell, files: dict[str, bytes]):
    """A streamed cell's files into the study directory, the ``cell.json`` marks last (a
    pack's own after its members'): a cell is finished once its mark is there."""
    own = cell_file(c.id, "cell.json")
    marks = [r for r in files if Path(r).name == "cell.json" and r != own] + [own]
    for rel, data in files.items():
        if Path(rel).name != "cell.json":
            cio.atomic_write(root / rel, data)
    for rel in marks:
        cio.atomic_write(root / rel, files[rel])


def _worker_entry(cell, seed_files, shared_root):
    from ..devices import enable_compilation_cache

    enable_compilation_cache()  # $CODESCAPE_JAX_CACHE (passed on by the driver) or ~/.cache/codescape/jax
    return run_cell_remote(cell, seed_files, shared_root)
