"""Sharding a batched function's leading axis over every visible JAX device."""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

__all__ = ["BatchedFn", "batch_mesh", "batched_lapack_ok", "blas_threads", "enable_compilation_cache",
           "with_blas_threads"]


def enable_compilation_cache(path=None, min_compile_seconds: float | None = None) -> str | None:
    """Keep compiled XLA programs on disk (JAX's persistent compilation cache).

    A manipulation task's value-and-gradient takes 30 s or more to compile on a
    CPU; with the cache a second process (a resumed study, a rerun) loads it in
    a fraction of that. The cache key covers the program, the devices and the
    compiler options, so a hit is the same executable. ``path`` defaults to
    ``$CODESCAPE_JAX_CACHE`` or ``~/.cache/codescape/jax``;
    ``CODESCAPE_JAX_CACHE=off`` disables it. Only programs that took at least
    ``min_compile_seconds`` to compile are kept (default
    ``$CODESCAPE_JAX_CACHE_MIN_SECONDS`` or 1.0; 0 keeps every program, which pays
    where many processes compile the same small programs, as the test suite's
    workers do). Returns the directory (or None).
    """
    import os
    from pathlib import Path

    path = path or os.environ.get("CODESCAPE_JAX_CACHE") or str(Path.home() / ".cache" / "codescape" / "jax")
    if str(path).lower() in ("off", "none", "0", ""):
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    if min_compile_seconds is None:
        min_compile_seconds = float(os.environ.get("CODESCAPE_JAX_CACHE_MIN_SECONDS", 1.0))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", float(min_compile_seconds))
    return str(path)


def blas_threads(n=None):
    """Limit the BLAS libraries' threads (OpenBLAS, MKL) while a run uses the CPU.

    jaxlib's LAPACK kernels on CPU (the ``eigh`` of CMA-ES, GC-PFO's SVD) call
    the OpenBLAS that SciPy ships, and NumPy has its own. OpenBLAS starts one
    thread per core and, after a call, its threads keep spinning for a while
    (about a tenth of a second) waiting for the next one. An XLA program that
    starts in that time shares the cores with them: on 2 cores the evaluation
    after a CMA-ES ``tell`` took 117 ms against 80 ms alone (Locomotion_84,
    batch 250, two host devices; ``docs/performance.md``). The matrices of a
    run are small (at most a few hundred rows), so one BLAS thread costs
    nothing there.

    A context manager (``threadpoolctl``): ``n`` threads inside (default
    ``$CODESCAPE_BLAS_THREADS`` or 1), the previous limits restored on exit.
    ``CODESCAPE_BLAS_THREADS=off`` leaves the libraries alone.
    """
    import contextlib
    import os

    n = os.environ.get("CODESCAPE_BLAS_THREADS", "1") if n is None else n
    if str(n).lower() in ("off", "none", ""):
        return contextlib.nullcontext()
    import scipy.linalg  # noqa: F401  (loads SciPy's OpenBLAS, the one jaxlib's LAPACK calls)
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=int(n), user_api="blas")


def with_blas_threads(fn: Callable) -> Callable:
    """``fn`` run inside :func:`blas_threads` (the run loops are)."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with blas_threads():
            return fn(*args, **kwargs)

    return wrapper


def batch_mesh(devices=None) -> Mesh:
    """A 1-D mesh named ``"batch"`` over ``devices`` (default: all visible)."""
    devices = jax.devices() if devices is None else list(devices)
    return Mesh(np.array(devices), ("batch",))


def batched_lapack_ok(devices=None) -> bool:
    """Whether a program that runs on ``devices`` may call LAPACK on a batch of
    matrices at once (a ``vmap``ped ``jnp.linalg`` call).

    False on XLA:CPU with more than one host device. There the batched LAPACK
    kernels spread their matrices over the intra-op thread pool and wait for
    them, but in a program that runs on several host devices every thread of
    that pool (one per core) is already running one device's part of the
    program, so the wait never ends: both threads idle, the program never
    returns (seen with jax 0.10.2, traced with gdb to
    ``SingularValueDecompositionKernel`` -> ``ParallelBatchMap`` ->
    ``BlockingCounter::Wait`` on both device threads; ``docs/performance.md``).
    Code that runs inside the compiled run loop decomposes its matrices one at
    a time there: GC-PFO always (``optim.pfo``), ``optimize_many``'s ``ask``
    and ``tell`` over its runs where this is False.
    """
    devices = jax.devices() if devices is None else list(devices)
    return len(devices) == 1 or devices[0].platform != "cpu"


class BatchedFn:
    """Wrap ``fn(X) -> pytree`` (leading axis = batch) as one jitted, sharded call.

    With more than one device the batch is split over a 1-D mesh with
    ``shard_map``; every call pads the batch (repeating its first row) to a
    multiple of ``n_devices * multiple`` and strips the padding from the
    result, so any batch size works. Each distinct padded size compiles once.

    Args:
      fn: the per-shard function; it must act row-wise (no cross-row terms).
      multiple: per-device batch granularity (vector-friendly sizes).
      devices: devices to use (default all visible).
    """

    def __init__(self, fn: Callable, multiple: int = 1, devices=None):
        self.mesh = batch_mesh(devices)
        self.n_devices = self.mesh.devices.size
        self.multiple = max(1, int(multiple))
        if self.n_devices > 1:
            # check_vma=False: task code need not annotate device-varying values.
            sharded = jax.shard_map(
                fn, mesh=self.mesh, in_specs=P("batch"), out_specs=P("batch"), check_vma=False
            )
            self._sharding = NamedSharding(self.mesh, P("batch"))
            self._sharded = sharded
        else:
            self._sharding = None
            self._sharded = fn
        self._jit = jax.jit(self._sharded)

    def padded_size(self, b: int) -> int:
        """Pad to a multiple of ``n_devices * multiple``, or of ``n_devices``
        alone for batches smaller than that (no 8x work for one design)."""
        q = self.n_devices * self.multiple
        if b < q:
            q = self.n_devices
        return -(-b // q) * q

    def traced(self, X):
        """The same sharded computation for use *inside* another jitted program
        (the compiled run loop): pads, shards over the mesh, strips the padding."""
        b = X.shape[0]
        bp = self.padded_size(b)
        if bp != b:
            X = jnp.concatenate([X, jnp.broadcast_to(X[:1], (bp - b,) + X.shape[1:])], axis=0)
        out = self._sharded(X)
        return jax.tree_util.tree_map(lambda a: a[:b], out) if bp != b else out

    def __call__(self, X):
        X = jnp.asarray(X)
        b = X.shape[0]
        bp = self.padded_size(b)
        if bp != b:
            X = jnp.concatenate([X, jnp.broadcast_to(X[:1], (bp - b,) + X.shape[1:])], axis=0)
        if self._sharding is not None:
            X = jax.device_put(X, self._sharding)
        out = self._jit(X)
        if self._sharding is not None:
            # Hand back single-device arrays: downstream code (the optimisers'
            # tell, with SVDs and sampling) then runs as a one-device program,
            # where batched LAPACK calls are safe (batched_lapack_ok).
            out = jax.device_put(out, self.mesh.devices.flat[0])
        if bp != b:
            out = jax.tree_util.tree_map(lambda a: a[:b], out)
        return out
